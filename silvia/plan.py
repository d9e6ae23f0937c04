"""Plan files: ``format: silvia-plan/1``, self-contained YAML.

A plan carries everything needed to check it without the planner: the robot description and the
scenario copied in (with sha256 of their source files), the parameters, the sequence, solver
statistics and the rounds. Round 0 is the initial stance. Per round: ``com`` (world), ``rpy``
(R = Rz(yaw)·Ry(pitch)·Rx(roll); body origin = com - R·com_b) and per leg ``p`` (toe, world, m),
``f`` (contact force on the toe, world, N), ``surface`` (name or null), ``state`` (stance|swing),
``q`` (joint angles, rad), ``tau_c`` (contact torque on the toe about the toe point, world, N·m:
written for every leg of a robot with bar toes, required for its bar legs, absent = zero for
point toes, :mod:`silvia.bartoe`), and the round's ``margin`` (support margin, :mod:`silvia.margin`, in
units of m·g; ``margin_weakest`` names the disturbance direction that limits it).

``parameters`` hold every planner setting in effect when the plan was made (after command-line
overrides): the verifier reads its limits there. ``scenario.file_as_written`` is the scenario
file as the user wrote it, before overrides, kept for the record (round 0 is checked against its
initial stance).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from silvia.obstacles import Obstacle, obstacle_dict, obstacles_from
from silvia.robot import Robot, robot_from_dict
from silvia.scenario import Surface, surfaces_from
from silvia.yamlio import Validator, atomic_write_text, dump_yaml, load_yaml_file

__all__ = ["LegRound", "Plan", "PlanParameters", "Round", "load_plan", "plan_to_dict", "write_plan"]

PLAN_FORMAT = "silvia-plan/1"


@dataclass(frozen=True)
class LegRound:
    p: np.ndarray  # (3,) m, world
    f: np.ndarray  # (3,) N, world
    surface: str | None
    state: str  # "stance" | "swing"
    q: np.ndarray  # (n,) rad
    tau: np.ndarray = field(default_factory=lambda: np.zeros(3))  # (3,) N·m, world: contact torque (bar toes)


@dataclass(frozen=True)
class Round:
    index: int
    com: np.ndarray  # (3,) m
    rpy: np.ndarray  # (3,) rad
    legs: dict[str, LegRound]
    margin: float | None = None  # support margin [m·g] (silvia.margin); None: not computed
    margin_weakest: str | None = None  # the disturbance direction that limits it ("+Mx", ...)


@dataclass(frozen=True)
class PlanParameters:
    s_mu: float
    s_tau: float
    tau_max: float  # N·m per joint
    switchability: bool
    torque_model: str
    reach_model: str
    max_jt_inf: float  # m, the constant the bound model used
    rounds: int
    step_limits: dict[str, Any]  # body [m]x3, rotation [rad]x3, foot [m]
    goal_tolerance: float  # m
    force_threshold: float  # fraction of m g
    move_threshold: float  # m
    min_support_legs: int = 0  # every round j >= 1 kept this many loaded legs (0: off)
    min_support_force: float = 0.05  # of m g: the load that counted a leg as support
    min_margin: float = 0.0  # support margin every round had to keep (the limit in effect)
    margin_length: float = 1.0  # m, L of the support margin (moments are in units of m·g·L)
    settings: dict[str, Any] = field(default_factory=dict)  # every other planner setting in effect


@dataclass
class Plan:
    robot: Robot
    surfaces: tuple[Surface, ...]
    goal: dict[str, np.ndarray]  # leg -> goal toe position, m
    goal_surfaces: dict[str, str | None]
    parameters: PlanParameters
    sequence: str
    lifted: list[list[str]]
    rounds: list[Round]
    solver: dict[str, Any] = field(default_factory=dict)
    scenario_data: dict[str, Any] = field(default_factory=dict)
    scenario_source: dict[str, Any] = field(default_factory=dict)
    robot_source: dict[str, Any] = field(default_factory=dict)
    created: str = ""
    source: str | None = None
    obstacles: tuple[Obstacle, ...] = ()  # volumes no toe or leg link enters (silvia.obstacles)

    def surface(self, name: str) -> Surface:
        for s in self.surfaces:
            if s.name == name:
                return s
        raise KeyError(name)


def _floats(a: Any, nd: int = 9) -> list[float]:
    return [round(float(x), nd) for x in np.asarray(a, dtype=float).ravel()]


def _surface_dict(s: Surface) -> dict[str, Any]:
    d: dict[str, Any] = {"name": s.name, "origin": _floats(s.origin), "normal": _floats(s.normal), "mu": float(s.mu)}
    if s.bounds is not None:
        d["bounds"] = [_floats(v) for v in s.bounds]
    return d


def plan_to_dict(plan: Plan) -> dict[str, Any]:
    pr = plan.parameters
    return {
        "format": PLAN_FORMAT,
        "created": plan.created,
        "robot": {**plan.robot_source, "description": plan.robot.data},
        "scenario": {
            **plan.scenario_source,
            "surfaces": [_surface_dict(s) for s in plan.surfaces],
            **({"obstacles": [obstacle_dict(o) for o in plan.obstacles]} if plan.obstacles else {}),
            "goal": {leg: {"p": _floats(p), "surface": plan.goal_surfaces.get(leg)} for leg, p in plan.goal.items()},
            "note": "file_as_written is the scenario file as written, before command-line overrides; "
                    "the settings the planner used are under parameters",
            "file_as_written": plan.scenario_data,
        },
        "parameters": {
            "s_mu": pr.s_mu, "s_tau": pr.s_tau, "tau_max": pr.tau_max, "switchability": pr.switchability,
            "torque_model": pr.torque_model, "reach_model": pr.reach_model, "max_jt_inf": pr.max_jt_inf,
            "rounds": pr.rounds, "mass": plan.robot.mass, "gravity": plan.robot.gravity,
            "step_limits": pr.step_limits, "goal_tolerance": pr.goal_tolerance,
            "force_threshold": pr.force_threshold, "move_threshold": pr.move_threshold,
            "min_support": {"legs": pr.min_support_legs, "force": pr.min_support_force},
            "min_margin": pr.min_margin, "margin_length": pr.margin_length,
            **pr.settings,
        },
        "sequence": plan.sequence,
        "lifted": plan.lifted,
        "solver": plan.solver,
        "rounds": [
            {
                "round": r.index,
                "com": _floats(r.com),
                "rpy": _floats(r.rpy),
                "margin": None if r.margin is None else round(float(r.margin), 6),
                "margin_weakest": r.margin_weakest,
                "legs": {
                    leg: {"p": _floats(lr.p), "f": _floats(lr.f, 6), "surface": lr.surface, "state": lr.state,
                          "q": _floats(lr.q),
                          **({"tau_c": _floats(lr.tau, 6)} if plan.robot.toe_contact.bar_legs() else {})}
                    for leg, lr in r.legs.items()
                },
            }
            for r in plan.rounds
        ],
    }


def write_plan(plan: Plan, path: str | Path) -> Path:
    """Write atomically (temporary file, then rename): never a half-written plan."""
    return atomic_write_text(path, "# SiLVIA transition plan. Check it with: silvia verify THIS_FILE\n" + dump_yaml(plan_to_dict(plan)))


def _finite_vec(v: Validator, key: str, n: int | None) -> np.ndarray:
    return np.array(v.vector(key, n), dtype=float)


def _surface_ref(v: Validator, names: set[str]) -> str | None:
    """A leg's ``surface``: null or the name of one of the plan's surfaces."""
    if not v.has("surface"):
        return None
    surf = v.name("surface")
    if surf not in names:
        raise v.error(f"unknown surface {surf!r}; the plan's surfaces are {sorted(names)}", "surface")
    return surf


def _lifted(v: Validator, legs: tuple[str, ...]) -> list[list[str]]:
    """``lifted``: per round, the legs lifted (names of the robot's legs)."""
    if not v.has("lifted"):
        return []
    lv = v.child("lifted")
    out = []
    for i in range(len(lv.sequence())):
        entry = lv.child(i).names()
        unknown = [x for x in entry if x not in legs]
        if unknown:
            raise lv.child(i).error(f"unknown leg(s) {unknown}; the robot's legs are {list(legs)}")
        out.append(entry)
    return out


def _mapping(v: Validator, key: str) -> dict[str, Any]:
    return dict(v.child(key).mapping()) if v.has(key) else {}


_PARAMETER_FIELDS = {
    "s_mu", "s_tau", "tau_max", "switchability", "torque_model", "reach_model", "max_jt_inf", "rounds", "mass",
    "gravity", "step_limits", "goal_tolerance", "force_threshold", "move_threshold", "min_support", "min_margin",
    "margin_length",
}


def _check_reach_radii(pv: Validator, robot: Robot, settings: dict[str, Any]) -> None:
    """``parameters.reach_radius_per_leg`` (silvia.leg_reach), when recorded: robot legs, radii in m
    (``silvia verify`` checks every round's toes against them). Stored back as {leg: float}."""
    if "reach_radius_per_leg" not in settings:
        return
    rv = pv.child("reach_radius_per_leg")
    radii = {leg: rv.number(leg, positive=True) for leg in rv.mapping()}
    unknown = [leg for leg in radii if leg not in robot.leg_names]
    if unknown:
        raise rv.error(f"unknown leg(s) {unknown}; the robot's legs are {list(robot.leg_names)}")
    settings["reach_radius_per_leg"] = radii


def load_plan(path: str | Path) -> Plan:
    """Read and validate a plan file; every error names the field (``rounds[2].legs.LF.f``)."""
    p = Path(path)
    data = load_yaml_file(p, expect_schema=PLAN_FORMAT)
    v = Validator(data, source=str(p))
    rv = v.child("robot")
    robot = robot_from_dict(rv.raw("description"), source=str(p), field_prefix="robot.description")
    sv = v.child("scenario")
    surface_map = surfaces_from(sv.child("surfaces"))
    surfaces, names = list(surface_map.values()), set(surface_map)
    goal_v = sv.child("goal")
    goal_v.reject_unknown(list(robot.leg_names))
    goal, goal_s = {}, {}
    for leg in robot.leg_names:
        gl = goal_v.child(leg)
        gl.reject_unknown(["p", "surface"])
        goal[leg] = _finite_vec(gl, "p", 3)
        goal_s[leg] = _surface_ref(gl, names)
    pv = v.child("parameters")
    sl = pv.child("step_limits")
    params = PlanParameters(
        s_mu=pv.number("s_mu", positive=True), s_tau=pv.number("s_tau", positive=True),
        tau_max=pv.number("tau_max", positive=True), switchability=pv.boolean("switchability"),
        torque_model=pv.string("torque_model", choices=["full", "bound"]),
        reach_model=pv.string("reach_model", choices=["full", "sphere"]),
        max_jt_inf=pv.number("max_jt_inf", positive=True), rounds=pv.integer("rounds", minimum=1),
        step_limits={"body": list(sl.vector("body", 3, positive=True)),
                     "rotation": list(sl.vector("rotation", 3, positive=True)),
                     "foot": sl.number("foot", positive=True),
                     **({"foot_per_leg": {leg: sl.child("foot_per_leg").number(leg, positive=True)
                                          for leg in sl.child("foot_per_leg").mapping()}}
                        if sl.has("foot_per_leg") else {})},
        goal_tolerance=pv.number("goal_tolerance", positive=True),
        force_threshold=pv.number("force_threshold", positive=True),
        move_threshold=pv.number("move_threshold", positive=True),
        min_support_legs=pv.child("min_support").integer("legs", minimum=0),
        min_support_force=pv.child("min_support").number("force", positive=True),
        min_margin=pv.number("min_margin", nonnegative=True),
        margin_length=pv.number("margin_length", positive=True),
        settings={k: val for k, val in pv.mapping().items() if k not in _PARAMETER_FIELDS},
    )
    _check_reach_radii(pv, robot, params.settings)
    for key, expect in (("mass", robot.mass), ("gravity", robot.gravity)):
        got = pv.number(key, positive=True)
        if not math.isclose(got, expect, rel_tol=1e-9):
            raise pv.error(f"{key} {got:g} disagrees with the robot description's {expect:g}", key)
    rounds_v = v.child("rounds")
    rounds = []
    for j in range(len(rounds_v.sequence(min_length=1))):
        r = rounds_v.child(j)
        idx = r.integer("round")
        if idx != j:
            raise r.error(f"rounds must be numbered 0, 1, 2, ... in order; entry {j} says round {idx}", "round")
        legs_v = r.child("legs")
        legs_v.reject_unknown(list(robot.leg_names))
        legs = {}
        for leg in robot.leg_names:
            lv = legs_v.child(leg)
            lv.reject_unknown(["p", "f", "surface", "state", "q", "tau_c"])
            surf = _surface_ref(lv, names)
            state = lv.string("state", choices=["stance", "swing"])
            if state == "stance" and surf is None:
                raise lv.error("a stance foot must name the surface it stands on", "surface")
            nq = len(robot.leg(leg).joints)
            if leg in robot.toe_contact.bar_legs() and not lv.has("tau_c"):
                raise lv.error(f"missing: {leg} has a bar toe (robot.description toe_contact), so the plan must record "
                               "its contact torque tau_c [N·m, world]; plan again with this robot", "tau_c")
            tau = _finite_vec(lv, "tau_c", 3) if lv.has("tau_c") else np.zeros(3)
            legs[leg] = LegRound(_finite_vec(lv, "p", 3), _finite_vec(lv, "f", 3), surf, state, _finite_vec(lv, "q", nq),
                                 tau)
        rm = r.mapping()
        margin = r.number("margin", nonnegative=True) if rm.get("margin") is not None else None
        weakest = rm.get("margin_weakest")
        rounds.append(Round(idx, _finite_vec(r, "com", 3), _finite_vec(r, "rpy", 3), legs, margin,
                            None if weakest is None else str(weakest)))
    if len(rounds) != params.rounds + 1:
        raise rounds_v.error(f"expected {params.rounds + 1} rounds (0..{params.rounds}), got {len(rounds)}")
    for key in ("name", "source", "sha256"):
        if sv.has(key):
            sv.text(key, max_length=4096)
    for key in ("source", "sha256"):
        if rv.has(key):
            rv.text(key, max_length=4096)
    return Plan(
        robot=robot, surfaces=tuple(surfaces), goal=goal, goal_surfaces=goal_s, parameters=params,
        sequence=v.string("sequence"), lifted=_lifted(v, robot.leg_names), rounds=rounds,
        solver=_mapping(v, "solver"),
        scenario_data=_mapping(sv, "file_as_written") if sv.has("file_as_written") else _mapping(sv, "description"),
        scenario_source={k: sv.mapping().get(k) for k in ("name", "source", "sha256")},
        robot_source={k: rv.mapping().get(k) for k in ("source", "sha256")},
        created=v.text("created"), source=str(p),
        obstacles=obstacles_from(sv.child("obstacles") if sv.has("obstacles") else None),
    )
