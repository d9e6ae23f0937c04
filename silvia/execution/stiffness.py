"""Joint stiffness k [N·m/rad] of the position-controlled joints: the springs of the VJM.

A joint is driven by two MX-106 on one shaft, so its stiffness is the sum of the two servos'.
From a calibration (``silvia-calibration/1``, per joint, both servos together) when one exists;
until then a NOMINAL value from the Position P Gain (docs/execution.md, "Nominal stiffness"):

    k_servo = stall_torque · (P / 128) / 885 · 4096 / (2π)      [N·m/rad]

The MX(2.0) position loop outputs PWM = (P/128) · e with e the position error in pulses, and
885 is 100 % PWM. Assumed: at rest (no back-EMF) the output torque is proportional to PWM and
reaches the stall torque at 100 %; the I and D terms are zero (the robot description's gains);
the current limit is not reached first. At P = 850 and 8.4 N·m: 41.1 N·m/rad per servo, 82.2 per
joint, saturating (PWM 885) at 133 pulses = 11.7° of error.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from drivers.servo_map import ServoMap
from silvia.calibration_data import Calibration, resolve_stiffness
from silvia.errors import ConfigError

__all__ = ["JointStiffness", "joint_stiffness", "nominal_servo_stiffness", "stiffness_from_calibration"]

PWM_FULL_SCALE = 885          # MX(2.0) PWM Limit(36) maximum: 100 % duty (e-Manual)
P_GAIN_DIVISOR = 128.0        # K_P = Position P Gain(84) / 128 (e-Manual)
PULSES_PER_RAD = 4096 / (2.0 * math.pi)


@dataclass(frozen=True)
class JointStiffness:
    """Per-joint stiffness in ``joint_names`` order (= ServoMap.joint_names), N·m/rad."""

    joint_names: tuple[str, ...]
    k: np.ndarray  # (n,) N·m/rad, both servos of a pair together
    source: str  # "nominal (...)" or the calibration's name / sha256
    saturation_torque_nm: np.ndarray  # (n,) N·m, the pair's stall torque: beyond it the spring is not linear

    def of(self, joint: str) -> float:
        return float(self.k[self.joint_names.index(joint)])


def nominal_servo_stiffness(servo_map: ServoMap) -> float:
    """k of ONE servo [N·m/rad] from its Position P Gain and stall torque (see the module docstring)."""
    p = servo_map.bus.position_gains.p
    return servo_map.stall_torque_nm * (p / P_GAIN_DIVISOR) / PWM_FULL_SCALE * PULSES_PER_RAD


def joint_stiffness(servo_map: ServoMap, calibrated: Mapping[str, float] | None = None, *,
                    source: str | None = None) -> JointStiffness:
    """Stiffness of every joint: ``calibrated`` (joint -> k, both servos together) or nominal.

    A calibration must name every joint of the servo map with a finite k > 0; the error says which
    joint is missing or wrong and where it came from (``source``).
    """
    names = tuple(servo_map.joint_names)
    sat = np.full(len(names), 2.0 * servo_map.stall_torque_nm)
    if calibrated is None:
        ks = nominal_servo_stiffness(servo_map)
        return JointStiffness(names, np.full(len(names), 2.0 * ks),
                              f"nominal: 2 x {ks:.2f} N·m/rad per servo from Position P Gain "
                              f"{servo_map.bus.position_gains.p} and stall torque {servo_map.stall_torque_nm} N·m",
                              sat)
    missing = [n for n in names if n not in calibrated]
    extra = [n for n in calibrated if n not in names]
    if missing or extra:
        raise ConfigError(f"stiffness must be given for exactly the servo map's joints: missing {missing}, "
                          f"unknown {extra}", source=source, field="stiffness")
    k = np.array([float(calibrated[n]) for n in names])
    for n, v in zip(names, k):
        if not (math.isfinite(v) and v > 0):
            raise ConfigError(f"stiffness of {n} must be a finite number > 0 N·m/rad, got {v!r}",
                              source=source, field=f"stiffness.{n}")
    return JointStiffness(names, k, source or "calibration", sat)


def stiffness_from_calibration(servo_map: ServoMap, calibration: Calibration | None) -> JointStiffness:
    """k per joint from a ``silvia-calibration/1`` calibration; nominal for joints it did not measure.

    ``source`` says which file it came from and which joints fell back to the nominal value.
    """
    if calibration is None:
        return joint_stiffness(servo_map)
    nominal = 2.0 * nominal_servo_stiffness(servo_map)
    k, fallback = resolve_stiffness(calibration, servo_map.joint_names, nominal)
    src = f"calibration {calibration.source or '(in memory)'}"
    if fallback:
        src += f"; nominal {nominal:.1f} N·m/rad for {'all joints' if len(fallback) == len(k) else list(fallback)}"
    return joint_stiffness(servo_map, k, source=src)
