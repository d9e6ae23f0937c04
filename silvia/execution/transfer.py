"""The postures a round trajectory commands that no plan round contains, checked before motion.

The planner (and ``silvia verify``) checks every leg at the rounds' own body poses only. Between
round j-1 and round j the executor (:mod:`.trajectory`) commands, per phase:

``transfer``  the body moves from round j-1's pose to round j's (linearly in s) with EVERY toe on
              its round j-1 point; the loads move from round j-1's to round j's. So every leg is at
              body poses no round has (s strictly between 0 and 1), and a leg that swings in round j
              still stands on its OLD toe at round j's pose (s = 1), unloading: a posture no round
              has at all. Its reach, joint limits and torque there are nowhere in the plan.
``lift``      round j's pose; a moving toe rises from its OLD point along the surface normal
              (unloaded): the same unverified posture, higher.
``carry``     round j's pose; the toe goes straight to above its target (unloaded, unverified).
``place``     round j's pose; the toe comes down onto its target, where round j verified it.
``clear``, ``touch``  (with ``idle_standoff_m`` > 0, :mod:`.idle`) round j-1's pose; a toe unloaded at its
              surface through round j leaves it to its hover point (and waits there through the
              transfer, unverified), and comes back down before the round that loads it.
``press``, ``touch press``  (with ``place_force_n`` > 0, :mod:`.press`) round j's (round j-1's) pose, toes
              fixed; the toes just put down press on, the others take the reaction: loads no round has.
``touch``, ``touch press``, ``spread``  after the last round (:func:`.phases.spread_phase_geometry`):
              idle toes come down, then the load moves onto every contacting leg.

:func:`transfer_reasons` samples those (leg, body pose, toe, load) tuples from the one description
of the phases that the trajectory is built on (:func:`.phases.round_phase_geometry`, before any
inverse kinematics or spline) and checks inverse kinematics within the robot description's joint
limits, the joint torque J^T f (+ J_w^T tau for a bar toe) against tau_max/S_tau with the load the
leg carries there, and the toe, femur and tibia against the plan's obstacles.
:func:`transfer_margins` reports how far the plan stays from each limit (docs/execution.md,
"Postures between the rounds"). The per-sample checks of the built trajectory
(:func:`.checks.check_path`) cover the same postures again on the spline itself; this check runs in
the gate, before any trajectory exists, and says which round, leg and phase and how to fix it.
"""
from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from silvia.kinematics import RobotKinematics, rpy_to_matrix
from silvia.obstacles import leg_link_segments
from silvia.plan import Plan
from silvia.robot import Robot
from silvia.scenario import chain_reach

from .checks import angular_jacobians
from .gate import PlanRejected
from .idle import carried, hovering_legs
from .path import TrajectoryOptions
from .phases import PhaseGeometry, round_phase_geometry, spread_phase_geometry

__all__ = ["PostureMargins", "Segment", "transfer_margins", "transfer_reasons", "unverified_segments"]

SAMPLES = 41  # per phase and leg; the postures are smooth in s (the trajectory's check samples the spline too)


@dataclass(frozen=True)
class Segment:
    """One leg through one phase of round ``round``: body poses, toe targets, loads (N samples)."""

    round: int
    phase: str
    leg: str
    s: np.ndarray          # (N,) path parameter of the phase
    com: np.ndarray        # (N, 3) world
    rpy: np.ndarray        # (N, 3)
    toe: np.ndarray        # (N, 3) world, where the trajectory puts the toe
    force: np.ndarray      # (N, 3) world, on the toe (zero in the swing phases)
    torque: np.ndarray     # (N, 3) a bar toe's contact torque (zero elsewhere)
    seed: np.ndarray       # (n,) the joint angles the trajectory starts this segment from (its branch)
    new: np.ndarray        # (N,) bool: a sample no plan round contains (the others silvia verify checked)


@dataclass(frozen=True)
class PostureMargins:
    """The least margins of a plan's unverified postures (None when the plan has no rounds)."""

    joint_limit_rad: float       # least distance of a joint from its limit (negative: outside)
    joint_limit_at: str
    torque_use: float            # largest |tau| / (tau_max/S_tau)
    torque_at: str
    obstacle_clearance_m: float | None  # least face-plane clearance of femur/tibia, and of the toe in the carry
    #                                     (None: no obstacles; a toe on a brick touches it by design)
    obstacle_at: str
    ik_failures: int             # samples out of reach within the joint limits
    reach_slack_m: float         # least (sum of link lengths) - (toe's distance from the first joint)
    reach_at: str


def unverified_segments(plan: Plan, opt: TrajectoryOptions = TrajectoryOptions(), n: int = SAMPLES) -> Iterator[Segment]:
    """Every (round, phase, leg) the trajectory commands at body poses or toe points no round has.

    Sampled from :func:`.phases.round_phase_geometry` and, after the last round (``round`` M + 1),
    :func:`.phases.spread_phase_geometry`: the geometry the trajectory itself is built on (idle
    toes' ``clear``/``touch`` phases and hover points included when ``opt.idle_standoff_m`` > 0, the
    presses when ``opt.place_force_n`` > 0). Transfer: every leg (all are between the two rounds'
    poses; the movers on their old toes, the idle toes at their hover points). The other phases: the
    legs whose toe moves in it, at the phase's body pose (the place ends where round j checked it,
    and is sampled with them), or, where no toe moves (``press``, ``touch press``, ``spread``), the
    legs whose load changes. Raises :class:`.gate.PlanRejected` when no swing lift clears the
    obstacles or no press distribution fits (as the trajectory build would)."""
    robot = plan.robot
    s = np.linspace(0.0, 1.0, n)

    def sampled(ph: PhaseGeometry, legs: tuple[str, ...], hover: tuple[str, ...]) -> Iterator[Segment]:
        com, rpy = ph.pose(s)
        j = ph.round
        for leg in legs:
            new = s > 0.0      # s = 0 is the previous phase's end (round j-1's posture for the first)
            if ph.name == "transfer" and not carried(plan, j, leg, opt.contact_tol_m) and leg not in hover:
                new = new & (s < 1.0)    # s = 1: round j's pose on the same toe, verified there
            elif ph.name == "place":
                new = new & (s < 1.0)    # the place ends on round j's toe
            force, torque = ph.load(robot.leg_names.index(leg), s)
            yield Segment(j, ph.name, leg, s, com, rpy, ph.toe(leg, s), force, torque,
                          np.asarray(plan.rounds[j - 1].legs[leg].q), new)

    legs = tuple(robot.leg_names)

    def which(ph: PhaseGeometry) -> tuple[str, ...]:
        return legs if ph.name == "transfer" else ph.moving or ph.reloaded(legs)

    for j in range(1, len(plan.rounds)):
        hover = hovering_legs(plan, j, opt)
        phases = round_phase_geometry(plan, j, opt)
        for ph in phases:                      # the idle toes' clear/touch (and press), then the transfer (every leg)
            yield from sampled(ph, which(ph), hover)
            if ph.name == "transfer":
                break
        swings = list(phases)                  # lift, carry, place, press (raises when no lift clears)
        for leg in robot.leg_names:            # leg by leg, as the reasons have always been listed
            for ph in swings:
                if leg in which(ph):
                    yield from sampled(ph, (leg,), hover)
    for ph in spread_phase_geometry(plan, opt):   # after the last round: touch, touch press, spread
        yield from sampled(ph, which(ph), ())


@dataclass(frozen=True)
class _Checked:
    seg: Segment
    q: np.ndarray            # (N, n) within the limits
    reached: np.ndarray      # (N,) bool
    short_m: np.ndarray      # (N,) how far the closest in-limit posture leaves the toe
    limit_gap: np.ndarray    # (N, n) distance of each joint from its nearer limit
    torque: np.ndarray       # (N, n) J^T f (+ J_w^T tau)
    reach_slack_m: np.ndarray  # (N,) the leg's length less the toe's distance from its first joint
    obstacle: list[tuple[str, str, np.ndarray]]  # (link, obstacle, depth (N,))


def _check(seg: Segment, robot: Robot, kin: RobotKinematics, obstacles: tuple) -> _Checked:
    lk = kin[seg.leg]
    rot = rpy_to_matrix(seg.rpy)
    p_body = np.einsum("nji,nj->ni", rot, seg.toe - seg.com) + np.asarray(robot.com)
    q, ok = lk.ik_batch(p_body, seed=seg.seed)
    short = np.linalg.norm(lk.fk(q) - p_body, axis=1)
    gap = np.minimum(q - lk.lower, lk.upper - q)
    jw = rot @ lk.jacobian(q)
    tau = np.einsum("nji,nj->ni", jw, seg.force)
    if np.any(seg.torque):
        tau = tau + np.einsum("nji,nj->ni", angular_jacobians(lk, rot, q)[1], seg.torque)
    depths: list[tuple[str, str, np.ndarray]] = []
    pts = lk.chain_points(q)                      # mount, joint origins, toe (body frame)
    slack = chain_reach(robot.leg(seg.leg)) - np.linalg.norm(p_body - pts[:, 1], axis=1)
    if obstacles:
        world = np.einsum("nij,nkj->nki", rot, pts - np.asarray(robot.com)) + seg.com[:, None, :]
        links = leg_link_segments(world, robot.leg(seg.leg).joint_names)
        for o in obstacles:
            depths.append(("toe", o.name, o.depth(world[:, -1])))
            depths.extend((link, o.name, o.segment_depths(a, b)) for link, a, b in links)
    return _Checked(seg, q, ok, short, gap, tau, slack, depths)


def _checked(plan: Plan, robot: Robot, opt: TrajectoryOptions, movers_only: bool = False) -> Iterator[_Checked]:
    kin = RobotKinematics(robot)
    for seg in unverified_segments(plan, opt):
        if movers_only and (seg.round >= len(plan.rounds) or not carried(plan, seg.round, seg.leg, opt.contact_tol_m)):
            continue
        yield _check(seg, robot, kin, tuple(plan.obstacles))


def _where(c: _Checked, i: int, plan: Plan) -> str:
    seg = c.seg
    at = f"round {seg.round}" if seg.round < len(plan.rounds) else f"after round {seg.round - 1}"
    return f"{at} {seg.leg}, phase '{seg.phase}' at s = {seg.s[i]:.2f}"


def _idle(plan: Plan, seg: Segment, opt: TrajectoryOptions) -> bool:
    """``seg``'s leg hovers off its surface in round ``seg.round`` or touches down from its hover point."""
    return seg.leg in hovering_legs(plan, seg.round, opt) or seg.leg in hovering_legs(plan, seg.round - 1, opt)


def _what(seg: Segment, plan: Plan, opt: TrajectoryOptions) -> str:
    j = seg.round
    sd = opt.idle_standoff_m * 1000
    m = len(plan.rounds) - 1
    if seg.phase in ("press", "touch press"):
        pose = j if seg.phase == "press" else j - 1
        return (f"{seg.leg} at round {pose}'s pose with its share of the press of the toes just put down "
                f"({opt.place_force_n:g} N each, executor.yaml swing.place_force_n), a load no plan round contains")
    if seg.phase == "spread":
        return (f"the spread after round {m} moves {seg.leg}'s load to the distribution over every contacting leg with "
                "the least peak torque use, a load no plan round contains")
    if j > m:                                           # the touch before the spread
        return (f"{seg.leg}'s idle toe comes down from {sd:.0f} mm off its surface before the spread loads it, at "
                f"round {m}'s body pose, a posture no plan round contains")
    if seg.phase == "transfer":
        if _idle(plan, seg, opt) and not carried(plan, j, seg.leg, opt.contact_tol_m) \
                and plan.rounds[j].legs[seg.leg].state != "stance":
            return (f"the body moves from round {j - 1}'s pose to round {j}'s with {seg.leg}'s idle toe held {sd:.0f} mm "
                    "off its surface (executor.yaml swing.idle_standoff_m), a posture no plan round contains")
        return (f"the body moves from round {j - 1}'s pose to round {j}'s with {seg.leg}'s toe on its round-{j - 1} "
                "point, a posture no plan round contains")
    if seg.phase not in ("lift", "carry", "place"):     # an idle toe's 'clear' or 'touch' (or both at once)
        if plan.rounds[j].legs[seg.leg].state == "stance":
            return (f"{seg.leg}'s idle toe comes down from {sd:.0f} mm off its surface before round {j} loads it, at "
                    f"round {j - 1}'s body pose, a posture no plan round contains")
        return (f"{seg.leg}'s idle toe leaves its surface to wait {sd:.0f} mm off it (executor.yaml "
                f"swing.idle_standoff_m) at round {j - 1}'s body pose, a posture no plan round contains")
    return {"lift": f"{seg.leg}'s toe lifts off its round-{j - 1} point at round {j}'s body pose",
            "carry": f"{seg.leg}'s toe is carried from above its round-{j - 1} point to above its round-{j} point at "
                     f"round {j}'s body pose",
            "place": f"{seg.leg}'s toe comes down onto its round-{j} point"}[seg.phase] + ", a posture no plan round contains"


def _fix(seg: Segment, robot: Robot, plan: Plan, opt: TrajectoryOptions) -> str:
    j = seg.round
    idle = ("; or set executor.yaml swing.idle_standoff_m to 0 (idle toes then stay on their surfaces)"
            if _idle(plan, seg, opt) else "")
    if seg.phase == "transfer":
        return (f"plan again (silvia plan) with a smaller body step between rounds {j - 1} and {j} (the scenario's "
                f"planner step_limits body/rotation), or another sequence{idle}")
    if seg.phase in ("press", "touch press"):
        return (f"lower executor.yaml swing.place_force_n ({opt.place_force_n:g} N; 0: no press), or plan again "
                "(silvia plan) with another sequence")
    if seg.phase == "spread":
        return "plan again (silvia plan) with another sequence (the spread loads the last round's contacts)"
    if seg.phase not in ("lift", "carry", "place"):
        return (f"lower executor.yaml swing.idle_standoff_m ({opt.idle_standoff_m * 1000:.0f} mm; 0 keeps idle toes on "
                "their surfaces), or plan again (silvia plan) with another sequence")
    h = robot.motion.swing_clearance_m * 1000 if robot.motion else 0.0
    return (f"the swing rises {h:.0f} mm (or more over an obstacle) above the surfaces: plan again (silvia plan) with "
            f"a smaller body or foot step in round {j} (step_limits) or another sequence, or lower the robot "
            f"description's motion.swing_clearance_m{idle}")


def transfer_reasons(plan: Plan, robot: Robot, opt: TrajectoryOptions = TrajectoryOptions()) -> list[str]:
    """Why the postures between the rounds must not be commanded (empty: they are fine).

    One reason per (round, leg, phase, kind): out of reach within the joint limits, a joint torque
    above tau_max/S_tau with the load the leg carries there, a toe or link inside an obstacle."""
    prm = plan.parameters
    tau_lim = prm.tau_max / prm.s_tau
    out: list[str] = []
    try:
        for c in _checked(plan, robot, opt):
            seg, names = c.seg, robot.leg(c.seg.leg).joint_names
            new = seg.new
            bad = np.nonzero(~c.reached & new)[0]
            if bad.size:
                i = int(bad[np.argmax(c.short_m[bad])])
                lk = RobotKinematics(robot)[seg.leg]
                rot = rpy_to_matrix(seg.rpy[i])
                target = rot.T @ (seg.toe[i] - seg.com[i]) + np.asarray(robot.com)
                q_near, short = lk.ik_numeric(target, seeds=[c.q[i], seg.seed])     # the closest within the limits
                gap = np.minimum(q_near - lk.lower, lk.upper - q_near)
                at = [f"{names[k]} at its limit {math.degrees(q_near[k]):.1f} deg"
                      for k in range(len(names)) if gap[k] <= 1e-6]
                out.append(f"{_where(c, i, plan)}: out of reach within the robot description's joint limits: the closest "
                           f"posture within them ({', '.join(at) if at else 'no joint at a limit: past the leg length'}) "
                           f"leaves the toe {short * 1000:.1f} mm from its point; {_what(seg, plan, opt)}; {_fix(seg, robot, plan, opt)}")
            use = np.abs(c.torque) / tau_lim
            over = (c.reached & new)[:, None] & (np.abs(c.torque) > tau_lim + opt.torque_tol_nm)
            if over.any():
                i, k = np.unravel_index(int(np.argmax(np.where(over, use, -1.0))), use.shape)
                out.append(f"{_where(c, int(i), plan)}: {names[k]} needs {c.torque[i, k]:+.2f} N·m with the "
                           f"{np.linalg.norm(seg.force[i]):.1f} N the leg still carries there, above tau_max/S_tau = "
                           f"{tau_lim:.2f} N·m; {_what(seg, plan, opt)}; {_fix(seg, robot, plan, opt)}")
            for link, name, depth in c.obstacle:
                inside = c.reached & new & (depth > opt.obstacle_tol_m)
                if inside.any():
                    i = int(np.argmax(np.where(inside, depth, -np.inf)))
                    out.append(f"{_where(c, i, plan)}: {seg.leg}'s {link} is {depth[i] * 1000:.1f} mm inside obstacle "
                               f"{name!r} (tolerance {opt.obstacle_tol_m * 1000:.1f} mm); {_what(seg, plan, opt)}; {_fix(seg, robot, plan, opt)}")
    except PlanRejected as e:   # no swing lift clears the obstacles
        out.extend(e.reasons)
    return out


def transfer_margins(plan: Plan, robot: Robot, opt: TrajectoryOptions = TrajectoryOptions(), *,
                     movers_only: bool = False) -> PostureMargins:
    """How far the unverified postures (``Segment.new``) stay from the limits :func:`transfer_reasons` checks.

    ``movers_only``: only the legs that swing in the round (their transfer on the old toe, lift,
    carry, place), not the other legs at the transfer's intermediate poses."""
    prm = plan.parameters
    tau_lim = prm.tau_max / prm.s_tau
    gap, gap_at, use, use_at, clear, clear_at, fails = math.inf, "", 0.0, "", math.inf, "", 0
    reach, reach_at = math.inf, ""
    for c in _checked(plan, robot, opt, movers_only):
        names = robot.leg(c.seg.leg).joint_names
        new = c.seg.new
        if not new.any():
            continue
        fails += int(np.count_nonzero(~c.reached & new))
        g = np.where(new[:, None], c.limit_gap, np.inf)
        i, k = np.unravel_index(int(np.argmin(g)), g.shape)
        if g[i, k] < gap:
            gap, gap_at = float(g[i, k]), f"{_where(c, int(i), plan)} {names[k]}"
        r = np.where(new, c.reach_slack_m, np.inf)
        i = int(np.argmin(r))
        if r[i] < reach:
            reach, reach_at = float(r[i]), _where(c, i, plan)
        u = np.where(new[:, None], np.abs(c.torque) / tau_lim, 0.0)
        i, k = np.unravel_index(int(np.argmax(u)), u.shape)
        if u[i, k] > use:
            use, use_at = float(u[i, k]), f"{_where(c, int(i), plan)} {names[k]}"
        for link, name, depth in c.obstacle:
            if link == "toe" and c.seg.phase != "carry":
                continue          # a toe standing on (or lifting off, placed on) a brick's top touches it
            d = np.where(new, depth, -np.inf)
            i = int(np.argmax(d))
            if -d[i] < clear:
                clear, clear_at = float(-depth[i]), f"{_where(c, i, plan)} {link} / {name}"
    return PostureMargins(gap, gap_at, use, use_at, None if math.isinf(clear) else clear, clear_at, fails, reach,
                          reach_at)
