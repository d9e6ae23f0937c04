"""From a plan to joint trajectories: motion phases, VJM goals and quintic B-splines.

A :class:`RoundTrajectory` moves the robot from round j-1 to round j of a plan through phases
that keep it in static equilibrium at every instant (docs/execution.md, "Phases"):

``transfer``  body pose and contact forces move linearly (in a common path parameter s) from
              round j-1 to round j, every contacting toe fixed; the legs that swing in round j
              are unloaded, the legs that landed at the end of round j-1 (carrying their press) take
              their round-j load.
``lift``      the swing toes rise along their surface normals by ``motion.swing_clearance_m``, or
              higher where the carry would pass too close to an obstacle (:mod:`.swing`).
``carry``     the swing toes move in a straight line to above their targets.
``place``     the swing toes come down along the target normals and touch with zero force.
``press``     the placed toes press on with executor.yaml's ``swing.place_force_n``, the others
              take the reaction within the limits (:mod:`.press`): a commanded force distribution.

The phases' geometry (body pose, toe targets and loads at both ends of each phase, idle toes'
``clear``/``touch``/``touch press`` included) comes from :func:`.phases.round_phase_geometry` (and
:func:`.phases.spread_phase_geometry` after the last round), which the gate's check of the postures
between the rounds (:mod:`.transfer`) samples too.

Joint trajectories are quintic interpolating B-splines (:func:`scipy.interpolate.make_interp_spline`)
through waypoints computed by inverse kinematics (each seeded with the previous one), with zero
velocity and acceleration at both ends of every phase. Within a phase the geometric parameter is
s = sigma(u) with the minimum-jerk law sigma(u) = 10u^3 - 15u^4 + 6u^5 and u = (t - t_start)/T; T
is the shortest duration that keeps every joint (goal and expected posture) within the robot
description's velocity and acceleration limits on a dense resampling.

Sampling is numpy only: each phase spline is stored as local Taylor polynomials and evaluated by
Horner's rule (see :meth:`RoundTrajectory.sample` for the contract).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterator

import numpy as np

from drivers.servo_map import ServoMap
from silvia.errors import ConfigError, KinematicsError
from silvia.kinematics import RobotKinematics, rpy_to_matrix
from silvia.plan import Plan
from silvia.robot import Robot

from .checks import BuildContext, ToesOfS, angular_jacobians, check_path
from .gate import PlanRejected
from .path import Phase, PhasePath, RoundTrajectory, TimedPhase, TrajectoryOptions, TrajectorySample, min_jerk, scale_time
from .phases import PhaseGeometry, forces_of, round_phase_geometry, spread_phase_geometry, torques_of
from .phases import placed_toes as _placed_toes
from .stiffness import JointStiffness
from .vjm import vjm_offsets

__all__ = [
    "Phase",
    "RoundTrajectory",
    "TrajectoryOptions",
    "TrajectorySample",
    "build_round_trajectories",
    "min_jerk",
    "settle_trajectory",
    "spread_trajectory",
]

log = logging.getLogger(__name__)


def _ik_all(ctx: BuildContext, com: np.ndarray, rpy: np.ndarray, toes: dict[str, np.ndarray], seed: np.ndarray) -> np.ndarray:
    q = np.empty_like(seed)
    for leg, sl in ctx.slices.items():
        q[sl] = ctx.kin.ik_world(leg, com, rpy, toes[leg], seeds=[seed[sl]])
    return q


def _goal(ctx: BuildContext, rpy: np.ndarray, q: np.ndarray, forces: np.ndarray, torques: np.ndarray) -> np.ndarray:
    fd = {leg: forces[i] for i, leg in enumerate(ctx.robot.leg_names)}
    td = {leg: torques[i] for i, leg in enumerate(ctx.robot.leg_names)}
    return q + vjm_offsets(ctx.kin, rpy, q, fd, ctx.k, td)



def _ik_batch(ctx: BuildContext, leg: str, com: np.ndarray, rot: np.ndarray, targets: np.ndarray, q_start: np.ndarray,
              where: str, s: np.ndarray) -> np.ndarray:
    """Joint angles (N, 3) of ``leg`` putting its toe at ``targets`` (N, 3, world) for body poses (com, rot).

    The end posture is solved first (seeded with the start); all waypoints are then refined
    together by damped Newton steps from the joint-space interpolation between the two ends, and
    any waypoint that does not converge is solved alone, seeded with the previous waypoint.
    """
    lk = ctx.kin[leg]
    p_body = np.einsum("nji,nj->ni", rot, targets - com) + np.asarray(ctx.robot.com)
    tol = 1e-7
    try:
        q_end = lk.ik(p_body[-1], seeds=[q_start])
    except KinematicsError as e:
        raise PlanRejected([f"{where} at s = 1.00: {e}"], source=ctx.plan.source) from e
    q = q_start + s[:, None] * (q_end - q_start)
    eye = 1e-9 * np.eye(lk.n)
    for _ in range(20):
        e = p_body - lk.fk(q)
        if np.linalg.norm(e, axis=1).max() < tol:
            break
        jac = lk.jacobian(q)
        jt = jac.transpose(0, 2, 1)
        step = np.linalg.solve(jt @ jac + eye, np.einsum("nij,nj->ni", jt, e)[..., None])[..., 0]
        q = np.clip(q + step, lk.lower, lk.upper)
    err = np.linalg.norm(p_body - lk.fk(q), axis=1)
    q[0] = q_start
    for i in np.nonzero(err > tol)[0]:
        if i == 0:
            continue
        try:
            q[i] = lk.ik(p_body[i], seeds=[q[i - 1]])
        except KinematicsError as e:
            raise PlanRejected([f"{where} at s = {s[i]:.2f}: {e}"], source=ctx.plan.source) from e
    return q


def _make_path(ctx: BuildContext, where: str, n_wp: int, com: tuple[np.ndarray, np.ndarray], rpy: tuple[np.ndarray, np.ndarray],
               forces: tuple[np.ndarray, np.ndarray], torques: tuple[np.ndarray, np.ndarray], toes_of_s: ToesOfS,
               seed: np.ndarray) -> tuple[PhasePath, np.ndarray]:
    """Waypoints by IK at s = sigma(u_k), u_k uniform, starting exactly at ``seed``; returns the path
    and the last posture. Refuses a joint step between waypoints larger than max_waypoint_step_rad
    (inverse kinematics changed solution branch)."""
    u = np.linspace(0.0, 1.0, n_wp)
    s = min_jerk(u)
    c = com[0] + s[:, None] * (com[1] - com[0])
    r = rpy[0] + s[:, None] * (rpy[1] - rpy[0])
    rot = rpy_to_matrix(r)
    f = forces[0] + s[:, None, None] * (forces[1] - forces[0])  # (N, L, 3)
    tc = torques[0] + s[:, None, None] * (torques[1] - torques[0])  # (N, L, 3), bar toes
    toes = [toes_of_s(float(x)) for x in s]
    q = np.empty((n_wp, seed.size))
    goal = np.empty_like(q)
    for li, leg in enumerate(ctx.robot.leg_names):
        sl = ctx.slices[leg]
        q[:, sl] = _ik_batch(ctx, leg, c, rot, np.array([t[leg] for t in toes]), seed[sl], where, s)
        jw = rot @ ctx.kin[leg].jacobian(q[:, sl])
        held = np.einsum("nji,nj->ni", jw, f[:, li])
        if np.any(tc[:, li]):  # a bar toe's passive torque: the springs hold J_w^T tau too (VJM)
            held += np.einsum("nji,nj->ni", angular_jacobians(ctx.kin[leg], rot, q[:, sl])[1], tc[:, li])
        goal[:, sl] = q[:, sl] - held / ctx.k[sl]
    step = np.abs(np.diff(q, axis=0))
    if step.size and step.max() > ctx.opt.max_waypoint_step_rad:
        i, k = np.unravel_index(int(np.argmax(step)), step.shape)
        raise PlanRejected([f"{where} at s = {s[i + 1]:.2f}: inverse kinematics jumps {ctx.joint_names[k]} by "
                            f"{math.degrees(step[i, k]):.1f} deg between waypoints (another solution branch)"],
                           source=ctx.plan.source)
    return PhasePath(u, np.hstack([q, goal]), forces, com, rpy, ctx.robot.leg_names, torques), q[-1]


def _round_phases(ctx: BuildContext, j: int, q_start: np.ndarray) -> tuple[list[TimedPhase], np.ndarray]:
    """Round j's phases: the geometry of :func:`.phases.round_phase_geometry` (the same the gate's
    :mod:`.transfer` check samples), waypoints by inverse kinematics, splines, checked at samples."""
    return _phases(ctx, round_phase_geometry(ctx.plan, j, ctx.opt, swing_clearance_m=ctx.limits.swing_clearance_m),
                   q_start, f"round {j}")


def _phases(ctx: BuildContext, geometry: Iterator[PhaseGeometry], q_start: np.ndarray,
            label: str) -> tuple[list[TimedPhase], np.ndarray]:
    out: list[TimedPhase] = []
    t_acc = 0.0
    q = q_start
    for ph in geometry:
        where = f"{label} phase {ph.name!r}"
        path, q = _make_path(ctx, where, ph.waypoints, ph.com, ph.rpy, ph.forces, ph.torques, ph.toes_of_s, q)
        tp = TimedPhase(ph.name, ph.why_safe, path, 0.0, 1.0, False)
        d = scale_time(tp, ctx.limits, ctx.opt)
        tp.t_end = d  # duration; RoundTrajectory assigns absolute times
        check_path(ctx, where, tp, ph.contacts, d, t_acc, ph.toes_of_s)
        t_acc += d
        out.append(tp)
    return out, q


def _context(plan: Plan, stiffness: JointStiffness, robot: Robot, servo_map: ServoMap,
             options: TrajectoryOptions) -> BuildContext:
    if robot.motion is None:
        raise ConfigError("the robot description has no 'motion:' section (swing_clearance_m, joint_velocity_rad_s, "
                          "joint_acceleration_rad_s2, min_leg_singular_value_m); add it (see silvia/robots/silvia.yaml)",
                          source=robot.source, field="motion")
    names = tuple(j.name for leg in robot.legs for j in leg.joints)
    if tuple(servo_map.joint_names) != names or tuple(stiffness.joint_names) != names:
        raise ConfigError(f"joint order differs: robot {list(names)}, servo map {list(servo_map.joint_names)}, "
                          f"stiffness {list(stiffness.joint_names)}", source=robot.source)
    slices, i = {}, 0
    for leg in robot.legs:
        slices[leg.name] = slice(i, i + len(leg.joints))
        i += len(leg.joints)
    ctx = BuildContext(plan, robot, RobotKinematics(robot), np.asarray(stiffness.k, dtype=float),
               np.asarray(stiffness.saturation_torque_nm, dtype=float), robot.motion, options, slices,
               np.concatenate([leg.lower for leg in robot.legs]), np.concatenate([leg.upper for leg in robot.legs]),
               names)
    return ctx


def placed_toes(ctx: BuildContext, j: int) -> dict[str, np.ndarray]:
    """Where each toe is at the start of round j (:func:`.phases.placed_toes`)."""
    return _placed_toes(ctx.plan, ctx.opt, j)


def _round_posture(ctx: BuildContext, j: int, toes: dict[str, np.ndarray] | None = None) -> np.ndarray:
    r = ctx.plan.rounds[j]
    seed = np.concatenate([r.legs[leg].q for leg in ctx.robot.leg_names])
    return _ik_all(ctx, r.com, r.rpy, toes or {leg: r.legs[leg].p for leg in ctx.robot.leg_names}, seed)


def build_round_trajectories(plan: Plan, stiffness: JointStiffness, robot: Robot, servo_map: ServoMap,
                             options: TrajectoryOptions = TrajectoryOptions()) -> list[RoundTrajectory]:
    """One trajectory per round 1..M (list index i is round i + 1), checked before motion.

    Raises :class:`PlanRejected` with the round, phase, time and reason of every problem found
    (a posture out of reach or limits, a torque or friction limit broken at a sample, a contact
    that drifts, a swing toe inside a surface, a loaded leg near a singularity).
    """
    ctx = _context(plan, stiffness, robot, servo_map, options)
    try:
        q = _round_posture(ctx, 0)
    except KinematicsError as e:
        raise PlanRejected([f"round 0: {e}"], source=plan.source) from e
    out = []
    for j in range(1, len(plan.rounds)):
        try:
            timed, q = _round_phases(ctx, j, q)
        except PlanRejected as e:
            ctx.reasons.extend(e.reasons)
            break
        out.append(RoundTrajectory(j, timed, ctx.joint_names, ctx.limits, options, robot.leg_names))
    if ctx.reasons:
        raise PlanRejected(ctx.reasons, source=plan.source)
    log.info("built %d round trajectories, %.1f s in all", len(out), sum(t.duration_s for t in out))
    return out


def settle_trajectory(present_rad: np.ndarray, plan: Plan, stiffness: JointStiffness, robot: Robot,
                      servo_map: ServoMap, options: TrajectoryOptions = TrajectoryOptions()) -> RoundTrajectory:
    """Round 0: from the adopted posture (goals = ``present_rad``) to the round-0 VJM goals.

    The goal moves from ``present_rad`` to the planned round-0 posture plus its VJM offsets; the
    expected posture from ``present_rad`` to the planned posture. The expected forces are the
    planned round-0 forces throughout (they are reached at the end). Refused when the robot is
    farther than ``options.settle_max_deviation_rad`` from the round-0 posture on any joint.
    """
    ctx = _context(plan, stiffness, robot, servo_map, options)
    present = np.asarray(present_rad, dtype=float)
    if present.shape != ctx.lower.shape or not np.all(np.isfinite(present)):
        raise ConfigError(f"present posture must be {ctx.lower.size} finite angles in joint order, got {present.tolist()}")
    r0 = plan.rounds[0]
    try:
        q0 = _round_posture(ctx, 0)
    except KinematicsError as e:
        raise PlanRejected([f"round 0: {e}"], source=plan.source) from e
    g0 = _goal(ctx, r0.rpy, q0, forces_of(plan, r0), torques_of(plan, r0))
    dev = np.abs(present - q0)
    far = [f"{ctx.joint_names[i]} is {math.degrees(dev[i]):.1f} deg from the plan's initial stance"
           for i in np.nonzero(dev > options.settle_max_deviation_rad)[0]]
    if far:
        raise PlanRejected(far + [f"the robot must stand within {math.degrees(options.settle_max_deviation_rad):.0f} deg "
                                  "of the plan's round-0 posture before the settle"], source=plan.source)
    n_wp = options.waypoints_swing
    u = np.linspace(0.0, 1.0, n_wp)
    s = min_jerk(u)[:, None]
    rows = np.hstack([present + s * (q0 - present), present + s * (g0 - present)])
    f0 = forces_of(plan, r0)
    t0 = torques_of(plan, r0)
    path = PhasePath(u, rows, (f0, f0), (r0.com, r0.com), (r0.rpy, r0.rpy), robot.leg_names, (t0, t0))
    tp = TimedPhase("settle", "the planned round-0 stance with its planned forces (checked by silvia verify); the goals "
                "move from the adopted posture to the round-0 VJM goals so the springs take up the planned load",
                path, 0.0, 1.0, False)
    return RoundTrajectory(0, [tp], ctx.joint_names, ctx.limits, options, robot.leg_names)  # type: ignore[attr-defined]


def spread_trajectory(plan: Plan, stiffness: JointStiffness, robot: Robot, servo_map: ServoMap,
                      options: TrajectoryOptions = TrajectoryOptions(),
                      start_rad: np.ndarray | None = None) -> RoundTrajectory:
    """After the last round: shift the load onto every contacting leg (the legs placed in the last
    round carry only their press, :mod:`.press`), with the least peak torque use
    (:func:`.distribution.spread_forces`).

    The phases of :func:`.phases.spread_phase_geometry` (which the gate's :mod:`.transfer` check
    samples too), starting at the end state of the last round trajectory: idle toes' ``touch`` and
    ``touch press`` when a toe hovers through the last round, then ``spread``. Body and toes stay
    fixed, so the joint posture is constant and only the VJM goals move: with the posture fixed, J
    is constant and the torques J^T f(s) are linear in s, so the two end distributions (each in
    equilibrium, inside the cones and the torque limits) bound every instant.

    ``start_rad``: the posture the last round trajectory ends in (its final ``expected_rad``). Pass
    it: the round trajectories follow each leg's inverse kinematics continuously from round 0, so
    a leg whose planned last-round joint angles are on another IK branch (the planner may flip a
    knee) ends on the branch it started on, and a spread seeded from the plan's angles would begin
    with a jump of the whole knee (1.03 rad on the incline plan). Without it the plan's angles seed
    the posture (the same whenever the plan keeps its branches).
    """
    ctx = _context(plan, stiffness, robot, servo_map, options)
    last = plan.rounds[-1]
    try:
        start = placed_toes(ctx, len(plan.rounds))
        if start_rad is None:
            q = _round_posture(ctx, len(plan.rounds) - 1, start)
        else:
            q = _ik_all(ctx, last.com, last.rpy, start, np.asarray(start_rad, dtype=float))
        toes = {leg: last.legs[leg].p for leg in robot.leg_names}
        end_posture = (_round_posture(ctx, len(plan.rounds) - 1) if start_rad is None
                       else _ik_all(ctx, last.com, last.rpy, toes, q))      # at the planned toes, on q's branches
    except KinematicsError as e:
        raise PlanRejected([f"round {last.index}: {e}"], source=plan.source) from e
    # the spread's J: the plan's angles, as the gate's check (:mod:`.transfer`) has it, unless this leg ended on
    # another IK branch (the LP's optimum is not unique: a 1e-9 rad difference can pick another distribution)
    posture = {leg: (end_posture[sl] if np.abs(end_posture[sl] - last.legs[leg].q).max() > 1e-6 else last.legs[leg].q)
               for leg, sl in ctx.slices.items()}
    timed, _ = _phases(ctx, spread_phase_geometry(plan, options, posture), q, f"after round {last.index}")
    if ctx.reasons:
        raise PlanRejected(ctx.reasons, source=plan.source)
    return RoundTrajectory(last.index, timed, ctx.joint_names, ctx.limits, options, robot.leg_names)
