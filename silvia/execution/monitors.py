"""Safety monitors of the streaming loop: telemetry and the CAN safety channel -> structured faults.

Each monitor compares one measured quantity with a threshold from ``silvia-executor/1``:

=============  ===========================================================  ====================
kind           measured                                                     aborts when
=============  ===========================================================  ====================
temperature    hotter servo of the pair [°C]                                >= limit - abort_below
torque         |τ| of the joint from both servos' currents [N·m]            > tau_max/S_tau·margin
tracking       |q_measured - q_expected| [rad] (expected: compliant pose)   > abort_rad
pair_fight     the pair's currents oppose, or its angles disagree           N frames in a row
hardware_error Hardware Error Status bits of a servo                        any bit, at once
comm_lost      a servo silent longer than the servo map's loss window       at once
estop          CAN e-stop asserted (frame, heartbeat flag, malformed)       at once
heartbeat      no fresh operator heartbeat for heartbeat_timeout_s          at once (if enabled)
=============  ===========================================================  ====================

Only fresh samples are judged (a servo that missed a cycle is judged by the comm monitors).
Tracking compares with ``expected_rad`` (where the compliant robot should be), not with the goal
(which includes the VJM offsets pushed into the surfaces). Warnings are reported once per joint
and kind until the condition clears.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from drivers.can_safety import SafetyState
from drivers.joints import TelemetryFrame, hardware_error_text
from drivers.servo_map import ServoMap
from silvia.execution.config import CanSettings, MonitorThresholds

__all__ = ["Fault", "FaultKind", "Monitors", "Peaks", "Severity"]


class FaultKind(str, enum.Enum):
    TEMPERATURE = "temperature"
    TORQUE = "torque"
    TRACKING = "tracking"
    PAIR_FIGHT = "pair_fight"
    HARDWARE_ERROR = "hardware_error"
    COMM_STALE = "comm_stale"
    COMM_LOST = "comm_lost"
    ESTOP = "estop"
    HEARTBEAT_LOST = "heartbeat_lost"
    OPERATOR = "operator"          # Ctrl+C or an explicit stop request


class Severity(str, enum.Enum):
    WARNING = "warning"
    ABORT = "abort"


@dataclass(frozen=True)
class Fault:
    """One monitor finding, as data: what, where (joint and servo ids), measured value and limit."""

    kind: FaultKind
    severity: Severity
    joint: str | None
    servo_ids: tuple[int, ...]
    value: float | None
    limit: float | None
    unit: str
    message: str

    def as_dict(self) -> dict[str, Any]:
        return {"kind": self.kind.value, "severity": self.severity.value, "joint": self.joint,
                "servo_ids": list(self.servo_ids), "value": self.value, "limit": self.limit, "unit": self.unit,
                "message": self.message}

    def __str__(self) -> str:
        return self.message


@dataclass
class Peaks:
    """Worst values seen since the last reset (for the live line and the round summary)."""

    hottest_c: float = -math.inf
    hottest_joint: str | None = None
    torque_use: float = 0.0          # |τ| / (tau_max/S_tau)
    torque_joint: str | None = None
    tracking_rad: float = 0.0
    tracking_joint: str | None = None

    def as_dict(self) -> dict[str, Any]:
        return {"hottest_c": self.hottest_c if math.isfinite(self.hottest_c) else None,
                "hottest_joint": self.hottest_joint, "torque_use": self.torque_use, "torque_joint": self.torque_joint,
                "tracking_rad": self.tracking_rad, "tracking_joint": self.tracking_joint}


class Monitors:
    """Judges telemetry frames and safety states; keeps the consecutive-sample counters.

    ``torque_limit_nm`` is the plan's per-joint limit tau_max/S_tau.
    """

    def __init__(self, thresholds: MonitorThresholds, can: CanSettings, servo_map: ServoMap, *,
                 torque_limit_nm: float) -> None:
        th = thresholds
        self.th = th
        self.can = can
        self.map = servo_map
        self.joint_names: tuple[str, ...] = servo_map.joint_names
        limit_c = float(servo_map.bus.temperature_limit_c)
        self.temperature_limit_c = limit_c
        self.temperature_warn_c = limit_c - th.temperature_warn_below_limit_c
        self.temperature_abort_c = limit_c - th.temperature_abort_below_limit_c
        self.torque_limit_nm = torque_limit_nm
        self.torque_warn_nm = torque_limit_nm * th.torque_warn_fraction
        self.torque_abort_nm = torque_limit_nm * th.torque_abort_margin
        n = len(self.joint_names)
        self._torque_count = np.zeros(n, dtype=int)
        self._tracking_count = np.zeros(n, dtype=int)
        self._pair_count = np.zeros(n, dtype=int)
        self._stale_count = np.zeros(n, dtype=int)
        self._warned: set[tuple[FaultKind, str]] = set()
        self.peaks = Peaks()

    def reset_peaks(self) -> Peaks:
        """Start a new round's peaks; returns the old ones."""
        old, self.peaks = self.peaks, Peaks()
        return old

    def reset_counters(self) -> None:
        for c in (self._torque_count, self._tracking_count, self._pair_count, self._stale_count):
            c[:] = 0
        self._warned.clear()

    # -- telemetry ----------------------------------------------------------------------------
    def check_frame(self, frame: TelemetryFrame, expected_rad: Sequence[float] | np.ndarray) -> list[Fault]:
        """Every warning and abort found in one telemetry frame (aborts first)."""
        aborts: list[Fault] = []
        warnings: list[Fault] = []
        th, pk = self.th, self.peaks
        for i, name in enumerate(self.joint_names):
            j = frame.joints[name]
            ids = j.servo_ids
            if j.lost:
                silent = tuple(s.servo_id for s in j.servos if not s.fresh) or ids
                aborts.append(Fault(FaultKind.COMM_LOST, Severity.ABORT, name, silent, j.age_s,
                                    self.map.monitor.loss_window_s, "s",
                                    f"{name}: servo id(s) {list(silent)} silent for {j.age_s:.3f} s "
                                    f"(loss window {self.map.monitor.loss_window_s:g} s)"))
                continue
            if j.stale:
                self._stale_count[i] += 1
                if self._stale_count[i] >= th.stale_warn_frames:
                    silent = tuple(s.servo_id for s in j.servos if not s.fresh)
                    self._warn(warnings, FaultKind.COMM_STALE, name, silent, float(self._stale_count[i]),
                               float(th.stale_warn_frames), "frames",
                               f"{name}: servo id(s) {list(silent)} missed {self._stale_count[i]} frames in a row")
                # a stale sample is not judged by the other monitors
                continue
            self._stale_count[i] = 0
            self._clear(FaultKind.COMM_STALE, name)
            for s in j.servos:
                if s.hardware_error:
                    aborts.append(Fault(FaultKind.HARDWARE_ERROR, Severity.ABORT, name, (s.servo_id,),
                                        float(s.hardware_error), 0.0, "bits",
                                        f"{name}: servo id {s.servo_id} reports hardware error "
                                        f"{hardware_error_text(s.hardware_error)} (0x{s.hardware_error:02x})"))
            # temperature
            temp = j.temperature_c
            hot_id = max(j.servos, key=lambda s: s.temperature_c).servo_id
            if temp > pk.hottest_c:
                pk.hottest_c, pk.hottest_joint = temp, name
            if temp >= self.temperature_abort_c:
                aborts.append(Fault(FaultKind.TEMPERATURE, Severity.ABORT, name, (hot_id,), temp,
                                    self.temperature_abort_c, "degC",
                                    f"{name}: servo id {hot_id} at {temp:.0f} °C, abort level {self.temperature_abort_c:g} °C "
                                    f"({th.temperature_abort_below_limit_c:g} °C below its shutdown limit "
                                    f"{self.temperature_limit_c:g} °C)"))
            elif temp >= self.temperature_warn_c:
                self._warn(warnings, FaultKind.TEMPERATURE, name, (hot_id,), temp, self.temperature_warn_c, "degC",
                           f"{name}: servo id {hot_id} at {temp:.0f} °C (warning level {self.temperature_warn_c:g} °C)")
            else:
                self._clear(FaultKind.TEMPERATURE, name)
            # torque
            tau = abs(j.torque_nm)
            use = tau / self.torque_limit_nm
            if use > pk.torque_use:
                pk.torque_use, pk.torque_joint = use, name
            if tau > self.torque_abort_nm:
                self._torque_count[i] += 1
                if self._torque_count[i] >= th.torque_abort_samples:
                    aborts.append(Fault(FaultKind.TORQUE, Severity.ABORT, name, ids, j.torque_nm, self.torque_abort_nm,
                                        "N*m", f"{name}: |torque| {tau:.2f} N·m above {self.torque_abort_nm:.2f} N·m "
                                        f"(tau_max/S_tau x {th.torque_abort_margin:g}) for {self._torque_count[i]} samples"))
            else:
                self._torque_count[i] = 0
            if tau > self.torque_warn_nm:
                self._warn(warnings, FaultKind.TORQUE, name, ids, j.torque_nm, self.torque_warn_nm, "N*m",
                           f"{name}: |torque| {tau:.2f} N·m above the warning level {self.torque_warn_nm:.2f} N·m")
            else:
                self._clear(FaultKind.TORQUE, name)
            # tracking
            err = j.position_rad - float(expected_rad[i])
            aerr = abs(err)
            if aerr > pk.tracking_rad:
                pk.tracking_rad, pk.tracking_joint = aerr, name
            if aerr > th.tracking_abort_rad:
                self._tracking_count[i] += 1
                if self._tracking_count[i] >= th.tracking_abort_samples:
                    aborts.append(Fault(FaultKind.TRACKING, Severity.ABORT, name, ids, err, th.tracking_abort_rad, "rad",
                                        f"{name}: tracking error {err:+.3f} rad beyond {th.tracking_abort_rad:g} rad for "
                                        f"{self._tracking_count[i]} samples"))
            else:
                self._tracking_count[i] = 0
            if aerr > th.tracking_warn_rad:
                self._warn(warnings, FaultKind.TRACKING, name, ids, err, th.tracking_warn_rad, "rad",
                           f"{name}: tracking error {err:+.3f} rad (warning level {th.tracking_warn_rad:g} rad)")
            else:
                self._clear(FaultKind.TRACKING, name)
            # the pair
            if j.fighting or j.pair_mismatch:
                self._pair_count[i] += 1
                if self._pair_count[i] >= th.pair_abort_samples:
                    a, b = j.servos
                    aborts.append(Fault(FaultKind.PAIR_FIGHT, Severity.ABORT, name, ids, j.disagreement_rad,
                                        self.map.monitor.pair_disagreement_rad, "rad",
                                        f"{name}: servos {ids[0]}/{ids[1]} "
                                        f"{'fight (currents ' + format(a.current_a, '+.2f') + ' / ' + format(b.current_a, '+.2f') + ' A)' if j.fighting else 'disagree'}"
                                        f", angle difference {j.disagreement_rad:+.4f} rad, for {self._pair_count[i]} frames"))
            else:
                self._pair_count[i] = 0
        return aborts + warnings

    # -- CAN safety channel --------------------------------------------------------------------
    def check_safety(self, state: SafetyState) -> list[Fault]:
        if state.estop:
            return [Fault(FaultKind.ESTOP, Severity.ABORT, None, (), 1.0, 0.0, "",
                          "CAN e-stop asserted by the operator")]
        if self.can.abort_on_heartbeat_loss and not state.heartbeat_ok:
            age = state.heartbeat_age_s
            return [Fault(FaultKind.HEARTBEAT_LOST, Severity.ABORT, None, (), age, self.can.heartbeat_timeout_s, "s",
                          "no operator heartbeat on the CAN safety channel" if age is None else
                          f"operator heartbeat lost: last fresh one {age:.3f} s ago "
                          f"(timeout {self.can.heartbeat_timeout_s:g} s)")]
        return []

    # -- internals ------------------------------------------------------------------------------
    def _warn(self, out: list[Fault], kind: FaultKind, joint: str, ids: tuple[int, ...], value: float,
              limit: float, unit: str, message: str) -> None:
        key = (kind, joint)
        if key in self._warned:
            return
        self._warned.add(key)
        out.append(Fault(kind, Severity.WARNING, joint, ids, value, limit, unit, message))

    def _clear(self, kind: FaultKind, joint: str) -> None:
        self._warned.discard((kind, joint))
