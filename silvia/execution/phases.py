"""The geometry of a round's motion phases, before any inverse kinematics or spline: ONE source.

Per round j and phase (``clear``/``touch`` and ``touch press`` for idle toes (:mod:`.idle`),
``transfer``, ``lift``, ``carry``, ``place``, ``press`` (:mod:`.press`)), and after the last round
(:func:`spread_phase_geometry`: ``touch``, ``touch press``, ``spread``): the body pose, every toe's
target and every leg's load at both ends; all of them are linear in the phase's geometric parameter
s (s = sigma(u), the minimum-jerk law of :mod:`.path`). :mod:`.trajectory` fits its waypoints and
splines to exactly these targets and :mod:`.transfer` (the gate's check of the postures between
the rounds) samples the same :class:`PhaseGeometry` objects, so the gate checks what will be
commanded.
"""
from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from silvia.bartoe import bar_toe_of
from silvia.kinematics import RobotKinematics
from silvia.plan import Plan, Round
from silvia.scenario import Surface

from .checks import ToesOfS, surface_at
from .distribution import NoDistribution, Pose, spread_forces
from .gate import PlanRejected
from .idle import carried, hover_point, hovering_legs
from .path import TrajectoryOptions
from .press import contact_of, placed_and_pressed, press_after
from .swing import swing_lift

__all__ = ["PhaseGeometry", "carried", "forces_of", "line", "placed_toes", "round_end_forces", "round_phase_geometry",
           "spread_phase_geometry", "torques_of"]

_PRESS_WHY = ("body and toes fixed, so the posture and J are constant: the torques J^T f are linear in s, and the "
              "forces move linearly from those carried to a distribution that balances gravity with every toe inside "
              "its friction cone mu/S_mu and every joint within tau_max/S_tau (silvia.execution.press); every instant "
              "lies between the two")
_SWING_WHY = ("the body stays at the round's planned pose on the round's loaded legs with their planned forces "
              "(the equilibrium silvia verify checked); the swing legs carry no force, so only their reach, "
              "joint limits and clearance from the surfaces change, and those are checked at samples")


@dataclass(frozen=True)
class PhaseGeometry:
    """One phase of round ``round`` (M + 1: after the last round, :func:`spread_phase_geometry`): ends
    of the body pose, the toe targets and the loads (linear in s).

    ``forces``/``torques``: (L, 3) arrays in leg order (ON the toe, world; torques: bar toes);
    ``toes``: toe targets per leg at s = 0 and s = 1; ``contacts``: the toes held on their surfaces
    (checked for drift); ``moving``: the legs whose toe target changes in this phase."""

    round: int
    name: str
    why_safe: str
    waypoints: int
    com: tuple[np.ndarray, np.ndarray]
    rpy: tuple[np.ndarray, np.ndarray]
    forces: tuple[np.ndarray, np.ndarray]
    torques: tuple[np.ndarray, np.ndarray]
    toes: tuple[dict[str, np.ndarray], dict[str, np.ndarray]]
    contacts: dict[str, Surface]
    moving: tuple[str, ...]

    def toes_of_s(self, s: float) -> dict[str, np.ndarray]:
        """Every toe's target at s (what the trajectory's inverse kinematics puts the toes on)."""
        a, b = self.toes
        return {leg: a[leg] + s * (b[leg] - a[leg]) for leg in a}

    def toe(self, leg: str, s: np.ndarray) -> np.ndarray:
        """(N, 3) ``leg``'s toe target at the samples ``s`` (N,)."""
        a, b = self.toes[0][leg], self.toes[1][leg]
        return a + np.asarray(s)[:, None] * (b - a)

    def pose(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(com (N, 3), rpy (N, 3)) at the samples ``s``."""
        s = np.asarray(s)[:, None]
        return self.com[0] + s * (self.com[1] - self.com[0]), self.rpy[0] + s * (self.rpy[1] - self.rpy[0])

    def reloaded(self, legs: tuple[str, ...]) -> tuple[str, ...]:
        """The legs (of ``legs``, in leg order) whose force or contact torque changes in this phase."""
        return tuple(leg for i, leg in enumerate(legs) if np.any(self.forces[0][i] != self.forces[1][i])
                     or np.any(self.torques[0][i] != self.torques[1][i]))

    def load(self, i: int, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(force (N, 3), contact torque (N, 3)) of the leg with index ``i`` at the samples ``s``."""
        s = np.asarray(s)[:, None]
        f0, f1 = self.forces[0][i], self.forces[1][i]
        t0, t1 = self.torques[0][i], self.torques[1][i]
        return f0 + s * (f1 - f0), t0 + s * (t1 - t0)


def line(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> ToesOfS:
    """Toes linear in s from ``a`` to ``b``."""
    return lambda s: {leg: a[leg] + s * (b[leg] - a[leg]) for leg in a}


def forces_of(plan: Plan, r: Round) -> np.ndarray:
    """Planned forces (L, 3) of round r (zero on the unloaded legs)."""
    return np.array([r.legs[leg].f if r.legs[leg].state == "stance" else np.zeros(3) for leg in plan.robot.leg_names])


def torques_of(plan: Plan, r: Round) -> np.ndarray:
    """Contact torques (L, 3) of the stance bar toes (zero elsewhere: the gate refused any other)."""
    return np.array([r.legs[leg].tau if r.legs[leg].state == "stance" and bar_toe_of(plan.robot, leg) is not None
                     else np.zeros(3) for leg in plan.robot.leg_names])


def placed_toes(plan: Plan, opt: TrajectoryOptions, j: int) -> dict[str, np.ndarray]:
    """Where each toe is at the start of round j (j = M + 1: after the last): round j-1's planned
    point (a placed toe too: its press is a force, :mod:`.press`), an idle toe's hover point for one
    that hovered through round j-1 (:mod:`.idle`)."""
    prev = plan.rounds[j - 1]
    toes = {leg: prev.legs[leg].p for leg in plan.robot.leg_names}
    for leg in hovering_legs(plan, j - 1, opt):
        toes[leg] = hover_point(plan, j - 1, leg, opt)
    return toes


def round_end_forces(plan: Plan, j: int, opt: TrajectoryOptions, kin: RobotKinematics | None = None) -> np.ndarray:
    """Forces (L, 3) at the end of round j (0..M): the plan's, or, when round j's place put toes down
    and ``opt.place_force_n`` > 0, its press distribution (:mod:`.press`): what round j+1 starts from."""
    r = plan.rounds[j]
    f = forces_of(plan, r)
    pressed = placed_and_pressed(plan, j, opt)
    if not pressed:
        return f
    return press_after(plan, r, opt, f, torques_of(plan, r), pressed, f"round {j} phase 'press'", kin)


def _touch_press(plan: Plan, r: Round, opt: TrajectoryOptions, forces: np.ndarray, touching: list[str], where: str,
                 start: dict[str, np.ndarray], contacts: dict[str, Surface], j: int) -> PhaseGeometry:
    """After idle toes touched down at round ``r``'s pose: they press on (:mod:`.press`), body and toes fixed."""
    f1 = press_after(plan, r, opt, forces, torques_of(plan, r), tuple(touching), where)
    t = torques_of(plan, r)
    return PhaseGeometry(
        j, "touch press", f"{' '.join(touching)} press on their surfaces with {opt.place_force_n:g} N "
        f"(executor.yaml swing.place_force_n) before anything else loads them; {_PRESS_WHY}", opt.waypoints_swing,
        (r.com, r.com), (r.rpy, r.rpy), (forces, f1), (t, t), (start, start), contacts, ())


def _contacts_at_start(plan: Plan, opt: TrajectoryOptions, prev: Round) -> dict[str, Surface]:
    out = {}
    for leg, lr in prev.legs.items():
        if lr.state == "stance":
            out[leg] = plan.surface(lr.surface)  # type: ignore[arg-type]
        else:
            s = surface_at(plan, lr.p, opt.contact_tol_m)
            if s is not None:
                out[leg] = s
    return out


def _idle_moves(plan: Plan, opt: TrajectoryOptions, j: int,
                start: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], list[str], list[str]]:
    """Before round j's transfer (:mod:`.idle`): the toes that touch down (they hovered in round j-1
    and round j loads them: onto their planned point, then the ``touch press``) and the toes that
    clear (idle in round j, on their surface now: to their hover point). Returns (toes after,
    touching, clearing)."""
    before, now = hovering_legs(plan, j - 1, opt), hovering_legs(plan, j, opt)
    after = dict(start)
    touching = [leg for leg in before if plan.rounds[j].legs[leg].state == "stance"]
    clearing = [leg for leg in now if leg not in before]
    for leg in touching:
        after[leg] = plan.rounds[j].legs[leg].p
    for leg in clearing:
        after[leg] = hover_point(plan, j, leg, opt)
    return after, touching, clearing


def round_phase_geometry(plan: Plan, j: int, opt: TrajectoryOptions, *,
                         swing_clearance_m: float | None = None) -> Iterator[PhaseGeometry]:
    """The phases of round j (1..M) in execution order, each as :class:`PhaseGeometry`.

    ``swing_clearance_m``: the nominal swing height (the robot in use's ``motion.swing_clearance_m``;
    None: the plan's robot description's).

    A generator: the swing heights (:func:`.swing.swing_lift`, which raises :class:`.gate.PlanRejected`
    when no lift clears the obstacles) are computed after the idle and transfer phases are yielded,
    so a consumer has checked those first."""
    prev, cur = plan.rounds[j - 1], plan.rounds[j]
    legs = plan.robot.leg_names
    surfaces0 = _contacts_at_start(plan, opt, prev)      # every toe on a surface at its planned point of round j-1
    f_prev, f_cur = round_end_forces(plan, j - 1, opt), forces_of(plan, cur)   # round j-1 ends pressed (.press)
    t_prev, t_cur = torques_of(plan, prev), torques_of(plan, cur)
    hover_before, hover_now = hovering_legs(plan, j - 1, opt), hovering_legs(plan, j, opt)
    start = placed_toes(plan, opt, j)   # the toes on their round j-1 points, the idle ones off their surface
    pressed, touching, clearing = _idle_moves(plan, opt, j, start)
    in_air = (set(hover_before) | set(hover_now)) - set(touching)   # idle toes, off their surfaces in the transfer
    contacts = {leg: s for leg, s in surfaces0.items() if leg not in in_air}
    # where the transfer takes each toe: its planned point, an idle toe's hover point
    toes0 = {leg: (hover_point(plan, j, leg, opt) if leg in hover_now else
                   pressed[leg] if leg in in_air else prev.legs[leg].p) for leg in legs}

    def moved(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> tuple[str, ...]:
        return tuple(leg for leg in legs if float(np.linalg.norm(b[leg] - a[leg])) > 1e-9)

    if touching or clearing:
        moving = set(touching) | set(clearing)
        name = ", ".join(n for n, ls in (("touch", touching), ("clear", clearing)) if ls)
        what = "; ".join(x for x in (f"{' '.join(touching)} touch down before round {j} loads them" if touching else "",
                                     f"{' '.join(clearing)} clear their surfaces: unloaded through round {j}"
                                     if clearing else "") if x)
        yield PhaseGeometry(
            j, name, f"{what}. The body stays at round {j - 1}'s pose on its loaded legs with their forces (the "
            "equilibrium silvia verify checked); the idle toes carry no force in the plan, so only their reach, "
            "joint limits and clearance change, and those are checked at samples", opt.waypoints_swing,
            (prev.com, prev.com), (prev.rpy, prev.rpy), (f_prev, f_prev), (t_prev, t_prev), (start, pressed),
            {leg: s for leg, s in contacts.items() if leg not in moving}, moved(start, pressed))
    if touching and opt.place_force_n > 0.0:
        press = _touch_press(plan, prev, opt, f_prev, touching, f"round {j} phase 'touch press'", pressed, contacts, j)
        yield press
        f_prev = press.forces[1]
    yield PhaseGeometry(
        j, "transfer", "every contacting toe is fixed while the body pose and the contact forces move linearly in s "
        "from round j-1 to round j: the sum of the forces and their moment about the COM are then linear in s too, so "
        "both rounds' equilibrium gives equilibrium at every s, and a convex combination of forces inside the convex "
        "friction cones stays inside them; joint torques, limits and contact drift are checked at samples",
        opt.waypoints_transfer, (prev.com, cur.com), (prev.rpy, cur.rpy), (f_prev, f_cur), (t_prev, t_cur),
        (pressed, toes0), contacts, moved(pressed, toes0))

    movers = [leg for leg in legs if carried(plan, j, leg, opt.contact_tol_m)]
    if not movers:
        return
    h = swing_clearance_m if swing_clearance_m is not None else (
        plan.robot.motion.swing_clearance_m if plan.robot.motion else 0.0)
    stance_now = {leg: s for leg, s in contacts.items() if leg not in movers}
    start_pt, lift_pt, above_pt, end_pt = dict(toes0), dict(toes0), dict(toes0), dict(toes0)
    for leg in movers:
        p0, p1 = prev.legs[leg].p, cur.legs[leg].p     # a toe that hovered lifts from its hover point
        s0 = surfaces0.get(leg)
        s1 = surface_at(plan, p1, opt.contact_tol_m)
        lift_pt[leg], above_pt[leg], _ = swing_lift(
            f"round {j} phase 'carry'", leg, p0, None if s0 is None else np.asarray(s0.normal), p1,
            None if s1 is None else np.asarray(s1.normal), h, plan.obstacles, opt, plan.source)
        end_pt[leg] = p1
    for name, a, b, nwp in (("lift", start_pt, lift_pt, opt.waypoints_swing),
                            ("carry", lift_pt, above_pt, 2 * opt.waypoints_swing - 1),
                            ("place", above_pt, end_pt, opt.waypoints_swing)):
        if max(np.linalg.norm(b[leg] - a[leg]) for leg in movers) <= 1e-9:
            continue
        yield PhaseGeometry(j, name, f"{name}: {_SWING_WHY}", nwp, (cur.com, cur.com), (cur.rpy, cur.rpy),
                            (f_cur, f_cur), (t_cur, t_cur), (a, b), stance_now, moved(a, b))
    pressed_now = placed_and_pressed(plan, j, opt)
    if pressed_now:
        on = dict(stance_now)
        for leg in pressed_now:
            on[leg] = surface_at(plan, cur.legs[leg].p, opt.contact_tol_m)  # type: ignore[assignment]
        yield PhaseGeometry(
            j, "press", f"{' '.join(pressed_now)} press on their surfaces with {opt.place_force_n:g} N (executor.yaml "
            f"swing.place_force_n); {_PRESS_WHY}", opt.waypoints_swing, (cur.com, cur.com), (cur.rpy, cur.rpy),
            (f_cur, round_end_forces(plan, j, opt)), (t_cur, t_cur), (end_pt, end_pt), on, ())


def spread_phase_geometry(plan: Plan, opt: TrajectoryOptions,
                          posture: dict[str, np.ndarray] | None = None) -> Iterator[PhaseGeometry]:
    """After the last round M (``round`` M + 1): idle toes ``touch`` down and press on (``touch press``),
    then the ``spread`` moves the load onto every contacting leg with the least peak torque use
    (:func:`.distribution.spread_forces`, J at ``posture``, leg -> joint angles at the planned toes;
    None: the plan's angles of round M). Body and toes stay at round M's pose and planned points."""
    m = len(plan.rounds) - 1
    last = plan.rounds[m]
    legs = plan.robot.leg_names
    f_end, t_end = round_end_forces(plan, m, opt), torques_of(plan, last)
    start = placed_toes(plan, opt, m + 1)
    toes = {leg: last.legs[leg].p for leg in legs}
    contacts = {}
    for leg in legs:
        srf = contact_of(plan, last, leg, opt.contact_tol_m)
        if srf is not None:
            contacts[leg] = srf
    hovered = list(hovering_legs(plan, m, opt))
    if hovered:          # idle toes touch down first (:mod:`.idle`): the spread loads them
        yield PhaseGeometry(
            m + 1, "touch", f"{' '.join(hovered)} touch down before the spread loads them; the body stays on the last "
            "round's loaded legs with their forces (the equilibrium silvia verify checked)", opt.waypoints_swing,
            (last.com, last.com), (last.rpy, last.rpy), (f_end, f_end), (t_end, t_end), (start, toes),
            {leg: c for leg, c in contacts.items() if leg not in hovered}, tuple(hovered))
        if opt.place_force_n > 0.0:
            press = _touch_press(plan, last, opt, f_end, hovered, f"after round {m} phase 'touch press'", toes,
                                 contacts, m + 1)
            yield press
            f_end = press.forces[1]
    q = posture if posture is not None else {leg: last.legs[leg].q for leg in legs}
    try:
        f_spread = spread_forces(plan, RobotKinematics(plan.robot), Pose(last.com, last.rpy, toes, q), contacts)
    except NoDistribution as e:
        raise PlanRejected([f"spread after round {m}: {e.why}"], source=plan.source) from e
    yield PhaseGeometry(
        m + 1, "spread", "body and toes fixed, so the posture and J are constant: the torques J^T f are linear in s "
        "and the forces move linearly between two distributions that both balance gravity inside the friction cones "
        "and the torque limits; every instant lies between them", opt.waypoints_swing, (last.com, last.com),
        (last.rpy, last.rpy), (f_end, f_spread), (t_end, np.zeros_like(f_end)), (toes, toes), contacts, ())
