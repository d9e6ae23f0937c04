"""Shared by the routines: settle, averaged samples, the limits monitor and the safe abort.

Abort = hold, then go back to the start posture: the goals are re-sent as they are (torque stays
on), then ramped back to the start goals in small steps. Nothing here turns torque off.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from calibration.errors import CalibrationAborted
from calibration.rig import Rig
from calibration.settings import MonitorLimits
from drivers.dynamixel.tables import Reg
from drivers.errors import DriverError
from drivers.joints import JointBus, TelemetryFrame
from drivers.servo_map import RAD_PER_PULSE

__all__ = ["JointSample", "LimitPassed", "Session", "RAD_PER_COUNT"]

logger = logging.getLogger(__name__)

RAD_PER_COUNT = RAD_PER_PULSE
_RAMP_STEP_RAD = 0.01
_SETTLE_CHUNK_S = 0.1


class LimitPassed(Exception):
    """Internal: a monitored limit was passed (the session turns it into a safe abort)."""


@dataclass(frozen=True)
class JointSample:
    """One joint, averaged over a few telemetry frames (joint frame, SI)."""

    goal_rad: float                             # what was commanded (mean of the two servos' goals)
    position_rad: float                         # mean of the two servos
    torque_nm: float                            # both servos, with the map's (calibrated) K_t
    servo_positions_rad: tuple[float, float]
    servo_currents_a: tuple[float, float]       # joint frame (direction applied)
    disagreement_rad: float                     # servo 0 − servo 1
    disagreement_se_rad: float                  # its standard error over the frames (0 for one frame)
    temperature_c: float                        # hottest sample
    frames: int


class Session:
    """A routine's access to the joints: commands, settling, monitored samples, safe abort."""

    def __init__(self, joints: JointBus, rig: Rig, limits: MonitorLimits, watched: Sequence[str]):
        self.joints = joints
        self.rig = rig
        self.limits = limits
        self.watched = list(watched)
        self.start_goals = dict(joints.goals_rad())

    # -- monitor ----------------------------------------------------------------------------
    def check(self, frame: TelemetryFrame) -> None:
        for n in self.watched:
            j = frame.joints[n]
            if j.lost or j.hardware_error:
                raise LimitPassed(f"{n}: {'; '.join(p for p in frame.problems() if p.startswith(n)) or 'fault'}")
            if abs(j.torque_nm) > self.limits.torque_limit_nm:
                raise LimitPassed(f"{n}: joint torque {j.torque_nm:+.2f} N·m passed the limit "
                                  f"±{self.limits.torque_limit_nm:g} N·m")
            if j.temperature_c > self.limits.temperature_limit_c:
                raise LimitPassed(f"{n}: temperature {j.temperature_c:.0f} °C passed the limit "
                                  f"{self.limits.temperature_limit_c:g} °C")

    def read(self) -> TelemetryFrame:
        frame = self.joints.read_telemetry()
        self.check(frame)
        return frame

    def settle(self, seconds: float) -> None:
        """Wait ``seconds`` with the limits checked every 0.1 s (the first read also makes sure the
        last fire-and-forget command has reached the servos before time moves on)."""
        self.read()
        left = seconds
        while left > 1e-9:
            dt = min(_SETTLE_CHUNK_S, left)
            self.rig.wait(dt)
            left -= dt
            self.read()

    def sample(self, names: Sequence[str], n: int, interval_s: float) -> dict[str, JointSample]:
        """Average ``n`` frames, ``interval_s`` apart."""
        goals = self.joints.goals_rad()
        acc: dict[str, list] = {k: [] for k in names}
        for i in range(n):
            if i and interval_s > 0:
                self.rig.wait(interval_s)
            frame = self.read()
            for k in names:
                acc[k].append(frame.joints[k])
        out = {}
        for k, js in acc.items():
            out[k] = JointSample(
                goal_rad=goals.get(k, math.nan),
                position_rad=float(np.mean([j.position_rad for j in js])),
                torque_nm=float(np.mean([j.torque_nm for j in js])),
                servo_positions_rad=(float(np.mean([j.servo_positions_rad[0] for j in js])),
                                     float(np.mean([j.servo_positions_rad[1] for j in js]))),
                servo_currents_a=(float(np.mean([j.servos[0].current_a for j in js])),
                                  float(np.mean([j.servos[1].current_a for j in js]))),
                disagreement_rad=float(np.mean([j.disagreement_rad for j in js])),
                disagreement_se_rad=float(np.std([j.disagreement_rad for j in js], ddof=1) / np.sqrt(len(js)))
                if len(js) > 1 else 0.0,
                temperature_c=max(j.temperature_c for j in js), frames=len(js))
        return out

    # -- commands ---------------------------------------------------------------------------
    def command(self, goals: Mapping[str, float]) -> None:
        self.joints.command(goals)

    def command_servos(self, joint: str, q_rad: float, servo_offsets_rad: tuple[float, float]) -> None:
        """Goal of each servo of one joint separately: servo k at ``q + servo_offsets_rad[k]``.

        Used to shift the two servos against each other (the pair routines). The joint layer's
        own goal record is restored by the next :meth:`command` of that joint.
        """
        j = self.joints.map.joint(joint)
        payload = {sid: j.rad_to_raw(k, q_rad + servo_offsets_rad[k]) for k, sid in enumerate(j.servo_ids)}
        self.joints.bus.sync_write(Reg.GOAL_POSITION, payload)

    def ramp_to(self, goals: Mapping[str, float], settle_s: float = 0.05) -> None:
        """Move the goals to ``goals`` in steps of at most 0.01 rad (monitored)."""
        now = self.joints.goals_rad()
        steps = max([1] + [math.ceil(abs(goals[k] - now.get(k, goals[k])) / _RAMP_STEP_RAD) for k in goals])
        for i in range(1, steps + 1):
            a = i / steps
            self.command({k: now.get(k, g) + a * (g - now.get(k, g)) for k, g in goals.items()})
            self.settle(settle_s)

    def abort(self, why: str) -> CalibrationAborted:
        """Hold, then return to the start posture; returns the error to raise (exit code 3)."""
        self.rig.report(f"ABORT: {why}; holding, then returning to the start posture")
        logger.error("calibration aborted: %s", why)
        back = "returned to the start posture"
        try:
            self.joints.hold()                          # the last goals re-sent as they are, torque on
            start = {k: v for k, v in self.start_goals.items() if k in self.watched}
            now = self.joints.goals_rad()
            steps = max([1] + [math.ceil(abs(start[k] - now[k]) / _RAMP_STEP_RAD) for k in start])
            for i in range(1, steps + 1):
                a = i / steps
                self.joints.command({k: now[k] + a * (start[k] - now[k]) for k in start})
                self.joints.read_telemetry()
                self.rig.wait(0.05)
        except (DriverError, OSError) as e:      # best effort: the goals already sent stay held
            back = f"could not return to the start posture ({e}); the last goals are held"
        return CalibrationAborted(f"{why}; {back}, torque on")
