"""From a plan to joint trajectories: motion phases, VJM goals and quintic B-splines.

A :class:`RoundTrajectory` moves the robot from round j-1 to round j of a plan through phases
that keep it in static equilibrium at every instant (docs/execution.md, "Phases"):

``transfer``  body pose and contact forces move linearly (in a common path parameter s) from
              round j-1 to round j, every contacting toe fixed; the legs that swing in round j
              are unloaded, the legs that landed at the end of round j-1 (with zero force) take
              their round-j load.
``lift``      the swing toes rise along their surface normals by ``motion.swing_clearance_m``.
``carry``     the swing toes move in a straight line to above their targets.
``place``     the swing toes come down along the target normals and touch with zero force.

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

import bisect
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import make_interp_spline

from drivers.servo_map import ServoMap
from silvia.errors import ConfigError, KinematicsError
from silvia.kinematics import RobotKinematics, rpy_to_matrix
from silvia.plan import Plan, Round
from silvia.robot import MotionLimits, Robot
from silvia.scenario import Surface

from .gate import PlanRejected
from .stiffness import JointStiffness
from .vjm import body_stiffness, vjm_offsets

__all__ = [
    "Phase",
    "RoundTrajectory",
    "TrajectoryOptions",
    "TrajectorySample",
    "build_round_trajectories",
    "min_jerk",
    "settle_trajectory",
]

log = logging.getLogger(__name__)
DEGREE = 5


def min_jerk(u: float | np.ndarray) -> float | np.ndarray:
    """sigma(u) = 10u^3 - 15u^4 + 6u^5: 0 -> 1 with zero velocity and acceleration at both ends."""
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


def _min_jerk_d1(u: np.ndarray) -> np.ndarray:
    return 30.0 * u * u * (1.0 - u) ** 2


def _min_jerk_d2(u: np.ndarray) -> np.ndarray:
    return 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u)


@dataclass(frozen=True)
class TrajectoryOptions:
    """Numerical settings of trajectory building and checking (not physical constants).

    The physical limits (clearance, joint velocity and acceleration) come from the robot
    description's ``motion:`` section; friction and torque limits from the plan.
    """

    waypoints_transfer: int = 17  # IK waypoints of the transfer phase
    waypoints_swing: int = 9  # IK waypoints of the lift and place phases (carry gets 2x)
    check_oversampling: int = 4  # feasibility is checked at this many points per waypoint interval
    time_margin: float = 1.02  # durations are stretched by this factor beyond the limit
    min_phase_s: float = 0.1  # s, shortest phase
    contact_drift_m: float = 1e-3  # a contacting toe may move this much between waypoints
    contact_tol_m: float = 1e-4  # a toe this close to a surface is on it
    torque_tol_nm: float = 1e-3  # as silvia verify
    friction_tol_n: float = 1e-3
    joint_tol_rad: float = 1e-6
    settle_max_deviation_rad: float = 0.35  # the settle refuses to start farther from round 0
    max_waypoint_step_rad: float = 0.6  # a larger joint step between IK waypoints is a branch jump
    swing_path_tol_m: float = 5e-3  # a swing toe may leave its straight path by this much between waypoints
    require_held_body: bool = True  # refuse samples where the contacts leave a body motion unsprung
    held_body_rel_eig: float = 1e-6  # smallest/largest eigenvalue of the scaled body stiffness
    held_body_length_m: float = 0.2  # m, scales rotations against translations in that test


@dataclass(frozen=True)
class Phase:
    name: str
    t_start: float  # s, from the start of the round trajectory
    t_end: float
    why_safe: str


@dataclass(frozen=True)
class TrajectorySample:
    t: float  # s, the time asked for
    goal_rad: np.ndarray  # (n,) what is sent: expected posture plus VJM offsets
    expected_rad: np.ndarray  # (n,) the posture the compliant robot should reach (tracking error)
    expected_forces: dict[str, np.ndarray]  # leg -> (3,) N, world, force ON the toe (0 when unloaded)
    phase: str
    phase_progress: float  # 0..1, fraction of the phase's time
    progress: float  # 0..1, fraction of the round trajectory's time
    com: np.ndarray  # (3,) m, expected centre of mass (world)
    rpy: np.ndarray  # (3,) rad, expected body orientation


class _PhasePath:
    """One phase's geometry over its path parameter u in [0, 1] (time-linear when executed forward).

    ``q`` rows are [expected (n) | goal (n)] at the waypoints u_k; forces, COM and rpy are linear in
    s = sigma(u) between their two end values.
    """

    def __init__(self, u: np.ndarray, q: np.ndarray, forces: tuple[np.ndarray, np.ndarray],
                 com: tuple[np.ndarray, np.ndarray], rpy: tuple[np.ndarray, np.ndarray], legs: Sequence[str]):
        zero = np.zeros(q.shape[1])
        self.spline = make_interp_spline(u, q, k=DEGREE, bc_type=([(1, zero), (2, zero)], [(1, zero), (2, zero)]))
        knots = np.unique(self.spline.t[DEGREE:-DEGREE])
        self.x = knots  # interval boundaries
        self.xl = knots[:-1].tolist()
        mids = 0.5 * (knots[:-1] + knots[1:])
        self.mids = mids
        # Taylor coefficients about each interval's midpoint, highest power first (Horner)
        self.c = np.stack([self.spline(mids, nu=m) / math.factorial(m) for m in range(DEGREE, -1, -1)])
        self.n = q.shape[1] // 2
        self.f0, self.df = forces[0], forces[1] - forces[0]
        self.c0, self.dc = com[0], com[1] - com[0]
        self.r0, self.dr = rpy[0], rpy[1] - rpy[0]
        self.legs = tuple(legs)
        self.waypoints = q

    def eval(self, u: float) -> np.ndarray:
        i = bisect.bisect_right(self.xl, u) - 1
        i = 0 if i < 0 else i
        dx = u - self.mids[i]
        c = self.c[:, i]
        v = c[0]
        for m in range(1, DEGREE + 1):
            v = v * dx + c[m]
        return v

    def derivs(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.spline(u, nu=1), self.spline(u, nu=2)


@dataclass
class _Timed:
    """A path executed from u = a to u = b over [t_start, t_end]; u(tau) = a + (b - a) g(tau)."""

    name: str
    why_safe: str
    path: _PhasePath
    a: float
    b: float
    smooth: bool  # g = min_jerk (a partial retreat) or the identity
    t_start: float = 0.0
    t_end: float = 0.0

    def u_of(self, tau: float) -> float:
        g = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau)) if self.smooth else tau
        return self.a + (self.b - self.a) * g

    def reversed(self) -> "_Timed":
        return _Timed(f"retreat {self.name}" if not self.name.startswith("retreat ") else self.name[8:],
                      f"retraces phase {self.name!r} backwards: the same states, checked before motion",
                      self.path, self.b, self.a, self.smooth)


def _scale_time(tp: _Timed, lim: MotionLimits, opt: TrajectoryOptions, dense: int = 400) -> float:
    """Shortest duration [s] of ``tp`` within the joint velocity and acceleration limits."""
    tau = np.linspace(0.0, 1.0, dense)
    if tp.smooth:
        g1, g2 = _min_jerk_d1(tau), _min_jerk_d2(tau)
    else:
        g1, g2 = np.ones_like(tau), np.zeros_like(tau)
    u = tp.a + (tp.b - tp.a) * (min_jerk(tau) if tp.smooth else tau)
    d1, d2 = tp.path.derivs(u)
    span = tp.b - tp.a
    vel = np.abs(d1 * (span * g1)[:, None]).max()
    acc = np.abs(d2 * ((span * g1) ** 2)[:, None] + d1 * (span * g2)[:, None]).max()
    t = max(vel / lim.joint_velocity_rad_s, math.sqrt(acc / lim.joint_acceleration_rad_s2))
    return max(t * opt.time_margin, opt.min_phase_s)


class RoundTrajectory:
    """Joint trajectory of one round (or a retreat, or the round-0 settle).

    Sampling contract of :meth:`sample` (t in seconds from the start of this trajectory):

    - ``t < 0``: the start state (first phase, ``phase_progress`` 0, ``progress`` 0).
    - ``0 <= t < duration_s``: the phase with ``t_start <= t < t_end``; at a boundary between two
      phases the later one, at its ``phase_progress`` 0 (both give the same posture).
    - ``t >= duration_s``: the end state (last phase, ``phase_progress`` 1, ``progress`` 1), held.
    - ``t`` not finite: ValueError.
    ``TrajectorySample.t`` is always the ``t`` asked for.
    """

    def __init__(self, round_index: int, timed: list[_Timed], joint_names: Sequence[str], limits: MotionLimits,
                 options: TrajectoryOptions, leg_names: Sequence[str]):
        if not timed:
            raise ValueError("a round trajectory needs at least one phase")
        self.round = round_index
        self.joint_names = tuple(joint_names)
        self.leg_names = tuple(leg_names)
        self._timed = timed
        self._limits = limits
        self._options = options
        t = 0.0
        for tp in timed:
            d = tp.t_end - tp.t_start if tp.t_end > tp.t_start else _scale_time(tp, limits, options)
            tp.t_start, tp.t_end = t, t + d
            t += d
        self.duration_s = t
        self._ends = [tp.t_end for tp in timed]
        self.phases = [Phase(tp.name, tp.t_start, tp.t_end, tp.why_safe) for tp in timed]

    def __repr__(self) -> str:
        return (f"RoundTrajectory(round={self.round}, duration_s={self.duration_s:.3f}, "
                f"phases={[p.name for p in self.phases]})")

    def sample(self, t: float) -> TrajectorySample:
        """The state at time ``t`` (see the class docstring for the contract)."""
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"trajectory time must be finite, got {t}")
        if t >= self.duration_s:
            k, tau = len(self._timed) - 1, 1.0
        elif t <= 0.0:
            k, tau = 0, 0.0
        else:
            k = bisect.bisect_right(self._ends, t)
            tp = self._timed[k]
            tau = (t - tp.t_start) / (tp.t_end - tp.t_start)
        tp = self._timed[k]
        u = tp.u_of(tau)
        p = tp.path
        q = p.eval(u)
        s = u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
        f = p.f0 + s * p.df
        n = p.n
        return TrajectorySample(
            t=t, goal_rad=q[n:], expected_rad=q[:n],
            expected_forces={leg: f[i] for i, leg in enumerate(p.legs)},
            phase=tp.name, phase_progress=tau, progress=min(max(t / self.duration_s, 0.0), 1.0),
            com=p.c0 + s * p.dc, rpy=p.r0 + s * p.dr)

    def reverse(self, until_t: float) -> "RoundTrajectory":
        """Retreat from the state at ``until_t`` back to this trajectory's start, along the same states.

        Completed phases are replayed backwards with their own timing (zero velocity at their
        ends); the phase interrupted at ``until_t`` is retimed with the minimum-jerk law so the
        retreat starts at rest. ``until_t <= 0`` gives a trajectory that holds the start state.
        """
        until_t = min(max(float(until_t), 0.0), self.duration_s)
        out: list[_Timed] = []
        for tp in reversed(self._timed):
            if tp.t_start >= until_t:
                continue
            if until_t < tp.t_end:
                tau = (until_t - tp.t_start) / (tp.t_end - tp.t_start)
                if tau <= 0.0:
                    continue
                part = _Timed(tp.name, tp.why_safe, tp.path, tp.a, tp.u_of(tau), True)
                out.append(part.reversed())
            else:
                r = tp.reversed()
                r.t_start, r.t_end = 0.0, tp.t_end - tp.t_start
                out.append(r)
        if not out:  # nothing executed: hold the start
            first = self._timed[0]
            hold = _Timed("retreat (nothing to undo)", "holds the start state", first.path, first.a, first.a, False)
            hold.t_end = self._options.min_phase_s
            out.append(hold)
        return RoundTrajectory(self.round, out, self.joint_names, self._limits, self._options, self.leg_names)

    # helpers for checks and tests -----------------------------------------------------------
    def _phase_paths(self) -> list[_Timed]:
        return list(self._timed)


# ----------------------------------------------------------------------------------------------
# building

@dataclass
class _State:
    """Planned state at a waypoint: body pose, toe targets (world), forces, joint posture."""

    com: np.ndarray
    rpy: np.ndarray
    forces: np.ndarray  # (L, 3)
    q: np.ndarray  # (n,)


@dataclass
class _Ctx:
    plan: Plan
    robot: Robot
    kin: RobotKinematics
    k: np.ndarray
    sat: np.ndarray
    limits: MotionLimits
    opt: TrajectoryOptions
    slices: dict[str, slice]
    lower: np.ndarray
    upper: np.ndarray
    joint_names: tuple[str, ...]
    reasons: list[str] = field(default_factory=list)


def _surface_at(plan: Plan, p: np.ndarray, tol: float) -> Surface | None:
    best = None
    for s in plan.surfaces:
        d = abs(float(s.distance(p)))
        if d <= tol and s.contains(p, tol=tol) and (best is None or d < best[0]):
            best = (d, s)
    return None if best is None else best[1]


def _ik_all(ctx: _Ctx, com: np.ndarray, rpy: np.ndarray, toes: dict[str, np.ndarray], seed: np.ndarray) -> np.ndarray:
    q = np.empty_like(seed)
    for leg, sl in ctx.slices.items():
        q[sl] = ctx.kin.ik_world(leg, com, rpy, toes[leg], seeds=[seed[sl]])
    return q


def _goal(ctx: _Ctx, rpy: np.ndarray, q: np.ndarray, forces: np.ndarray) -> np.ndarray:
    fd = {leg: forces[i] for i, leg in enumerate(ctx.robot.leg_names)}
    return q + vjm_offsets(ctx.kin, rpy, q, fd, ctx.k)


def _ik_batch(ctx: _Ctx, leg: str, com: np.ndarray, rot: np.ndarray, targets: np.ndarray, q_start: np.ndarray,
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


def _make_path(ctx: _Ctx, where: str, n_wp: int, com: tuple[np.ndarray, np.ndarray], rpy: tuple[np.ndarray, np.ndarray],
               forces: tuple[np.ndarray, np.ndarray], toes_of_s, seed: np.ndarray) -> tuple[_PhasePath, np.ndarray]:
    """Waypoints by IK at s = sigma(u_k), u_k uniform, starting exactly at ``seed``; returns the path
    and the last posture. Refuses a joint step between waypoints larger than max_waypoint_step_rad
    (inverse kinematics changed solution branch)."""
    u = np.linspace(0.0, 1.0, n_wp)
    s = min_jerk(u)
    c = com[0] + s[:, None] * (com[1] - com[0])
    r = rpy[0] + s[:, None] * (rpy[1] - rpy[0])
    rot = rpy_to_matrix(r)
    f = forces[0] + s[:, None, None] * (forces[1] - forces[0])  # (N, L, 3)
    toes = [toes_of_s(float(x)) for x in s]
    q = np.empty((n_wp, seed.size))
    goal = np.empty_like(q)
    for li, leg in enumerate(ctx.robot.leg_names):
        sl = ctx.slices[leg]
        q[:, sl] = _ik_batch(ctx, leg, c, rot, np.array([t[leg] for t in toes]), seed[sl], where, s)
        jw = rot @ ctx.kin[leg].jacobian(q[:, sl])
        goal[:, sl] = q[:, sl] - np.einsum("nji,nj->ni", jw, f[:, li]) / ctx.k[sl]
    step = np.abs(np.diff(q, axis=0))
    if step.size and step.max() > ctx.opt.max_waypoint_step_rad:
        i, k = np.unravel_index(int(np.argmax(step)), step.shape)
        raise PlanRejected([f"{where} at s = {s[i + 1]:.2f}: inverse kinematics jumps {ctx.joint_names[k]} by "
                            f"{math.degrees(step[i, k]):.1f} deg between waypoints (another solution branch)"],
                           source=ctx.plan.source)
    return _PhasePath(u, np.hstack([q, goal]), forces, com, rpy, ctx.robot.leg_names), q[-1]


def _check_path(ctx: _Ctx, where: str, tp: _Timed, contacts: dict[str, Surface], duration: float,
                t0: float, toes_of_s) -> None:
    """Every sampled posture: limits, contacts held, swing toes outside surfaces, statics of the forces.

    Evaluated on the spline itself (``check_oversampling`` points per waypoint interval), batched
    over the samples. The first sample of each kind of violation is reported.
    """
    opt, plan, robot = ctx.opt, ctx.plan, ctx.robot
    prm = plan.parameters
    tau_lim = prm.tau_max / prm.s_tau
    mg = robot.weight
    eq_tol = prm.force_threshold * mg * len(robot.legs)
    path = tp.path
    n = path.n
    u = np.linspace(0.0, 1.0, (path.waypoints.shape[0] - 1) * opt.check_oversampling + 1)
    qq = np.array([path.eval(float(x)) for x in u])  # (N, 2n), the per-tick evaluator itself
    s = min_jerk(u)
    com = path.c0 + s[:, None] * path.dc
    rot = rpy_to_matrix(path.r0 + s[:, None] * path.dr)  # (N, 3, 3)
    forces = path.f0 + s[:, None, None] * path.df  # (N, L, 3)
    intended = [toes_of_s(float(x)) for x in s]
    found: dict[str, str] = {}

    def bad(key: str, mask: np.ndarray, text) -> None:
        idx = np.nonzero(mask)[0]
        if idx.size and key not in found:
            i = int(idx[0])
            found[key] = f"{where}, t = {t0 + u[i] * duration:.3f} s ({u[i] * 100:.0f} %): {text(i)}"

    for label, q in (("expected", qq[:, :n]), ("goal", qq[:, n:])):
        over = np.maximum(ctx.lower - q, q - ctx.upper)
        for k in range(n):
            bad(f"limit {label} {k}", over[:, k] > opt.joint_tol_rad,
                lambda i, k=k, q=q, over=over: f"{label} {ctx.joint_names[k]} = {math.degrees(q[i, k]):.2f} deg is "
                f"{math.degrees(over[i, k]):.2f} deg outside its limits")
    ftot = forces.sum(axis=1) + np.array([0.0, 0.0, -mg])
    mtot = np.zeros_like(ftot)
    stiff: dict[str, np.ndarray] = {}
    toes: dict[str, np.ndarray] = {}
    for li, leg in enumerate(robot.leg_names):
        sl = ctx.slices[leg]
        q = qq[:, :n][:, sl]
        lk = ctx.kin[leg]
        toe = np.einsum("nij,nj->ni", rot, lk.fk(q) - np.asarray(robot.com)) + com
        toes[leg] = toe
        f = forces[:, li]
        mtot += np.cross(toe - com, f)
        if leg in contacts:
            drift = np.linalg.norm(toe - toe[0], axis=1)
            bad(f"drift {leg}", drift > opt.contact_drift_m,
                lambda i: f"{leg} contact toe drifts {drift[i] * 1000:.2f} mm (tolerance {opt.contact_drift_m * 1000:.2f} mm)")
        else:
            dev = np.linalg.norm(toe - np.array([t[leg] for t in intended]), axis=1)
            bad(f"path {leg}", dev > opt.swing_path_tol_m,
                lambda i: f"swing toe {leg} leaves its path by {dev[i] * 1000:.1f} mm (tolerance "
                f"{opt.swing_path_tol_m * 1000:.1f} mm)")
            for srf in plan.surfaces:
                if srf.bounds is None:
                    d = srf.distance(toe)
                    bad(f"pen {leg} {srf.name}", d < -opt.contact_tol_m,
                        lambda i, d=d, srf=srf: f"swing toe {leg} is {-d[i] * 1000:.1f} mm inside {srf.name}")
        jw = rot @ lk.jacobian(q)  # (N, 3, 3)
        smin = np.linalg.svd(jw, compute_uv=False)[:, -1]
        loaded = np.any(f != 0.0, axis=1)
        if leg in contacts:
            comp = jw @ (jw.transpose(0, 2, 1) / ctx.k[sl][None, :, None])  # J k^-1 J^T
            ok = smin >= ctx.limits.min_leg_singular_value_m
            kk = np.zeros_like(comp)
            kk[ok] = np.linalg.inv(comp[ok])
            stiff[leg] = kk
        if not loaded.any():
            continue
        bad(f"air {leg}", loaded & (leg not in contacts), lambda i: f"{leg} is loaded but not in contact")
        if leg not in contacts:
            continue
        srf = contacts[leg]
        fc = f @ srf.rotation  # contact frame (t1, t2, n)
        fn, ft = fc[:, 2], np.hypot(fc[:, 0], fc[:, 1])
        bad(f"friction {leg}", loaded & ((fn < -opt.friction_tol_n) | (ft > srf.mu / prm.s_mu * np.maximum(fn, 0.0) + opt.friction_tol_n)),
            lambda i: f"{leg} force leaves the friction cone mu/S_mu on {srf.name} (tangential {ft[i]:.2f} N, normal {fn[i]:.2f} N)")
        tau = np.einsum("nji,nj->ni", jw, f)  # J^T f
        for k, jn in enumerate(robot.leg(leg).joint_names):
            bad(f"torque {jn}", np.abs(tau[:, k]) > tau_lim + opt.torque_tol_nm,
                lambda i, k=k, jn=jn: f"{jn} needs {tau[i, k]:+.2f} N·m, limit tau_max/S_tau = {tau_lim:.2f} N·m")
            bad(f"sat {jn}", np.abs(tau[:, k]) > ctx.sat[sl][k],
                lambda i, k=k, jn=jn: f"{jn} needs {tau[i, k]:+.2f} N·m, beyond the pair's stall torque "
                f"{ctx.sat[sl][k]:.2f} N·m: the servo spring saturates")
        bad(f"sing {leg}", loaded & (smin < ctx.limits.min_leg_singular_value_m),
            lambda i: f"loaded leg {leg} is near a singular posture (sigma_min(J) = {smin[i] * 1000:.1f} mm, minimum "
            f"{ctx.limits.min_leg_singular_value_m * 1000:.1f} mm): its stiffness (J k^-1 J^T)^-1 is ill-posed")
    if opt.require_held_body:
        why = _unheld_motion(ctx, com, toes, stiff, contacts)
        bad("held", why != "", lambda i: why[i])
    bad("equilibrium", (np.linalg.norm(ftot, axis=1) > eq_tol) | (np.linalg.norm(mtot, axis=1) > eq_tol),
        lambda i: f"forces out of equilibrium by {np.linalg.norm(ftot[i]):.3f} N, {np.linalg.norm(mtot[i]):.3f} N·m")
    ctx.reasons.extend(found.values())


def _unheld_motion(ctx: _Ctx, com: np.ndarray, toes: dict[str, np.ndarray], stiff: dict[str, np.ndarray],
                   contacts: dict[str, Surface]) -> np.ndarray:
    """Per sample, '' when the contacting legs' springs resist every body motion, else why not.

    The body stiffness H = sum G_i^T K_i G_i (:func:`silvia.execution.vjm.body_stiffness`) of the
    legs in contact must be positive definite: with two point contacts (or all on one line) the body
    turns about their line without deflecting a spring, an unstable inverted pendulum.
    """
    legs = " ".join(contacts) or "no leg"
    n_samples = com.shape[0]
    if len(contacts) < 3:
        why = (f"the body is held by {legs} only: it can turn about their line without deflecting a spring "
               "and would tip (plan with a support of 3 or more legs, silvia plan --min-support 3)")
        return np.array([why] * n_samples, dtype=object)
    sc = np.diag([1.0, 1.0, 1.0] + [1.0 / ctx.opt.held_body_length_m] * 3)
    out = np.array([""] * n_samples, dtype=object)
    for i in range(n_samples):
        h = body_stiffness({leg: toes[leg][i] for leg in contacts}, {leg: stiff[leg][i] for leg in contacts}, com[i])
        ev = np.linalg.eigvalsh(sc @ (0.5 * (h + h.T)) @ sc)
        if ev[0] <= ctx.opt.held_body_rel_eig * ev[-1]:
            out[i] = f"the contacts {legs} leave a body motion unsprung (on one line, or near-singular legs): it would tip"
    return out


def _contacts_at_start(ctx: _Ctx, prev: Round) -> dict[str, Surface]:
    out = {}
    for leg, lr in prev.legs.items():
        if lr.state == "stance":
            out[leg] = ctx.plan.surface(lr.surface)  # type: ignore[arg-type]
        else:
            s = _surface_at(ctx.plan, lr.p, ctx.opt.contact_tol_m)
            if s is not None:
                out[leg] = s
    return out


def _forces(plan: Plan, r: Round) -> np.ndarray:
    return np.array([r.legs[leg].f if r.legs[leg].state == "stance" else np.zeros(3) for leg in plan.robot.leg_names])


def _round_phases(ctx: _Ctx, j: int, q_start: np.ndarray) -> tuple[list[_Timed], np.ndarray]:
    plan = ctx.plan
    prev, cur = plan.rounds[j - 1], plan.rounds[j]
    contacts = _contacts_at_start(ctx, prev)
    f_prev, f_cur = _forces(plan, prev), _forces(plan, cur)
    toes0 = {leg: prev.legs[leg].p for leg in plan.robot.leg_names}
    out: list[_Timed] = []
    t_acc = 0.0

    def add(name: str, why: str, path: _PhasePath, contacts_here: dict[str, Surface], toes_of_s) -> None:
        nonlocal t_acc
        tp = _Timed(name, why, path, 0.0, 1.0, False)
        d = _scale_time(tp, ctx.limits, ctx.opt)
        tp.t_end = d  # duration; RoundTrajectory assigns absolute times
        _check_path(ctx, f"round {j} phase {name!r}", tp, contacts_here, d, t_acc, toes_of_s)
        t_acc += d
        out.append(tp)

    path, q = _make_path(ctx, f"round {j} phase 'transfer'", ctx.opt.waypoints_transfer, (prev.com, cur.com),
                         (prev.rpy, cur.rpy), (f_prev, f_cur), lambda s: toes0, q_start)
    add("transfer", "every contacting toe is fixed while the body pose and the contact forces move linearly in s from "
        "round j-1 to round j: the sum of the forces and their moment about the COM are then linear in s too, so both "
        "rounds' equilibrium gives equilibrium at every s, and a convex combination of forces inside the convex "
        "friction cones stays inside them; joint torques, limits and contact drift are checked at samples", path, contacts,
        lambda s: toes0)

    movers = [leg for leg in plan.robot.leg_names
              if cur.legs[leg].state == "swing" and np.linalg.norm(cur.legs[leg].p - prev.legs[leg].p) > ctx.opt.contact_tol_m]
    if movers:
        h = ctx.limits.swing_clearance_m
        stance_now = {leg: s for leg, s in contacts.items() if leg not in movers}
        start_pt, lift_pt, above_pt, end_pt = dict(toes0), dict(toes0), dict(toes0), dict(toes0)
        for leg in movers:
            p0, p1 = prev.legs[leg].p, cur.legs[leg].p
            s0 = contacts.get(leg)
            s1 = _surface_at(plan, p1, ctx.opt.contact_tol_m)
            lift_pt[leg] = p0 + h * np.asarray(s0.normal) if s0 is not None else p0
            above_pt[leg] = p1 + h * np.asarray(s1.normal) if s1 is not None else p1
            end_pt[leg] = p1
        hold = (cur.com, cur.com), (cur.rpy, cur.rpy), (f_cur, f_cur)

        def line(a: dict[str, np.ndarray], b: dict[str, np.ndarray]):
            return lambda s: {leg: a[leg] + s * (b[leg] - a[leg]) for leg in a}

        why_swing = ("the body stays at the round's planned pose on the round's loaded legs with their planned forces "
                     "(the equilibrium silvia verify checked); the swing legs carry no force, so only their reach, "
                     "joint limits and clearance from the surfaces change, and those are checked at samples")
        for name, a, b, nwp in (("lift", start_pt, lift_pt, ctx.opt.waypoints_swing),
                                ("carry", lift_pt, above_pt, 2 * ctx.opt.waypoints_swing - 1),
                                ("place", above_pt, end_pt, ctx.opt.waypoints_swing)):
            if max(np.linalg.norm(b[leg] - a[leg]) for leg in movers) <= 1e-9:
                continue
            path, q = _make_path(ctx, f"round {j} phase {name!r}", nwp, *hold, line(a, b), q)
            add(name, f"{name}: {why_swing}", path, stance_now, line(a, b))
    return out, q


def _context(plan: Plan, stiffness: JointStiffness, robot: Robot, servo_map: ServoMap,
             options: TrajectoryOptions) -> _Ctx:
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
    ctx = _Ctx(plan, robot, RobotKinematics(robot), np.asarray(stiffness.k, dtype=float),
               np.asarray(stiffness.saturation_torque_nm, dtype=float), robot.motion, options, slices,
               np.concatenate([leg.lower for leg in robot.legs]), np.concatenate([leg.upper for leg in robot.legs]),
               names)
    return ctx


def _round_posture(ctx: _Ctx, j: int) -> np.ndarray:
    r = ctx.plan.rounds[j]
    seed = np.concatenate([r.legs[leg].q for leg in ctx.robot.leg_names])
    return _ik_all(ctx, r.com, r.rpy, {leg: r.legs[leg].p for leg in ctx.robot.leg_names}, seed)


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
    g0 = _goal(ctx, r0.rpy, q0, _forces(plan, r0))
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
    f0 = _forces(plan, r0)
    path = _PhasePath(u, rows, (f0, f0), (r0.com, r0.com), (r0.rpy, r0.rpy), robot.leg_names)
    tp = _Timed("settle", "the planned round-0 stance with its planned forces (checked by silvia verify); the goals "
                "move from the adopted posture to the round-0 VJM goals so the springs take up the planned load",
                path, 0.0, 1.0, False)
    return RoundTrajectory(0, [tp], ctx.joint_names, ctx.limits, options, robot.leg_names)  # type: ignore[attr-defined]
