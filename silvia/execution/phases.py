"""The geometry of a round's motion phases, before any inverse kinematics or spline: ONE source.

Per round j and phase (``clear``/``touch`` for idle toes (:mod:`.idle`), ``transfer``, ``lift``,
``carry``, ``place``): the body pose, every toe's target and every leg's load at both ends; all of
them are linear in the phase's geometric parameter s (s = sigma(u), the minimum-jerk law of
:mod:`.path`). :mod:`.trajectory` fits its waypoints and splines to exactly these targets and
:mod:`.transfer` (the gate's check of the postures between the rounds) samples the same
:class:`PhaseGeometry` objects, so the gate checks what will be commanded.
"""
from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from silvia.bartoe import bar_toe_of
from silvia.plan import Plan, Round
from silvia.scenario import Surface

from .checks import ToesOfS, surface_at
from .idle import carried, hover_point, hovering_legs
from .path import TrajectoryOptions
from .swing import swing_lift

__all__ = ["PhaseGeometry", "carried", "forces_of", "line", "placed_toes", "round_phase_geometry", "torques_of"]

_SWING_WHY = ("the body stays at the round's planned pose on the round's loaded legs with their planned forces "
              "(the equilibrium silvia verify checked); the swing legs carry no force, so only their reach, "
              "joint limits and clearance from the surfaces change, and those are checked at samples")


@dataclass(frozen=True)
class PhaseGeometry:
    """One phase of round ``round``: ends of the body pose, the toe targets and the loads (linear in s).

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
    point, ``place_depth_m`` into its surface for a toe that round's place phase put down, an idle
    toe's hover point for one that hovered through round j-1 (:mod:`.idle`)."""
    tol = opt.contact_tol_m
    prev = plan.rounds[j - 1]
    toes = {leg: prev.legs[leg].p for leg in plan.robot.leg_names}
    hovered = hovering_legs(plan, j - 1, opt)
    for leg in plan.robot.leg_names:
        if leg in hovered:
            toes[leg] = hover_point(plan, j - 1, leg, opt)
        elif j - 1 >= 1 and carried(plan, j - 1, leg, tol):
            srf = surface_at(plan, toes[leg], tol)
            if srf is not None:
                toes[leg] = toes[leg] - opt.place_depth_m * np.asarray(srf.normal)
    return toes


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
    and round j loads them: to ``place_depth_m`` into their surface) and the toes that clear (idle in
    round j, on their surface now: to their hover point). Returns (toes after, touching, clearing)."""
    before, now = hovering_legs(plan, j - 1, opt), hovering_legs(plan, j, opt)
    after = dict(start)
    touching = [leg for leg in before if plan.rounds[j].legs[leg].state == "stance"]
    clearing = [leg for leg in now if leg not in before]
    for leg in touching:
        srf = surface_at(plan, plan.rounds[j].legs[leg].p, opt.contact_tol_m)
        after[leg] = plan.rounds[j].legs[leg].p - opt.place_depth_m * np.asarray(srf.normal)  # type: ignore[union-attr]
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
    f_prev, f_cur = forces_of(plan, prev), forces_of(plan, cur)
    t_prev, t_cur = torques_of(plan, prev), torques_of(plan, cur)
    hover_before, hover_now = hovering_legs(plan, j - 1, opt), hovering_legs(plan, j, opt)
    start = placed_toes(plan, opt, j)   # the toes placed in round j-1 start pressed in, the idle ones off their surface
    pressed, touching, clearing = _idle_moves(plan, opt, j, start)
    in_air = (set(hover_before) | set(hover_now)) - set(touching)   # idle toes, off their surfaces in the transfer
    contacts = {leg: s for leg, s in surfaces0.items() if leg not in in_air}
    # where the transfer takes each toe: its planned point (pressed toes go back to it with the load), an idle
    # toe's hover point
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
        end_pt[leg] = p1 - opt.place_depth_m * np.asarray(s1.normal) if s1 is not None else p1
    for name, a, b, nwp in (("lift", start_pt, lift_pt, opt.waypoints_swing),
                            ("carry", lift_pt, above_pt, 2 * opt.waypoints_swing - 1),
                            ("place", above_pt, end_pt, opt.waypoints_swing)):
        if max(np.linalg.norm(b[leg] - a[leg]) for leg in movers) <= 1e-9:
            continue
        yield PhaseGeometry(j, name, f"{name}: {_SWING_WHY}", nwp, (cur.com, cur.com), (cur.rpy, cur.rpy),
                            (f_cur, f_cur), (t_cur, t_cur), (a, b), stance_now, moved(a, b))
