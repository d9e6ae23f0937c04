"""Scenario description: contact surfaces, initial stance, goal and planner settings.

``silvia-scenario/1`` YAML. A user copies a bundled scenario (``silvia/scenarios/``) and edits it
to describe their own site; every field is validated and errors name it.
"""

from __future__ import annotations

import copy
import logging
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from silvia.errors import ConfigError
from silvia.leg_reach import reach_violations
from silvia.obstacles import Obstacle, obstacles_from
from silvia.robot import MAX_LENGTH_M, Robot, load_robot, resolve_robot_path
from silvia.yamlio import Validator, file_sha256, load_yaml_file

log = logging.getLogger(__name__)
TOE_NOTE_M = 1e-6  # m: a toe projected farther than this onto its surface is reported (the planner's
#                    complementarity tolerance F/(m g)·d is 1e-6 m: such an offset would have mattered)

__all__ = [
    "DEFAULT_MAX_ROUNDS",
    "ComplementaritySchedule",
    "FootState",
    "PlannerSettings",
    "Scenario",
    "StepLimits",
    "Surface",
    "Weights",
    "bundled_scenarios",
    "load_scenario",
    "scenario_from_dict",
    "surfaces_from",
]

SCENARIO_SCHEMA = "silvia-scenario/1"
_SCENARIOS_DIR = Path(__file__).parent / "scenarios"
DEFAULT_MAX_ROUNDS = 6  # limit of `rounds: auto` when no max_rounds is given (six legs, each moving once)
TorqueModel = Literal["full", "bound"]
ReachModel = Literal["full", "sphere"]


@dataclass(frozen=True)
class Surface:
    """A planar contact patch. ``normal`` points out of the material (into free space).

    Contact frame: z = normal, x = ``t1``, y = ``t2`` (right-handed, derived from the normal).
    ``bounds`` (optional) are the world-frame vertices of a convex polygon in the plane; a foot may
    load the surface only inside it. Unbounded surfaces are half-spaces no toe may enter.
    """

    name: str
    origin: tuple[float, float, float]
    normal: tuple[float, float, float]
    mu: float
    bounds: tuple[tuple[float, float, float], ...] | None = None

    @property
    def tangents(self) -> tuple[np.ndarray, np.ndarray]:
        n = np.asarray(self.normal)
        ref = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        t1 = np.cross(n, ref)
        t1 /= np.linalg.norm(t1)
        return t1, np.cross(n, t1)

    @property
    def rotation(self) -> np.ndarray:
        """Columns t1, t2, n: maps contact-frame vectors to the world frame."""
        t1, t2 = self.tangents
        return np.column_stack([t1, t2, np.asarray(self.normal)])

    def distance(self, p: np.ndarray) -> np.ndarray:
        """Signed distance of world point(s) p (..., 3) from the plane, positive in free space."""
        return (np.asarray(p) - np.asarray(self.origin)) @ np.asarray(self.normal)

    def edge_halfplanes(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(A, b) with A (k, 3), b (k,): a point p of the plane is inside iff A·p <= b."""
        if self.bounds is None:
            return None
        v = np.asarray(self.bounds)
        n = np.asarray(self.normal)
        centre = v.mean(axis=0)
        rows, rhs = [], []
        for a, b in zip(v, np.roll(v, -1, axis=0)):
            out = np.cross(b - a, n)
            out /= np.linalg.norm(out)
            if out @ (centre - a) > 0:
                out = -out
            rows.append(out)
            rhs.append(out @ a)
        return np.array(rows), np.array(rhs)

    def contains(self, p: np.ndarray, tol: float = 0.0) -> bool:
        hp = self.edge_halfplanes()
        return True if hp is None else bool(np.all(hp[0] @ np.asarray(p) <= hp[1] + tol))


@dataclass(frozen=True)
class FootState:
    p: tuple[float, float, float]  # world toe position, m
    surface: str | None  # surface the toe rests on, or None (in the air)


@dataclass(frozen=True)
class StepLimits:
    body: tuple[float, float, float]  # m per round, per axis
    rotation: tuple[float, float, float]  # rad per round, per axis
    foot: float  # m per round, Euclidean
    foot_per_leg: tuple[tuple[str, float], ...] = ()  # (leg, m): a leg's own foot step limit, overrides foot

    def foot_of(self, leg: str) -> float:
        """The foot step limit of ``leg`` [m]: its own (``foot_per_leg``) or the common one."""
        return dict(self.foot_per_leg).get(leg, self.foot)


@dataclass(frozen=True)
class Weights:
    terminal: float  # per m^2 of final foot error
    body_step: float  # per m^2
    rotation_step: float  # per rad^2
    foot_step: float  # per m (norm cost) or m^2 (squared cost)
    force_l1: float  # per unit of force / (m g)
    force_l2: float = 0.0  # per unit of |f|^2 / (m g)^2: spreads the load over the legs (the paper's incline)


@dataclass(frozen=True)
class ComplementaritySchedule:
    """How complementarity is driven to zero, stage by stage, warm-starting each stage.

    ``penalty``: rho·sum(F·d) in the cost, rho from ``start`` up to ``end`` (factor > 1); the first,
    weakly penalised stage is the warm start (a stage with rho = 0 stalled IPOPT for M >= 4). ``scholtes``: F·d <= sigma, sigma from ``start``
    down to ``end`` (factor < 1). Either way the solver is built once; the value is a parameter.
    """

    method: Literal["penalty", "scholtes"]
    start: float
    end: float
    factor: float
    tolerance: float  # largest complementarity product (F/(m g) · d in m) accepted at the end

    def stages(self) -> list[tuple[float, float]]:
        """(sigma, rho) per stage."""
        vals, v = [], self.start
        grow = self.factor > 1
        while (v < self.end * (1 - 1e-9)) if grow else (v > self.end * (1 + 1e-9)):
            vals.append(v)
            v *= self.factor
        vals.append(self.end)
        if self.method == "penalty":
            return [(1.0, rho) for rho in vals]
        return [(sig, 0.0) for sig in vals]


@dataclass(frozen=True)
class PlannerSettings:
    rounds: int
    s_mu: float
    s_tau: float
    switchability: bool
    torque_model: TorqueModel
    reach_model: ReachModel
    reach_radius: float  # m, sphere model
    max_jt_inf: float | None  # m, overrides the robot's constant for the bound model
    step_limits: StepLimits
    weights: Weights
    foot_step_cost: Literal["norm", "squared"]
    starts: int
    seed: int
    complementarity: "ComplementaritySchedule"
    min_support_legs: int  # 0: off (the paper); K: every round j >= 1 keeps K legs loaded
    min_support_force: float  # fraction of m g a leg must carry to count as support
    goal_constraint: bool  # the last round's toes are fixed at the goal (else the terminal cost pulls them)
    goal_tolerance: float  # m, verifier: final toe within this of the goal
    force_threshold: float  # fraction of m g: a foot carrying less is unloaded
    move_threshold: float  # m: a foot moving more than this in a round counts as lifted
    min_margin: float | None = None  # least support margin of every round; None: the robot's toe_contact.min_margin
    rounds_auto: bool = False  # rounds: auto: planner.rounds searches M = 1..max_rounds (``rounds`` is then the limit)
    max_rounds: int = DEFAULT_MAX_ROUNDS  # upper limit of that search
    land_between_moves: bool = False  # a leg never moves in two consecutive rounds (each move ends in a landing)
    # (leg, m): a leg's own reach sphere, toe within r of its hip in every round (silvia.leg_reach; the
    # paper's Delta_FK lowered for the left legs in Section III-B), on top of the reach model
    reach_radius_per_leg: tuple[tuple[str, float], ...] = ()

    def margin_limit(self, robot: Robot) -> float:
        """The support margin every round of a plan must keep (these settings, else the robot's)."""
        return robot.toe_contact.min_margin if self.min_margin is None else self.min_margin


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    robot: Robot
    surfaces: tuple[Surface, ...]
    initial_com: tuple[float, float, float]
    initial_rpy: tuple[float, float, float]
    initial_feet: dict[str, FootState]
    goal_feet: dict[str, FootState]
    planner: PlannerSettings
    data: dict[str, Any] = field(repr=False, compare=False, default_factory=dict)
    source: str | None = None
    sha256: str | None = None
    obstacles: tuple[Obstacle, ...] = ()  # volumes no toe or leg link enters (silvia.obstacles)
    goal_com: tuple[float, float, float] | None = None  # m, world: the last round's COM (optional)

    def surface(self, name: str) -> Surface:
        for s in self.surfaces:
            if s.name == name:
                return s
        raise KeyError(name)

    def with_settings(self, **changes: Any) -> "Scenario":
        """A copy with planner settings changed (command-line overrides)."""
        return replace(self, planner=replace(self.planner, **changes))


def bundled_scenarios() -> list[str]:
    return sorted(p.stem for p in _SCENARIOS_DIR.glob("*.yaml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a bundled scenario by name (``parallel-wall``) or a scenario YAML by path."""
    p = Path(name_or_path)
    if p.is_dir():
        found = sorted(x.name for x in p.glob("*.yaml"))[:5]
        raise ConfigError(f"{p} is a folder; give a scenario YAML file" + (f" such as {p / found[0]}" if found else ""),
                          source=str(p))
    if not p.is_file():
        if p.suffix or "/" in str(name_or_path):
            raise ConfigError(f"scenario file not found: {p}", source=str(p))
        candidate = _SCENARIOS_DIR / f"{name_or_path}.yaml"
        if not candidate.exists():
            raise ConfigError(
                f"unknown scenario {str(name_or_path)!r}; bundled scenarios: {bundled_scenarios()}, "
                "or give the path to a scenario YAML file"
            )
        p = candidate
    data = load_yaml_file(p, expect_schema=SCENARIO_SCHEMA)
    robot_ref = Validator(data, source=str(p)).string("robot")
    robot_path = Path(robot_ref)
    if not robot_path.is_absolute() and (p.parent / robot_path).is_file():
        robot_path = p.parent / robot_path
    robot = load_robot(resolve_robot_path(robot_path if robot_path.is_file() else robot_ref, field="robot",
                                          source=str(p)))
    return scenario_from_dict(data, robot, source=str(p), sha256=file_sha256(p))


_PLANNER_KEYS = [
    "rounds", "s_mu", "s_tau", "switchability", "torque_model", "reach_model", "reach_radius",
    "max_jt_inf", "step_limits", "weights", "foot_step_cost", "starts", "seed", "complementarity",
    "goal_tolerance", "force_threshold", "move_threshold", "min_support", "goal_constraint", "min_margin",
    "max_rounds",
    "land_between_moves",
    "reach_radius_per_leg",
]


def planner_settings_from(v: Validator) -> PlannerSettings:
    v.reject_unknown(_PLANNER_KEYS)
    sl = v.child("step_limits")
    sl.reject_unknown(["body", "rotation", "foot", "foot_per_leg"])
    w = v.child("weights")
    w.reject_unknown(["terminal", "body_step", "rotation_step", "foot_step", "force_l1", "force_l2"])
    comp = v.child("complementarity")
    ms = v.child("min_support")
    ms.reject_unknown(["legs", "force"])
    body = sl.vector("body", 3, positive=True)
    rot = sl.vector("rotation", 3, positive=True)
    rounds_auto, max_rounds = _rounds_auto_from(v)
    settings = PlannerSettings(
        rounds=max_rounds if rounds_auto else v.integer("rounds", minimum=1, maximum=20),
        s_mu=v.number("s_mu", positive=True),
        s_tau=v.number("s_tau", positive=True),
        switchability=v.boolean("switchability"),
        torque_model=v.string("torque_model", choices=["full", "bound"]),  # type: ignore[arg-type]
        reach_model=v.string("reach_model", choices=["full", "sphere"]),  # type: ignore[arg-type]
        reach_radius=v.number("reach_radius", positive=True, maximum=MAX_LENGTH_M),
        max_jt_inf=v.number("max_jt_inf", positive=True) if v.has("max_jt_inf") else None,
        step_limits=StepLimits((body[0], body[1], body[2]), (rot[0], rot[1], rot[2]), sl.number("foot", positive=True),
                               _foot_per_leg(sl)),
        weights=Weights(
            terminal=w.number("terminal", positive=True),
            body_step=w.number("body_step", nonnegative=True),
            rotation_step=w.number("rotation_step", nonnegative=True),
            foot_step=w.number("foot_step", nonnegative=True),
            force_l1=w.number("force_l1", nonnegative=True),
            force_l2=w.number("force_l2", 0.0, nonnegative=True),
        ),
        foot_step_cost=v.string("foot_step_cost", choices=["norm", "squared"]),  # type: ignore[arg-type]
        starts=v.integer("starts", minimum=1, maximum=256),
        seed=v.integer("seed", minimum=0),
        complementarity=_schedule_from(comp),
        min_support_legs=ms.integer("legs", minimum=0),
        min_support_force=ms.number("force", positive=True, maximum=1.0),
        goal_constraint=v.boolean("goal_constraint"),
        goal_tolerance=v.number("goal_tolerance", positive=True),
        force_threshold=v.number("force_threshold", positive=True, maximum=0.5),
        move_threshold=v.number("move_threshold", positive=True),
        min_margin=v.number("min_margin", nonnegative=True) if v.has("min_margin") else None,
        rounds_auto=rounds_auto, max_rounds=max_rounds,
        land_between_moves=v.boolean("land_between_moves", False),
        reach_radius_per_leg=_reach_radius_per_leg(v),
    )
    return settings


def _rounds_auto_from(v: Validator) -> tuple[bool, int]:
    """``rounds: auto`` (search the smallest M, planner.rounds) and its limit ``max_rounds``."""
    auto = v.raw("rounds", None) == "auto"
    if isinstance(v.raw("rounds", None), str) and not auto:
        raise v.error(f"must be a whole number of rounds (1 to 20) or 'auto', got {v.raw('rounds')!r}", "rounds")
    limit = v.integer("max_rounds", minimum=1, maximum=20) if v.has("max_rounds") else DEFAULT_MAX_ROUNDS
    return auto, limit


def _foot_per_leg(sl: Validator) -> tuple[tuple[str, float], ...]:
    """``step_limits.foot_per_leg: {LF: 0.2, ...}``: per-leg foot step limits [m] (optional)."""
    if not sl.has("foot_per_leg"):
        return ()
    fv = sl.child("foot_per_leg")
    return tuple((leg, fv.number(leg, positive=True)) for leg in fv.mapping())


def _reach_radius_per_leg(v: Validator) -> tuple[tuple[str, float], ...]:
    """``reach_radius_per_leg: {LF: 0.4, ...}``: per-leg reach spheres [m] (optional; silvia.leg_reach)."""
    if not v.has("reach_radius_per_leg"):
        return ()
    rv = v.child("reach_radius_per_leg")
    return tuple((leg, rv.number(leg, positive=True, maximum=MAX_LENGTH_M)) for leg in rv.mapping())


def _schedule_from(v: Validator) -> ComplementaritySchedule:
    v.reject_unknown(["method", "start", "end", "factor", "tolerance"])
    method = v.string("method", choices=["penalty", "scholtes"])
    start, end = v.number("start", positive=True), v.number("end", positive=True)
    factor = v.number("factor", positive=True)
    if method == "penalty" and not (factor > 1 and end >= start):
        raise v.error("penalty schedule grows: needs factor > 1 and end >= start "
                      f"(got start {start:g}, end {end:g}, factor {factor:g})")
    if method == "scholtes" and not (factor < 1 and end <= start):
        raise v.error("scholtes schedule shrinks: needs factor < 1 and end <= start "
                      f"(got start {start:g}, end {end:g}, factor {factor:g})")
    return ComplementaritySchedule(method, start, end, factor, v.number("tolerance", positive=True))  # type: ignore[arg-type]


def _foot_states(v: Validator, robot: Robot, surfaces: dict[str, Surface], *, tol: float = 1e-4) -> dict[str, FootState]:
    feet = {}
    v.reject_unknown(list(robot.leg_names))
    for leg in robot.leg_names:
        fv = v.child(leg)
        fv.reject_unknown(["p", "surface"])
        p = fv.vector("p", 3)
        sname = fv.name("surface") if fv.has("surface") else None
        if sname is not None:
            if sname not in surfaces:
                raise fv.error(f"unknown surface {sname!r}; surfaces are {list(surfaces)}", "surface")
            srf = surfaces[sname]
            d = float(srf.distance(np.asarray(p)))
            if abs(d) > tol:
                raise fv.error(f"toe is {d * 1000:.2f} mm from surface {sname!r}; a foot on a surface must lie on it "
                               f"(within {tol * 1000:.1f} mm): move p by {-d * 1000:.2f} mm along the surface's "
                               f"normal {list(srf.normal)}", "p")
            if not srf.contains(np.asarray(p), tol=tol):
                raise fv.error(f"toe lies outside the bounds of surface {sname!r}", "p")
            p = _onto_surface(fv, p, srf, d)
        feet[leg] = FootState((p[0], p[1], p[2]), sname)
    return feet


def _onto_surface(fv: Validator, p: list[float], srf: Surface, d: float) -> list[float]:
    """The toe projected onto its surface's plane. Why: the planner's contact complementarity
    F·d = 0 is solved to 1e-6 m (F in m g), so a loaded toe left 0.02 mm off its surface (within the
    loader's 0.1 mm) keeps F·d above the tolerance in every round it stays loaded; the solve then
    takes 3x the iterations or avoids loading that leg. The offset is a typing slip, not a site."""
    if d == 0.0:
        return p
    if abs(d) > TOE_NOTE_M:
        log.warning("%s%s.p: toe is %.3f mm off surface %r; projected onto it (the planner needs it on the surface)",
                    f"{fv.source}: " if fv.source else "", fv.path, d * 1000, srf.name)
    q = np.asarray(p, dtype=float) - d * np.asarray(srf.normal, dtype=float)
    return [float(x) for x in q]


def surfaces_from(sv: Validator) -> dict[str, Surface]:
    """Validate a list of surfaces (scenario files and plan files share this)."""
    surfaces: dict[str, Surface] = {}
    for k in range(len(sv.sequence(min_length=1))):
        s = sv.child(k)
        s.reject_unknown(["name", "origin", "normal", "mu", "bounds"])
        name = s.string("name")
        if name in surfaces:
            raise s.error(f"surface name {name!r} is used twice", "name")
        origin = s.vector("origin", 3)
        normal = s.unit_vector("normal")
        bounds = None
        if s.has("bounds"):
            bv = s.child("bounds")
            verts = [bv.child(i).as_vector(3) for i in range(len(bv.sequence(min_length=3)))]
            for i, vert in enumerate(verts):
                if abs(float(np.dot(np.subtract(vert, origin), normal))) > 1e-3:
                    raise bv.child(i).error("vertex does not lie in the surface plane (more than 1 mm off)")
            bounds = tuple((x[0], x[1], x[2]) for x in verts)
        surf = Surface(name, (origin[0], origin[1], origin[2]), normal, s.number("mu", positive=True), bounds)
        if bounds is not None:
            a, b = surf.edge_halfplanes()  # type: ignore[misc]
            if np.any(a @ np.asarray(bounds).T > b[:, None] + 1e-9):
                raise s.child("bounds").error("polygon must be convex, vertices in order around it")
        surfaces[name] = surf
    return surfaces


def chain_reach(leg: Any) -> float:
    """Upper bound [m] on a toe's distance from its first joint's origin: the sum of the link lengths."""
    return float(sum(np.linalg.norm(j.xyz) for j in leg.joints[1:]) + np.linalg.norm(leg.toe))


def _hip_in_body(leg: Any) -> np.ndarray:
    """First joint's origin in the body frame [m]."""
    return np.asarray(leg.mount_xyz) + _rpy_matrix(leg.mount_rpy) @ np.asarray(leg.joints[0].xyz)


def _rpy_matrix(rpy: Any) -> np.ndarray:
    """R = Rz(yaw)·Ry(pitch)·Rx(roll), the robot description's convention."""
    from scipy.spatial.transform import Rotation

    r, p, y = (float(x) for x in rpy)
    return Rotation.from_euler("ZYX", [y, p, r]).as_matrix()


def _geometry_problems(robot: Robot, surfaces: dict[str, Surface], com: Any, rpy: Any, initial: dict[str, FootState],
                       goal: dict[str, FootState], settings: PlannerSettings, tol: float = 1e-4) -> list[str]:
    """What makes a scenario impossible before any solve, each naming the leg, the distance and the limit.

    Toes inside an (unbounded) surface; initial toes farther from their hip than the chain reaches
    (the initial body pose is given); goal toes that no body pose can reach: two goal toes farther
    apart than their hips' distance plus both reaches, or a goal toe farther from every hip position
    the step limits allow than the chain reaches. These are necessary conditions only: a scenario
    that passes can still be infeasible, but one that fails is certainly so.
    """
    out = []
    for stage, feet in (("initial", initial), ("goal", goal)):
        for leg, fs in feet.items():
            for s in surfaces.values():
                d = float(s.distance(np.asarray(fs.p)))
                if s.bounds is None and d < -tol:
                    out.append(f"{stage}.feet.{leg}.p: toe is {-d * 1000:.1f} mm inside surface {s.name!r} "
                               "(toes may touch a surface, not enter it)")
    R = _rpy_matrix(rpy)
    c0 = np.asarray(com, dtype=float)
    hips = {leg.name: _hip_in_body(leg) - np.asarray(robot.com) for leg in robot.legs}
    reach = {leg.name: chain_reach(leg) for leg in robot.legs}
    for leg, fs in initial.items():
        d = float(np.linalg.norm(np.asarray(fs.p) - (c0 + R @ hips[leg])))
        if d > reach[leg] + tol:
            out.append(f"initial.feet.{leg}.p: toe is {d:.3f} m from the {leg} hip in the initial body pose; "
                       f"the leg reaches at most {reach[leg]:.3f} m")
    names = list(goal)
    for a, leg_a in enumerate(names):
        for leg_b in names[a + 1:]:
            d = float(np.linalg.norm(np.asarray(goal[leg_a].p) - np.asarray(goal[leg_b].p)))
            lim = float(np.linalg.norm(hips[leg_a] - hips[leg_b])) + reach[leg_a] + reach[leg_b]
            if d > lim + tol:
                out.append(f"goal.feet: {leg_a} and {leg_b} goal toes are {d:.3f} m apart; with their hips "
                           f"{np.linalg.norm(hips[leg_a] - hips[leg_b]):.3f} m apart no body pose reaches both "
                           f"(at most {lim:.3f} m)")
    box = np.asarray(settings.step_limits.body) * settings.rounds  # the COM moves at most this far, per axis
    for leg, fs in goal.items():
        g = np.asarray(fs.p)
        nearest = np.clip(g, c0 - box, c0 + box)
        d = float(np.linalg.norm(g - nearest)) - float(np.linalg.norm(hips[leg]))
        if d > reach[leg] + tol:
            out.append(f"goal.feet.{leg}.p: toe is at least {d:.3f} m from the {leg} hip in any body pose the step "
                       f"limits allow in {settings.rounds} rounds; the leg reaches at most {reach[leg]:.3f} m")
    return out


def scenario_from_dict(data: dict[str, Any], robot: Robot, *, source: str | None = None,
                       sha256: str | None = None) -> Scenario:
    v = Validator(data, source=source)
    v.reject_unknown(["schema", "name", "description", "robot", "surfaces", "obstacles", "initial", "goal", "planner"])
    surfaces = surfaces_from(v.child("surfaces"))
    obstacles = obstacles_from(v.child("obstacles") if v.has("obstacles") else None)
    init = v.child("initial")
    init.reject_unknown(["com", "rpy", "feet"])
    com = init.vector("com", 3)
    rpy = init.vector("rpy", 3, default=(0.0, 0.0, 0.0))
    initial_feet = _foot_states(init.child("feet"), robot, surfaces)
    for leg, fs in initial_feet.items():
        if fs.surface is None:
            raise init.child("feet").child(leg).error("every foot must stand on a surface in the initial stance", "surface")
    goal = v.child("goal")
    goal.reject_unknown(["feet", "com"])
    goal_feet = _foot_states(goal.child("feet"), robot, surfaces)
    goal_com = goal.vector("com", 3) if goal.has("com") else None
    settings = planner_settings_from(v.child("planner"))
    unknown_legs = [leg for leg, _ in settings.step_limits.foot_per_leg if leg not in robot.leg_names]
    if unknown_legs:
        raise v.child("planner").child("step_limits").child("foot_per_leg").error(
            f"unknown leg(s) {unknown_legs}; the robot's legs are {list(robot.leg_names)}")
    _check_reach_radii(v.child("planner"), robot, com, rpy, initial_feet, settings)
    problems = _geometry_problems(robot, surfaces, com, rpy, initial_feet, goal_feet, settings)
    problems += _obstacle_problems(obstacles, initial_feet, goal_feet)
    if problems:
        where = f"{source}: " if source else ""
        raise ConfigError(where + "the scenario cannot be planned, before any solve:\n  " + "\n  ".join(problems)
                          + "\nfix the toe positions (or the surfaces) in the scenario file")
    return Scenario(
        name=v.string("name"), description=v.text("description"), robot=robot,
        surfaces=tuple(surfaces.values()), initial_com=(com[0], com[1], com[2]),
        initial_rpy=(rpy[0], rpy[1], rpy[2]), initial_feet=initial_feet, goal_feet=goal_feet,
        planner=settings, data=copy.deepcopy(data), source=source, sha256=sha256, obstacles=obstacles,
        goal_com=None if goal_com is None else (goal_com[0], goal_com[1], goal_com[2]),
    )


def _check_reach_radii(pv: Validator, robot: Robot, com: Any, rpy: Any, initial: dict[str, FootState],
                       settings: PlannerSettings, tol: float = 1e-6) -> None:
    """``planner.reach_radius_per_leg``: robot legs only, and the initial stance (a given body pose)
    must keep every such toe within its radius: else no plan can start (round 0 is not planned)."""
    radii = dict(settings.reach_radius_per_leg)
    if not radii:
        return
    rv = pv.child("reach_radius_per_leg")
    unknown = [leg for leg in radii if leg not in robot.leg_names]
    if unknown:
        raise rv.error(f"unknown leg(s) {unknown}; the robot's legs are {list(robot.leg_names)}")
    bad = reach_violations(robot, radii, com, rpy, {leg: fs.p for leg, fs in initial.items()}, tol)
    if bad:
        b = bad[0]
        raise rv.error(f"the initial stance already breaks it: {b.describe()} in the initial body pose; raise "
                       f"the radius to at least {b.distance:.4f} m or move initial.feet.{b.leg}.p", b.leg)


def _obstacle_problems(obstacles: tuple[Obstacle, ...], initial: dict[str, FootState], goal: dict[str, FootState],
                       tol: float = 1e-4) -> list[str]:
    """Initial or goal toes inside an obstacle volume (touching its boundary is allowed)."""
    out = []
    for stage, feet in (("initial", initial), ("goal", goal)):
        for leg, fs in feet.items():
            for o in obstacles:
                d = float(o.depth(np.asarray(fs.p)))
                if d > tol:
                    out.append(f"{stage}.feet.{leg}.p: toe is {d * 1000:.1f} mm inside obstacle {o.name!r}")
    return out
