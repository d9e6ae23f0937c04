"""The executor: streams a round's joint trajectory to the paired servos, watches every monitor,
and on the first abort stops within one tick and holds the posture (torque stays on).

Threading: the executor OWNS its :class:`~drivers.joints.JointBus` from the thread that creates
it. Every bus call happens in that thread (the loop, the hold, the operator's choices); a call
from another thread raises :class:`~drivers.errors.DriverError` here, before the bus is touched.
Other threads (the CAN listener, a recorder, the display) only ever read snapshots.

State machine (one stop path, :meth:`Executor._stop`)::

    IDLE --run_round--> RUNNING --trajectory done--> IDLE
                          |
                          +--abort (monitor fault, bus error, Ctrl+C)--> HOLDING
    HOLDING --retreat--> RUNNING (the executed part, reversed) --> IDLE (at the round's start)
    HOLDING --retry----> RUNNING (the rest of the motion, from rest at the held posture)
    HOLDING --stay-----> HOLDING (the servos keep the last goal, torque on)

Nothing here turns torque off: an abort sends :meth:`JointBus.hold` (the last commanded goals,
once more) and stops streaming.

Timing: deadlines are absolute, so small late ticks do not drift the schedule; a tick more than a
whole period late shifts the schedule by its lateness (a "slip": the trajectory's time stretches,
so the motion never runs faster than planned) and is counted.

Per tick: (1) the CAN safety state (an e-stop aborts before a new goal is sent), (2) the
trajectory sample, (3) one sync write of every joint's goal (``JointBus.command``), (4) every
``telemetry_every`` ticks one telemetry sync read judged by :class:`Monitors`. Deadlines are
absolute (``t0 + k/rate``); see :mod:`silvia.execution.clock`.
"""

from __future__ import annotations

import enum
import logging
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from drivers.errors import DriverError
from drivers.joints import TELEMETRY_LENGTH, JointBus, TelemetryFrame
from silvia.execution.clock import LoopClock
from silvia.execution.config import ExecutorConfig
from silvia.execution.eventlog import EventLog
from silvia.execution.monitors import Fault, FaultKind, Monitors, Peaks, Severity
from silvia.execution.stats import StatsSummary, TickStats
from silvia.execution.wire import WireBudget, check_rate, wire_budget

__all__ = ["ExecState", "Executor", "Progress", "RoundOutcome", "frame_to_dict"]

logger = logging.getLogger(__name__)


class _Sample(Protocol):
    goal_rad: np.ndarray
    expected_rad: np.ndarray
    phase: str
    phase_progress: float
    progress: float


class _Trajectory(Protocol):
    duration_s: float
    phases: Any

    def sample(self, t: float) -> _Sample: ...

    def reverse(self, until_t: float) -> "_Trajectory": ...

    def resume(self, from_t: float) -> "_Trajectory": ...


class _SafetySource(Protocol):
    def state(self) -> Any: ...


class ExecState(str, enum.Enum):
    IDLE = "idle"
    RUNNING = "running"
    HOLDING = "holding"


@dataclass(frozen=True)
class Progress:
    """What the live display shows, handed to ``on_progress`` a few times a second."""

    label: str
    phase: str
    progress: float          # 0..1 of the motion
    t: float                 # trajectory time [s]
    peaks: Peaks
    rate_hz: float


@dataclass
class RoundOutcome:
    label: str                       # "round 1", "round 1 retreat"
    completed: bool
    fault: Fault | None
    stopped_at_s: float              # trajectory time reached [s]
    duration_s: float
    peaks: Peaks
    stats: StatsSummary
    warnings: list[Fault] = field(default_factory=list)
    last_frame: TelemetryFrame | None = None


def frame_to_dict(frame: TelemetryFrame) -> dict[str, Any]:
    """A telemetry frame as plain lists in joint order (for the event log)."""
    js = list(frame.joints.values())
    return {
        "stamp_s": frame.stamp_s,
        "q": [j.position_rad for j in js],
        "tau": [j.torque_nm for j in js],
        "temp": [j.temperature_c for j in js],
        "hw": [j.hardware_error for j in js],
        "stale": [j.name for j in js if j.stale],
        "lost": [j.name for j in js if j.lost],
        "failed": {str(k): v for k, v in frame.failed.items()},
    }


@dataclass
class _Aborted:
    trajectory: _Trajectory
    label: str
    at_s: float
    fault: Fault


class Executor:
    """Runs round trajectories on a brought-up, torque-enabled :class:`JointBus`.

    ``torque_limit_nm``: the plan's per-joint limit tau_max/S_tau. ``safety``: a
    :class:`drivers.can_safety.SafetyMonitor` (or anything with ``state()``), optional.
    ``rate_hz`` / ``telemetry_every`` override the config's loop settings (a rate above the
    wire limit is refused here, before anything moves).
    """

    def __init__(self, joint_bus: JointBus, config: ExecutorConfig, clock: LoopClock, *,
                 torque_limit_nm: float, log: EventLog, safety: _SafetySource | None = None,
                 rate_hz: float | None = None, telemetry_every: int | None = None,
                 on_progress: Callable[[Progress], None] | None = None,
                 on_tick: Callable[[int, float], None] | None = None,
                 on_motion_end: Callable[[RoundOutcome], None] | None = None) -> None:
        self._owner = threading.get_ident()
        self.bus = joint_bus
        self.config = config
        self.clock = clock
        self.log = log
        self.safety = safety
        self.rate_hz = float(rate_hz if rate_hz is not None else config.loop.rate_hz)
        if not self.rate_hz > 0:
            raise ValueError(f"rate must be > 0 Hz, got {self.rate_hz}")
        self.telemetry_every = int(telemetry_every if telemetry_every is not None else config.loop.telemetry_every)
        if self.telemetry_every < 1:
            raise ValueError(f"telemetry_every must be >= 1, got {self.telemetry_every}")
        smap = joint_bus.map
        self.wire: WireBudget = wire_budget(len(smap.servo_ids), smap.bus.baud_rate, smap.bus.return_delay_time_us,
                                            telemetry_bytes=TELEMETRY_LENGTH,
                                            budget_fraction=config.loop.wire_budget_fraction)
        check_rate(self.rate_hz, self.wire)
        self.period_s = 1.0 / self.rate_hz
        self.joint_names = smap.joint_names
        self.monitors = Monitors(config.monitors, config.can, smap, torque_limit_nm=torque_limit_nm)
        self.on_progress = on_progress
        self.on_tick = on_tick              # (tick, loop time): test hooks and fault injection
        self.on_motion_end = on_motion_end  # after every motion (round, retreat, retry), completed or not
        self.state = ExecState.IDLE
        self.current_label: str | None = None     # the motion being streamed (or last streamed)
        self.aborted: _Aborted | None = None
        self.last_frame: TelemetryFrame | None = None
        self._progress_every = max(1, int(round(self.rate_hz / 10)))
        self._stop_requested = threading.Event()

    # -- public -------------------------------------------------------------------------------
    def request_stop(self) -> None:
        """Ask the loop to abort at its next tick (safe from any thread: sets a flag only)."""
        self._stop_requested.set()

    def run_round(self, trajectory: _Trajectory, label: str) -> RoundOutcome:
        """Stream one trajectory from its start; IDLE -> RUNNING -> IDLE or HOLDING."""
        self._check_thread()
        if self.state is not ExecState.IDLE:
            raise RuntimeError(f"run_round needs the executor IDLE, it is {self.state.value}: "
                               "choose retry, retreat or stay after an abort")
        return self._stream(trajectory, label)

    def retreat(self) -> RoundOutcome:
        """HOLDING -> back along the executed part of the aborted motion to where it started."""
        self._check_thread()
        ab = self._require_holding("retreat")
        self.log.write("operator_choice", self.clock.now(), choice="retreat", label=ab.label, from_s=ab.at_s)
        self.log.sync()
        back = ab.trajectory.reverse(ab.at_s)
        self.state = ExecState.IDLE
        self.aborted = None
        out = self._stream(back, f"{ab.label} retreat")
        return out

    def retry(self) -> RoundOutcome:
        """HOLDING -> the rest of the aborted motion, from rest at the held posture
        (``trajectory.resume``); to redo a round from its start, retreat first, then run it."""
        self._check_thread()
        ab = self._require_holding("retry")
        self.log.write("operator_choice", self.clock.now(), choice="retry", label=ab.label, from_s=ab.at_s)
        self.log.sync()
        rest = ab.trajectory.resume(ab.at_s)
        self.state = ExecState.IDLE
        self.aborted = None
        return self._stream(rest, f"{ab.label} retry")

    def stay(self) -> None:
        """HOLDING -> HOLDING: the operator keeps the robot where it is (the goals are re-sent)."""
        self._check_thread()
        ab = self._require_holding("stay")
        held = self.bus.hold()
        self.log.write("operator_choice", self.clock.now(), choice="stay", label=ab.label, from_s=ab.at_s,
                       held_rad=[held[n] for n in self.joint_names])
        self.log.sync()

    def hold_for(self, duration_s: float) -> TelemetryFrame:
        """Let ``duration_s`` pass without streaming (the servos hold their goals), then read telemetry."""
        self._check_thread()
        self.clock.wait_until(self.clock.now() + duration_s)
        frame = self.bus.read_telemetry()
        self.last_frame = frame
        return frame

    # -- the loop -----------------------------------------------------------------------------
    def _stream(self, traj: _Trajectory, label: str) -> RoundOutcome:
        self.state = ExecState.RUNNING
        self.current_label = label
        self._stop_requested.clear()
        self.monitors.reset_counters()
        self.monitors.reset_peaks()
        stats = TickStats(self.period_s, realtime=bool(getattr(self.clock, "realtime", True)))
        names = self.joint_names
        duration = float(traj.duration_s)
        n_ticks = max(1, int(np.ceil(duration * self.rate_hz - 1e-9)))
        log_every = self.config.loop.log_telemetry_every
        warnings: list[Fault] = []
        phase = None
        frame: TelemetryFrame | None = None
        fault: Fault | None = None
        tt = 0.0
        sent_t = 0.0                     # trajectory time of the last goal sent (what an abort holds)
        telemetry_count = 0
        t0 = self.clock.now()
        self.log.write("round_start", t0, label=label, duration_s=duration, rate_hz=self.rate_hz,
                       telemetry_every=self.telemetry_every, ticks=n_ticks + 1,
                       phases=[_phase_dict(p) for p in (traj.phases or ())])
        k = 0
        perf = time.perf_counter
        while True:
            deadline = t0 + k * self.period_s
            self.clock.wait_until(deadline)
            start = self.clock.now()
            if start - deadline > self.period_s:
                # the host fell more than a whole period behind: shift the schedule instead of
                # firing late ticks back to back (the motion slows down, it never speeds up);
                # counted as a slip in the statistics
                t0 += start - deadline
                stats.slips += 1
                deadline = start
            w0 = perf()
            if self.on_tick is not None:
                self.on_tick(k, start)
            tt = min(k * self.period_s, duration)
            # (1) the safety channel first: an e-stop sends no new goal
            found: list[Fault] = []
            if self.safety is not None:
                found = self.monitors.check_safety(self.safety.state())
            if self._stop_requested.is_set():
                found.append(Fault(FaultKind.OPERATOR, Severity.ABORT, None, (), None, None, "",
                                   "stop requested by the operator"))
            w_sample = w_cmd = w_tel = perf()
            if not found:
                try:
                    s = traj.sample(tt)
                    w_sample = perf()
                    self.bus.command(dict(zip(names, s.goal_rad.tolist())))
                    sent_t = tt
                    w_cmd = perf()
                    if k % self.telemetry_every == 0 or k >= n_ticks:
                        frame = self.bus.read_telemetry()
                        self.last_frame = frame
                        w_tel = perf()
                        found = self.monitors.check_frame(frame, s.expected_rad)
                        telemetry_count += 1
                        if telemetry_count % log_every == 1 or log_every == 1:
                            self.log.write("telemetry", start, label=label, traj_t=tt,
                                           goal=s.goal_rad, expected=s.expected_rad, **frame_to_dict(frame))
                    else:
                        w_tel = perf()
                except DriverError as e:
                    found = [Fault(FaultKind.COMM_LOST, Severity.ABORT, getattr(e, "joint", None),
                                   tuple(x for x in (getattr(e, "servo_id", None),) if x is not None), None, None, "",
                                   f"bus error: {e}")]
                except KeyboardInterrupt:
                    found = [Fault(FaultKind.OPERATOR, Severity.ABORT, None, (), None, None, "", "interrupted (Ctrl+C)")]
                if not found or all(f.severity is Severity.WARNING for f in found):
                    if s.phase != phase:
                        phase = s.phase
                        self.log.write("phase", start, label=label, phase=phase, traj_t=tt,
                                       **_phase_info(traj, phase))
            w_mon = perf()
            for f in found:
                if f.severity is Severity.WARNING:
                    warnings.append(f)
                    logger.warning("%s: %s", label, f.message)
                    self.log.write("warning", start, label=label, traj_t=tt, fault=f)
            aborts = [f for f in found if f.severity is Severity.ABORT]
            compute = perf() - w0
            stats.record(start, deadline, compute, {"sample": w_sample - w0, "command": w_cmd - w_sample,
                                                    "telemetry": w_tel - w_cmd, "monitors": w_mon - w_tel})
            if aborts:
                fault = aborts[0]
                tt = sent_t if k > 0 else 0.0
                self._stop(traj, label, tt, fault, aborts, frame)
                break
            if self.on_progress is not None and k % self._progress_every == 0:
                self.on_progress(Progress(label, phase or "", tt / duration if duration > 0 else 1.0, tt,
                                          self.monitors.peaks, stats.recent_rate_hz()))
            if k >= n_ticks:
                break
            k += 1
        summary = stats.summary()
        completed = fault is None
        if completed:
            self.state = ExecState.IDLE
        self.log.write("round_end", self.clock.now(), label=label, completed=completed, traj_t=tt,
                       fault=fault, peaks=self.monitors.peaks, stats=summary.as_dict(),
                       warnings=len(warnings))
        self.log.sync()
        outcome = RoundOutcome(label=label, completed=completed, fault=fault, stopped_at_s=tt, duration_s=duration,
                               peaks=self.monitors.peaks, stats=summary, warnings=warnings, last_frame=frame)
        if self.on_motion_end is not None:
            self.on_motion_end(outcome)
        return outcome

    def _stop(self, traj: _Trajectory, label: str, at_s: float, fault: Fault, aborts: list[Fault],
              frame: TelemetryFrame | None) -> None:
        """THE stop path: stop streaming, hold the last commanded posture (torque on), log, fsync."""
        self.state = ExecState.HOLDING
        self.aborted = _Aborted(traj, label, at_s, fault)
        held: dict[str, float] | None = None
        hold_error = None
        try:
            held = self.bus.hold()
        except Exception as e:   # the bus may be what failed; the servos keep their last goal anyway
            hold_error = f"{type(e).__name__}: {e}"
            logger.error("%s: hold after abort failed (%s); the servos keep their last goal, torque on", label, e)
        logger.error("%s aborted at t = %.3f s: %s", label, at_s, fault.message)
        self.log.write("abort", self.clock.now(), label=label, traj_t=at_s, reason=fault.message, fault=fault,
                       faults=aborts, telemetry=frame_to_dict(frame) if frame is not None else None)
        self.log.write("hold", self.clock.now(), label=label,
                       held_rad=[held[n] for n in self.joint_names] if held else None, error=hold_error)
        self.log.sync()

    # -- internals ------------------------------------------------------------------------------
    def _check_thread(self) -> None:
        if threading.get_ident() != self._owner:
            raise DriverError("the executor owns its JointBus from the thread that created it; "
                              f"called from thread {threading.current_thread().name!r}")

    def _require_holding(self, what: str) -> _Aborted:
        if self.state is not ExecState.HOLDING or self.aborted is None:
            raise RuntimeError(f"{what} needs an aborted motion (HOLDING); the executor is {self.state.value}")
        return self.aborted


def _phase_dict(p: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key in ("name", "t_start", "t_end", "why_safe", "why", "legs"):
        if hasattr(p, key):
            v = getattr(p, key)
            out[key] = list(v) if isinstance(v, (tuple, frozenset, set)) else v
    return out


def _phase_info(traj: _Trajectory, name: str) -> Mapping[str, Any]:
    for p in traj.phases or ():
        if getattr(p, "name", None) == name:
            d = _phase_dict(p)
            d.pop("name", None)
            return d
    return {}
