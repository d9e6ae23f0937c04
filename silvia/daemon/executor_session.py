"""The daemon's rounds, run by the executor of ``silvia run`` (issue 6), unchanged.

Executor calls used (``silvia.execution.executor.Executor``), all from the bus-owner thread
except ``request_stop``:

- ``Executor(joint_bus, config, clock, torque_limit_nm=, log=, rate_hz=, telemetry_every=,
  on_progress=, on_tick=)``, built when the first motion of a loaded plan starts;
- ``run_round(trajectory, label) -> RoundOutcome`` (``.completed``, ``.fault``) for the settle move
  (``silvia.execution.trajectory.settle_trajectory``, as ``silvia run`` does before round 1) and
  for each round's ``RoundTrajectory``;
- ``retry() -> RoundOutcome`` (the rest of the motion from rest at the held posture) and
  ``retreat() -> RoundOutcome`` after an abort;
- ``request_stop()`` for ``abort`` (any thread; sets a flag, the loop stops within one tick and
  holds with torque on);
- the executor's ``log`` (``EventLog``), written to ``--record-dir`` as JSONL.

The plan's trajectories come from ``silvia.commands.run_cmd.prepare`` (the same checks and
trajectory building as ``silvia run``). With ``--record-dir`` every session also writes a rerun
recording through :class:`silvia.recording.RecorderTap` (wrapped JointBus and trajectories,
``on_tick``), which never blocks the loop.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from silvia.daemon.control import Controller, RoundOutcome

__all__ = ["ExecutorRoundSession", "make_session_factory", "prepare_plan"]

logger = logging.getLogger(__name__)


def prepare_plan(plan_or_path: Any, robot: str, executor_config: Path | None) -> Any:
    """``silvia run``'s checks and trajectories for a plan (raises ConfigError with the reasons)."""
    from silvia.commands.run_cmd import prepare

    return prepare(plan_or_path, robot=robot, config_path=executor_config)


class ExecutorRoundSession:
    """One loaded plan on the executor. Round ``j`` is ``prep.trajectories[j - 1]``."""

    def __init__(self, prep: Any, joints: Any, controller: Controller, *, record_dir: Path | None,
                 body_state: Callable[[], Any] | None = None, clock: Any = None):
        from silvia.execution.clock import RealtimeClock
        from silvia.execution.eventlog import EventLog
        from silvia.execution.executor import Executor

        self.prep = prep
        self.controller = controller
        self.joints = joints
        self.clock = clock if clock is not None else RealtimeClock()
        stem = f"{time.strftime('%Y%m%dT%H%M%S')}-{Path(prep.plan.source or 'plan').stem}"
        self.log_path = record_dir / f"{stem}.jsonl" if record_dir else None
        self.log = EventLog(self.log_path)
        self.recorder = None
        self.tap = None
        bus = joints
        trajectories = list(prep.trajectories)
        if record_dir is not None:
            from silvia.recording import RecorderTap, RunRecorder

            self.recorder = RunRecorder(record_dir / f"{stem}.rrd", prep.robot, joint_names=joints.map.joint_names,
                                        plan=prep.plan).start()
            self.tap = RecorderTap(self.recorder, prep.rate_hz, body_state=body_state)
            bus = self.tap.bus(joints)
            trajectories = [self.tap.trajectory(t) for t in trajectories]
        self.trajectories = trajectories
        p = prep.plan.parameters
        self.executor = Executor(bus, prep.config, self.clock, torque_limit_nm=p.tau_max / p.s_tau,
                                 log=self.tap.log(self.log) if self.tap else self.log,
                                 rate_hz=prep.rate_hz, telemetry_every=prep.telemetry_every,
                                 on_progress=self._on_progress, on_tick=self.tap.on_tick if self.tap else None)
        self.log.write("run_start", None, mode="daemon", plan={"source": prep.plan.source, "sequence":
                       prep.plan.sequence, "rounds": len(prep.plan.rounds) - 1},
                       robot={"name": prep.robot.name, "source": prep.robot.source, "sha256": prep.robot.sha256},
                       calibration=prep.calibration, rate_hz=prep.rate_hz)
        self.log.sync()
        self._settled = False
        self._aborted_motion: str | None = None  # "settle" or "round"
        self._stop_reason: str | None = None

    # -- progress and events ----------------------------------------------------------------------
    def _on_progress(self, p: Any) -> None:
        self.controller.on_executor_event({"event": "progress", "label": p.label, "phase": p.phase,
                                           "progress": round(float(p.progress), 4), "t": p.t,
                                           "rate_hz": p.rate_hz, **{f"peak_{k}": v for k, v in p.peaks.as_dict().items()}})

    def _event(self, kind: str, text: str, level: str = "INFO") -> None:
        if self.tap is not None:
            self.tap.event(self.clock.now(), kind, text, level)

    # -- RoundSession ----------------------------------------------------------------------------
    def abort(self, reason: str) -> None:
        self._stop_reason = reason
        self.executor.request_stop()

    def run_round(self, index: int) -> RoundOutcome:
        if not 1 <= index <= len(self.trajectories):
            raise ValueError(f"round {index} is not in the plan (1..{len(self.trajectories)})")
        r = self.prep.plan.rounds[index]
        if self.recorder is not None:
            self.recorder.begin_round(index, r.com, r.rpy)
        if index == 1 and not self._settled:
            out = self._settle()
            if not out.completed:
                self._aborted_motion = "settle"
                return self._outcome(index, out, "aborted")
            self._settled = True
        return self._run(index)

    def _settle(self) -> Any:
        """Round 0, as ``silvia run``: from the adopted posture to the initial stance's VJM goals."""
        from silvia.execution.trajectory import settle_trajectory

        names = self.executor.joint_names
        goals = self.joints.goals_rad()
        prep = self.prep
        settle = settle_trajectory(np.array([goals[n] for n in names]), prep.plan, prep.stiffness, prep.robot,
                                   prep.servo_map)
        if self.tap is not None:
            settle = self.tap.trajectory(settle)
        self._event("motion", "settle: from the adopted posture to the initial stance's VJM goals")
        return self._flushed(self.executor.run_round(settle, "settle"))

    def _run(self, index: int) -> RoundOutcome:
        self._event("round", f"round {index} starts")
        out = self._flushed(self.executor.run_round(self.trajectories[index - 1], f"round {index}"))
        if out.completed:
            self._aborted_motion = None
            return self._outcome(index, out, "completed")
        self._aborted_motion = "round"
        return self._outcome(index, out, "aborted")

    def retry(self) -> RoundOutcome:
        index = self._held_index()
        last = self._flushed(self.executor.retry())
        if not last.completed:
            return self._outcome(index, last, "aborted")
        if self._aborted_motion == "settle":  # the settle is done now: run the round itself
            self._settled = True
            return self._run(index)
        self._aborted_motion = None
        return self._outcome(index, last, "completed")

    def retreat(self) -> RoundOutcome:
        index = self._held_index()
        back = self._flushed(self.executor.retreat())
        if not back.completed:
            return self._outcome(index, back, "aborted")
        if self._aborted_motion == "settle":
            self._settled = False
        self._aborted_motion = None
        return self._outcome(index, back, "retreated")

    def _held_index(self) -> int:
        st = self.controller.status()
        held = (st.get("plan") or {}).get("held_round")
        return int(held or 0)

    def close(self) -> None:
        try:
            self.log.close()
        finally:
            if self.recorder is not None:
                self.recorder.close()

    # -- helpers ---------------------------------------------------------------------------------
    def _flushed(self, out: Any) -> Any:
        """Queue the motion's last tick (warnings and aborts reach the recording through the log tap)."""
        if self.tap is not None:
            self.tap.flush()
        return out

    def _outcome(self, index: int, out: Any, status: str) -> RoundOutcome:
        reason = None
        if out.fault is not None:
            reason = out.fault.message
            if self._stop_reason and "operator" in reason:
                reason = f"{reason} ({self._stop_reason})"
        self._stop_reason = None
        return RoundOutcome(index, status, reason, {
            "label": out.label, "stopped_at_s": out.stopped_at_s, "duration_s": out.duration_s,
            "peaks": out.peaks.as_dict(), "stats": out.stats.as_dict(),
            "fault": out.fault.as_dict() if out.fault is not None else None})


def make_session_factory(opts: Any, get_bus: Callable[[], Any],
                         controller_ref: list[Controller]) -> Callable[[Any, Any], ExecutorRoundSession]:
    """``factory(plan, joints)`` for :class:`~silvia.daemon.control.Controller` (fails here if the
    executor modules cannot be imported, so the daemon says at start-up that it cannot move)."""
    import silvia.execution.executor  # noqa: F401  (import check)
    from silvia.commands import run_cmd  # noqa: F401

    def body_state() -> Any:
        return get_bus().extra.body.state()

    def factory(plan: Any, joints: Any) -> ExecutorRoundSession:
        checker = controller_ref[0]._check_plan
        prep = checker.prepared(plan) if hasattr(checker, "prepared") else None
        if prep is None:
            prep = prepare_plan(plan, opts.robot, opts.executor_config)
        bus = get_bus()
        has_body = bus is not None and bus.extra is not None and hasattr(bus.extra, "body")
        return ExecutorRoundSession(prep, joints, controller_ref[0], record_dir=opts.record_dir,
                                    body_state=body_state if has_body else None,
                                    clock=bus.clock if bus is not None else None)

    return factory
