"""Torque constant of each servo (``silvia calibrate torque-constant``): known loads on a free joint.

At rest, the two servos of a joint balance the external load L [N·m, joint frame]:

    K_t0·c_0 + K_t1·c_1 = −L            (c_k: servo k's current in the joint frame [A])

One load cannot tell the two servos apart (their currents stay in a fixed ratio), so at each load
the two goals are also moved against each other by small differentials (servo 0 +δ/2, servo 1
−δ/2): that changes how the load is shared without changing the sum. Least squares over
(loads × differentials) gives K_t0 and K_t1, with R² and the RMS residual [N·m].

Hardware procedure (docs/calibration.md): robot on its stand, the leg free; for each joint the
routine asks for each load in turn: with the link after the joint horizontal, hang a known mass m
at a known distance r from the joint axis (τ = m·g·r), pulling in the stated direction, press
Enter; then remove it. On the emulator the load is ``set_external_torque``.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from calibration.measure import LimitPassed, Session
from calibration.rig import Rig
from calibration.settings import MonitorLimits, TorqueConstantSettings
from drivers.errors import DriverError
from drivers.joints import JointBus
from silvia.calibration_data import Calibration, JointCalibration, TorqueConstantFit

__all__ = ["TorqueConstantResult", "apply_torque_constant_results", "fit_torque_constants", "measure_torque_constants"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class TorqueConstantResult:
    joint: str
    torque_constants_nm_per_a: tuple[float, float]
    r2: float
    residual_nm: float
    points: int
    ok: bool
    reason: str = ""


def fit_torque_constants(currents: np.ndarray, loads: np.ndarray) -> tuple[tuple[float, float], float, float]:
    """((K_t0, K_t1) [N·m/A], R², RMS residual [N·m]) of K_t0·c0 + K_t1·c1 = −L.

    ``currents`` shape (n, 2) [A, joint frame], ``loads`` shape (n,) [N·m].
    """
    a = np.asarray(currents, float)
    y = -np.asarray(loads, float)
    kt, *_ = np.linalg.lstsq(a, y, rcond=None)
    res = y - a @ kt
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - float(np.sum(res ** 2)) / ss_tot if ss_tot > 0 else 0.0
    return (float(kt[0]), float(kt[1])), r2, float(np.sqrt(np.mean(res ** 2)))


def measure_torque_constants(joints: JointBus, rig: Rig, names: Sequence[str], settings: TorqueConstantSettings,
                             limits: MonitorLimits) -> list[TorqueConstantResult]:
    """Apply each load of ``settings.loads_nm`` (and none) to each joint; fit K_t per servo."""
    session = Session(joints, rig, limits, names)
    loads = [0.0] + [x for x in settings.loads_nm if x != 0]
    diffs = settings.differential_rad
    out = []
    try:
        for i, name in enumerate(names):
            hold = joints.goals_rad()[name]
            rows, ys = [], []
            for li, load in enumerate(loads):
                rig.report(f"[torque-constant] {name} ({i + 1}/{len(names)}): load {load:+.2f} N·m "
                           f"({li + 1}/{len(loads)}), {len(diffs)} differentials")
                rig.apply_load(name, load)
                for d in diffs:
                    session.command_servos(name, hold, (d / 2, -d / 2))
                    session.settle(settings.settle_s)
                    s = session.sample([name], settings.samples, settings.sample_interval_s)[name]
                    rows.append(s.servo_currents_a)
                    ys.append(load)
            rig.apply_load(name, 0.0)
            session.command({name: hold})
            session.settle(settings.settle_s)
            kt, r2, resid = fit_torque_constants(np.array(rows), np.array(ys))
            reason = ""
            if min(kt) <= 0:
                reason = f"a torque constant came out <= 0 ({kt[0]:.3f}, {kt[1]:.3f} N·m/A): check the load direction"
            elif r2 < settings.min_r2:
                reason = f"R² {r2:.4f} is below {settings.min_r2:g}: the load was not steady or the joint touched something"
            out.append(TorqueConstantResult(name, kt, r2, resid, len(ys), not reason, reason))
            rig.report(f"[torque-constant] {name}: K_t {kt[0]:.4f} / {kt[1]:.4f} N·m/A, R² {r2:.5f}, residual "
                       f"{resid:.4f} N·m" + (f"; REFUSED: {reason}" if reason else ""))
    except (LimitPassed, DriverError) as e:
        raise session.abort(str(e)) from e
    return out


def apply_torque_constant_results(cal: Calibration, results: Sequence[TorqueConstantResult]) -> dict[str, JointCalibration]:
    return {r.joint: replace(cal.joint(r.joint), torque_constants_nm_per_a=r.torque_constants_nm_per_a,
                             torque_constant_fit=TorqueConstantFit(r.r2, r.residual_nm, r.points))
            for r in results if r.ok}
