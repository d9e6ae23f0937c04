"""The sampled trajectory: phases as quintic B-splines, evaluated with numpy only.

A :class:`RoundTrajectory` is a sequence of timed phases. Each phase is a :class:`PhasePath`
(waypoints [expected | goal] over a path parameter u in [0, 1], fitted by a quintic interpolating
B-spline with zero velocity and acceleration at both ends, stored as local Taylor polynomials for
Horner evaluation) executed from u = a to u = b (:class:`TimedPhase`). Forces, COM and rpy are
linear in s = min_jerk(u). Built by :mod:`silvia.execution.trajectory`; docs/execution.md.
"""
from __future__ import annotations

import bisect
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import make_interp_spline

from silvia.robot import MotionLimits

__all__ = ["Phase", "PhasePath", "RoundTrajectory", "TimedPhase", "TrajectoryOptions", "TrajectorySample",
           "min_jerk", "scale_time"]

log = logging.getLogger(__name__)
DEGREE = 5


def min_jerk(u: float | np.ndarray) -> float | np.ndarray:
    """sigma(u) = 10u^3 - 15u^4 + 6u^5: 0 -> 1 with zero velocity and acceleration at both ends."""
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


def min_jerk_d1(u: np.ndarray) -> np.ndarray:
    return 30.0 * u * u * (1.0 - u) ** 2


def min_jerk_d2(u: np.ndarray) -> np.ndarray:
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
    contact_torque_tol_nm: float = 1e-3  # N·m, a bar toe's torque beyond what it gives passively (about its own
    #                                      axis, (L/2)·f_n across it) by more than this is refused; silvia run and
    #                                      the daemon pass executor.yaml's contact_torque.tolerance_nm, as the gate
    friction_tol_n: float = 1e-3
    joint_tol_rad: float = 1e-6
    settle_max_deviation_rad: float = 0.35  # the settle refuses to start farther from round 0
    max_waypoint_step_rad: float = 0.6  # a larger joint step between IK waypoints is a branch jump
    swing_path_tol_m: float = 5e-3  # a swing toe may leave its straight path by this much between waypoints
    place_force_n: float = 0.0  # N, a toe put down on its surface (place, an idle toe's touch) then presses on with
    #                             this normal force, its reaction spread within the limits (silvia.execution.press);
    #                             silvia run and the daemon pass executor.yaml's swing.place_force_n; 0: no press
    require_held_body: bool = True  # refuse samples where the contacts leave a body motion unsprung
    held_body_rel_eig: float = 1e-6  # smallest/largest eigenvalue of the scaled body stiffness
    held_body_length_m: float = 0.2  # m, scales rotations against translations in that test
    obstacle_clearance_m: float = 0.0  # m, a carry passes this far from every obstacle (silvia run and the
    #                                    daemon pass executor.yaml's swing.obstacle_clearance_m)
    idle_standoff_m: float = 0.0  # m, an idle toe (unloaded at its surface through a round) waits this far off it
    #                               (silvia.execution.idle; silvia run and the daemon pass executor.yaml's
    #                               swing.idle_standoff_m; 0: it stays on its surface)
    obstacle_tol_m: float = 1e-3  # m, a sampled toe or link this deep inside an obstacle is refused
    max_swing_lift_m: float = 0.3  # m, the highest lift tried to carry a toe over an obstacle (search bound)
    swing_lift_step_m: float = 0.002  # m, the lift is raised in these steps until the carry clears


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
    #: leg -> (3,) N·m, world: the contact torque a bar toe gives passively (about its toe point,
    #: ON the toe); only bar legs that carry one appear. Its J_w^T tau is in goal_rad's VJM offsets
    expected_contact_torques: dict[str, np.ndarray] = field(default_factory=dict)


class PhasePath:
    """One phase's geometry over its path parameter u in [0, 1] (time-linear when executed forward).

    ``q`` rows are [expected (n) | goal (n)] at the waypoints u_k; forces, contact torques (bar toes;
    None: zero), COM and rpy are linear in s = sigma(u) between their two end values.
    """

    def __init__(self, u: np.ndarray, q: np.ndarray, forces: tuple[np.ndarray, np.ndarray],
                 com: tuple[np.ndarray, np.ndarray], rpy: tuple[np.ndarray, np.ndarray], legs: Sequence[str],
                 torques: tuple[np.ndarray, np.ndarray] | None = None):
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
        if torques is None:
            torques = (np.zeros_like(forces[0]), np.zeros_like(forces[0]))
        self.t0, self.dt = torques[0], torques[1] - torques[0]
        #: legs (indices) with a contact torque somewhere on this path (bar toes)
        self.torque_legs = tuple(int(i) for i in np.nonzero(np.any(torques[0] != 0.0, axis=1)
                                                           | np.any(torques[1] != 0.0, axis=1))[0])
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
class TimedPhase:
    """A path executed from u = a to u = b over [t_start, t_end]; u(tau) = a + (b - a) g(tau)."""

    name: str
    why_safe: str
    path: PhasePath
    a: float
    b: float
    smooth: bool  # g = min_jerk (a partial retreat) or the identity
    t_start: float = 0.0
    t_end: float = 0.0

    def u_of(self, tau: float) -> float:
        g = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau)) if self.smooth else tau
        return self.a + (self.b - self.a) * g

    def reversed(self) -> "TimedPhase":
        return TimedPhase(f"retreat {self.name}" if not self.name.startswith("retreat ") else self.name[8:],
                      f"retraces phase {self.name!r} backwards: the same states, checked before motion",
                      self.path, self.b, self.a, self.smooth)


def scale_time(tp: TimedPhase, lim: MotionLimits, opt: TrajectoryOptions, dense: int = 400) -> float:
    """Shortest duration [s] of ``tp`` within the joint velocity and acceleration limits."""
    tau = np.linspace(0.0, 1.0, dense)
    if tp.smooth:
        g1, g2 = min_jerk_d1(tau), min_jerk_d2(tau)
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

    def __init__(self, round_index: int, timed: list[TimedPhase], joint_names: Sequence[str], limits: MotionLimits,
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
            d = tp.t_end - tp.t_start if tp.t_end > tp.t_start else scale_time(tp, limits, options)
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
            com=p.c0 + s * p.dc, rpy=p.r0 + s * p.dr,
            expected_contact_torques={p.legs[i]: p.t0[i] + s * p.dt[i] for i in p.torque_legs})

    def reverse(self, until_t: float) -> "RoundTrajectory":
        """Retreat from the state at ``until_t`` back to this trajectory's start, along the same states.

        Completed phases are replayed backwards with their own timing (zero velocity at their
        ends); the phase interrupted at ``until_t`` is retimed with the minimum-jerk law so the
        retreat starts at rest. ``until_t <= 0`` gives a trajectory that holds the start state.
        """
        until_t = min(max(float(until_t), 0.0), self.duration_s)
        out: list[TimedPhase] = []
        for tp in reversed(self._timed):
            if tp.t_start >= until_t:
                continue
            if until_t < tp.t_end:
                tau = (until_t - tp.t_start) / (tp.t_end - tp.t_start)
                if tau <= 0.0:
                    continue
                part = TimedPhase(tp.name, tp.why_safe, tp.path, tp.a, tp.u_of(tau), True)
                out.append(part.reversed())
            else:
                r = tp.reversed()
                r.t_start, r.t_end = 0.0, tp.t_end - tp.t_start
                out.append(r)
        if not out:  # nothing executed: hold the start
            first = self._timed[0]
            hold = TimedPhase("retreat (nothing to undo)", "holds the start state", first.path, first.a, first.a, False)
            hold.t_end = self._options.min_phase_s
            out.append(hold)
        return RoundTrajectory(self.round, out, self.joint_names, self._limits, self._options, self.leg_names)

    def resume(self, from_t: float) -> "RoundTrajectory":
        """The rest of this trajectory, starting at rest at the state of ``from_t`` (a retry after an
        abort that held the posture there). The interrupted phase is retimed with the minimum-jerk
        law from its reached parameter to its end; the later phases follow unchanged.
        """
        from_t = min(max(float(from_t), 0.0), self.duration_s)
        out: list[TimedPhase] = []
        for tp in self._timed:
            if tp.t_end <= from_t:
                continue
            if tp.t_start < from_t:
                tau = (from_t - tp.t_start) / (tp.t_end - tp.t_start)
                out.append(TimedPhase(f"resume {tp.name}", tp.why_safe, tp.path, tp.u_of(tau), tp.b, True))
            else:
                out.append(TimedPhase(tp.name, tp.why_safe, tp.path, tp.a, tp.b, tp.smooth, 0.0, tp.t_end - tp.t_start))
        if not out:  # already at the end: hold it
            last = self._timed[-1]
            hold = TimedPhase("resume (nothing left)", "holds the end state", last.path, last.b, last.b, False)
            hold.t_end = self._options.min_phase_s
            out.append(hold)
        return RoundTrajectory(self.round, out, self.joint_names, self._limits, self._options, self.leg_names)


# ----------------------------------------------------------------------------------------------
# building
