"""Zero offsets of the two servos of each joint (``silvia calibrate pairs``).

With the leg free (robot on its stand, nothing touching the leg) a joint's two servos read

    q_k = φ + d_k·e_k − o_k            (φ the true shaft angle, e_k the servo's assembly error,
                                         o_k the zero offset the servo map applies)

so their disagreement D = q_0 − q_1 does not depend on where the shaft is, and offsets
o_0 + D/2, o_1 − D/2 make them agree while keeping the joint's mean reading (the only absolute
reference the pair has; an absolute joint zero needs a jig). D is measured at several small goal
moves of each servo, so the shaft rests at different fractions of an encoder count and the
rounding of the two encoders averages out, then again under a light load in each direction: a
disagreement that changes with load is backlash or a slipping horn, not an offset, and is refused.
The opposing currents (the pair fighting) are reported before and after.

``--write`` also moves the correction into each servo's Homing Offset(20) (EEPROM): only after the
routine has checked that the joint carries no load (both currents below ``no_load_current_a``),
with torque off for that joint only, for as short as the write takes, then torque on again
without a jump. The calibration file then records the Homing Offsets and the sub-count remainder.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from calibration.errors import CalibrationAborted
from calibration.measure import RAD_PER_COUNT, LimitPassed, Session
from calibration.rig import Rig
from calibration.settings import MonitorLimits, PairSettings
from drivers.dynamixel.tables import Reg
from drivers.errors import DriverError
from drivers.joints import JointBus
from silvia.calibration_data import Calibration, JointCalibration

__all__ = ["PairResult", "apply_pair_results", "homing_offset_mismatches", "measure_pairs", "provisional_offsets",
           "write_homing_offsets"]

logger = logging.getLogger(__name__)
MAX_HOMING_MODE3 = 1024          # counts: what single-turn position mode honours


@dataclass(frozen=True)
class PairResult:
    joint: str
    disagreement_rad: float                  # q0 − q1 before, at rest (mean over the postures)
    disagreement_load_rad: float             # the same under the light load (mean of both directions)
    fight_currents_a: tuple[float, float]    # joint-frame currents at rest, before
    offsets_before_rad: tuple[float, float]
    offsets_rad: tuple[float, float]         # the new zero offsets
    residual_rad: float                      # q0 − q1 after the new offsets, at rest
    fight_currents_after_a: tuple[float, float]
    ok: bool
    reason: str = ""

    @property
    def opposing(self) -> bool:
        return self.fight_currents_a[0] * self.fight_currents_a[1] < 0


def homing_offset_mismatches(joints: JointBus, cal_joints: dict[str, JointCalibration]) -> list[str]:
    """Servos whose Homing Offset(20) differs from what the calibration recorded (its zero offsets
    are relative to that reading, so they would be wrong): one line per servo, empty if all agree."""
    n = joints.map.monitor.num_retry
    out = []
    for name, c in cal_joints.items():
        for k, sid in enumerate(joints.map.joint(name).servo_ids):
            have = joints.bus.read(sid, Reg.HOMING_OFFSET, num_retry=n)
            if have != c.homing_offsets_counts[k]:
                out.append(f"{joints.map.describe_servo(sid)}: Homing Offset is {have} counts, the calibration "
                           f"recorded {c.homing_offsets_counts[k]}")
    return out


def provisional_offsets(joints: JointBus, names: Sequence[str], samples: int = 5) -> tuple[JointBus, dict[str, float]]:
    """Before torque is on: the disagreement of each pair read with torque OFF (positions can be
    read without it), folded into the offsets so that a pair misaligned beyond the joint layer's
    ``pair_disagreement_rad`` can get torque at all. Returns a JointBus with those offsets and the
    disagreement found per joint [rad]. Nothing moves."""
    acc: dict[str, list[float]] = {n: [] for n in names}
    for _ in range(samples):
        frame = joints.read_telemetry()
        for n in names:
            acc[n].append(frame.joints[n].disagreement_rad)
    found = {n: float(np.mean(v)) for n, v in acc.items()}
    offsets = {}
    for n, d in found.items():
        o = joints.map.joint(n).zero_offsets_rad
        offsets[n] = (o[0] + d / 2, o[1] - d / 2)
    new = JointBus(joints.bus, joints.map.with_zero_offsets(offsets), clock=joints.clock)
    new.bring_up()
    return new, found


def measure_pairs(joints: JointBus, rig: Rig, names: Sequence[str], settings: PairSettings,
                  limits: MonitorLimits) -> tuple[list[PairResult], JointBus]:
    """Measure every joint of ``names``; returns the results and a JointBus using the new offsets."""
    session = Session(joints, rig, limits, names)
    results: list[tuple[str, float, float, tuple[float, float], str]] = []
    steps = settings.posture_steps_counts
    try:
        for i, name in enumerate(names):
            hold = joints.goals_rad()[name]
            rig.report(f"[pairs] {name} ({i + 1}/{len(names)}): disagreement at rest, {len(steps)} postures")
            ds, currents = [], []
            for m0, m1 in steps:
                session.command_servos(name, hold, (m0 * RAD_PER_COUNT, m1 * RAD_PER_COUNT))
                session.settle(settings.settle_s)
                s = session.sample([name], settings.samples, settings.sample_interval_s)[name]
                ds.append(s.disagreement_rad)
                if (m0, m1) == (0, 0):
                    currents.append(s.servo_currents_a)
            session.command({name: hold})
            session.settle(settings.settle_s)
            if not currents:
                currents.append(session.sample([name], settings.samples, settings.sample_interval_s)[name].servo_currents_a)
            d_load = []
            if settings.light_load_nm > 0:
                for sign in (1.0, -1.0):
                    rig.report(f"[pairs] {name} ({i + 1}/{len(names)}): under a light load of "
                               f"{sign * settings.light_load_nm:+.2f} N·m")
                    rig.apply_load(name, sign * settings.light_load_nm)
                    session.settle(settings.settle_s)
                    d_load.append(session.sample([name], settings.samples, settings.sample_interval_s)[name].disagreement_rad)
                rig.apply_load(name, 0.0)
                session.settle(settings.settle_s)
            d_rest = float(np.mean(ds))
            d_l = float(np.mean(d_load)) if d_load else d_rest
            reason = ""
            if abs(d_l - d_rest) > settings.max_load_change_counts * RAD_PER_COUNT:
                reason = (f"the disagreement changes under load ({d_rest / RAD_PER_COUNT:+.2f} counts at rest, "
                          f"{d_l / RAD_PER_COUNT:+.2f} under ±{settings.light_load_nm:g} N·m): backlash or a "
                          "slipping horn, not a zero offset; check the mechanics")
            c = currents[0]
            results.append((name, d_rest, d_l, (float(c[0]), float(c[1])), reason))
    except (LimitPassed, DriverError) as e:
        raise session.abort(str(e)) from e

    new_offsets = {}
    for name, d_rest, d_l, _, reason in results:
        o = joints.map.joint(name).zero_offsets_rad
        d = 0.5 * (d_rest + d_l) if not reason else 0.0
        new_offsets[name] = (o[0] + d / 2, o[1] - d / 2)
    new_map = joints.map.with_zero_offsets(new_offsets)
    new_joints = JointBus(joints.bus, new_map, clock=joints.clock)
    new_joints.bring_up()
    check = Session(new_joints, rig, limits, names)
    out: list[PairResult] = []
    try:
        goals = {n: joints.goals_rad()[n] for n in names}
        check.command(goals)
        rig.report(f"[pairs] checking the new offsets on {len(names)} joint(s)")
        check.settle(settings.settle_s)
        after = check.sample(list(names), 4 * settings.samples, settings.sample_interval_s)
    except (LimitPassed, DriverError) as e:
        raise check.abort(str(e)) from e
    for name, d_rest, d_l, c, reason in results:
        a = after[name]
        # one count, plus three standard errors of the check itself when the readings are noisy
        ok = not reason and abs(a.disagreement_rad) <= RAD_PER_COUNT + 3 * a.disagreement_se_rad
        if not reason and not ok:
            reason = (f"after correction the servos still disagree by {a.disagreement_rad / RAD_PER_COUNT:+.2f} counts; "
                      "repeat, or check the mechanics")
        out.append(PairResult(name, d_rest, d_l, c, joints.map.joint(name).zero_offsets_rad, new_offsets[name],
                              a.disagreement_rad, a.servo_currents_a, ok, reason))
        rig.report(f"[pairs] {name}: disagreement {d_rest / RAD_PER_COUNT:+.2f} counts at rest, "
                   f"{d_l / RAD_PER_COUNT:+.2f} under load; currents {c[0]:+.3f}/{c[1]:+.3f} A"
                   f"{' (opposing: the pair fights)' if c[0] * c[1] < 0 else ''} -> after "
                   f"{a.disagreement_rad / RAD_PER_COUNT:+.2f} counts, {a.servo_currents_a[0]:+.3f}/"
                   f"{a.servo_currents_a[1]:+.3f} A" + ("" if ok else f"; REFUSED: {reason}"))
    return out, new_joints


def apply_pair_results(cal: Calibration, results: Sequence[PairResult]) -> dict[str, JointCalibration]:
    """Joint updates for the accepted results (refused joints keep their previous offsets)."""
    return {r.joint: replace(cal.joint(r.joint), zero_offsets_rad=r.offsets_rad) for r in results if r.ok}


def write_homing_offsets(joints: JointBus, rig: Rig, cal_joints: dict[str, JointCalibration], names: Sequence[str],
                         settings: PairSettings) -> tuple[dict[str, JointCalibration], JointBus]:
    """Move each joint's zero offsets into its servos' Homing Offset(20) (EEPROM).

    Per joint: refuse unless both servos' currents are below ``no_load_current_a`` (no load);
    torque off on that joint only, write, read back, torque on again (goal = present position,
    no jump). Returns the joint updates (Homing Offsets recorded, sub-count remainders as offsets)
    and a JointBus using them.
    """
    n = joints.map.monitor.num_retry
    updated: dict[str, JointCalibration] = dict(cal_joints)
    frame = joints.read_telemetry()
    loaded = [f"{k}: currents {frame.joints[k].servos[0].current_a:+.2f}/{frame.joints[k].servos[1].current_a:+.2f} A"
              for k in names if max(abs(s.current_a) for s in frame.joints[k].servos) > settings.no_load_current_a]
    if loaded:
        raise CalibrationAborted(
            f"Homing Offset not written: the joint(s) carry load ({'; '.join(loaded)}, limit "
            f"{settings.no_load_current_a:g} A); support the legs so nothing loads them and retry with --write")
    offsets = {}
    for i, name in enumerate(names):
        j = joints.map.joint(name)
        c = updated[name]
        new_h, rem = [], []
        for k in range(2):
            dh = -round(j.directions[k] * c.zero_offsets_rad[k] / RAD_PER_COUNT)
            h = c.homing_offsets_counts[k] + dh
            if abs(h) > MAX_HOMING_MODE3:
                raise CalibrationAborted(f"{name}: Homing Offset {h} counts of servo id {j.servo_ids[k]} is beyond the "
                                         f"±{MAX_HOMING_MODE3} that position mode honours; re-mount the horn")
            new_h.append(h)
            rem.append(c.zero_offsets_rad[k] + j.directions[k] * dh * RAD_PER_COUNT)
        rig.report(f"[pairs --write] {name} ({i + 1}/{len(names)}): torque off on this joint only, Homing Offset "
                   f"{list(c.homing_offsets_counts)} -> {new_h} counts")
        joints.disable_torque([name])
        try:
            for k, sid in enumerate(j.servo_ids):
                before = joints.bus.read(sid, Reg.PRESENT_POSITION, num_retry=n)
                joints.bus.write(sid, Reg.HOMING_OFFSET, new_h[k], num_retry=n)
                after = joints.bus.read(sid, Reg.PRESENT_POSITION, num_retry=n)
                want = new_h[k] - c.homing_offsets_counts[k]
                if abs((after - before) - want) > 2:
                    raise CalibrationAborted(f"{name}: servo id {sid} moved its reading by {after - before} counts "
                                             f"after Homing Offset changed by {want}; check that nothing moved the leg")
        finally:
            offsets[name] = (rem[0], rem[1])
            updated[name] = replace(c, homing_offsets_counts=(new_h[0], new_h[1]), zero_offsets_rad=(rem[0], rem[1]))
            remap = JointBus(joints.bus, joints.map.with_zero_offsets(offsets), clock=joints.clock)
            remap.bring_up()
            remap.enable_torque([name])
            joints = remap
    return updated, joints
