"""The routines on the emulator recover hidden per-servo truths (some far off nominal).

Bounds (issue 9): stiffness k within 5 %, pair offsets within one encoder count, torque
constants within 5 %; with measurement noise (2 % on every current reading, 1 encoder count of
position noise) within twice those bounds. A toe that slips is refused, not fitted.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from calibration.errors import CalibrationAborted, CalibrationError
from calibration.measure import RAD_PER_COUNT
from calibration.pairs import apply_pair_results, measure_pairs, write_homing_offsets
from calibration.rig import EmulatorRig
from calibration.settings import load_settings
from calibration.stiffness import apply_stiffness_results, measure_stiffness
from calibration.torque_constant import apply_torque_constant_results, measure_torque_constants
from drivers.dynamixel.tables import Reg
from drivers.emulator import ServoParams
from silvia.calibration_data import nominal_calibration
from silvia.commands.calibrate_cmd import emulated_free, emulated_stand


SETTINGS = load_settings()


@pytest.fixture(autouse=True)
def _tools(tools):
    global Collect, joint_bus
    Collect, joint_bus = tools
NOISE = {"position_noise_counts": 1.0, "current_noise_fraction": 0.02, "noise_seed": 3}

# Hidden truths. Joint LF_knee = servos 5/6, LF_hip_pitch 3/4, LF_hip_yaw 1/2, RM_* 25..30.
STIFF = {1: 20.0, 2: 62.0,      # LF_hip_yaw: one soft, one stiff servo (82 N·m/rad nominal pair -> 82)
         3: 25.0, 4: 25.0,      # LF_hip_pitch: both 40 % soft (pair 50 against 82 nominal)
         5: 61.0, 6: 58.0,      # LF_knee: 45 % stiff (pair 119)
         29: 35.0}              # RM_knee: one servo 15 % soft
KT = {1: 1.20, 2: 1.95, 3: 1.40, 5: 2.10, 6: 1.615, 29: 1.30, 30: 1.75}
ZERO = {1: 0.012, 2: -0.017,    # LF_hip_yaw: -3.3 counts apart
        5: 0.030, 6: 0.0,       # LF_knee: 19.6 counts
        11: -0.0071, 12: 0.0213,  # LM_knee: 9.3 counts the other way round
        29: 0.0, 30: -0.041}    # RM_knee: 26.7 counts (the driver refuses torque beyond 0.05 rad)


def _overrides(*tables: dict[int, float], keys: tuple[str, ...]) -> dict[int, dict[str, float]]:
    out: dict[int, dict[str, float]] = {}
    for table, key in zip(tables, keys):
        for sid, v in table.items():
            out.setdefault(sid, {})[key] = v
    return out


def _true_pair_k(emu, servo_ids):
    return sum(emu.servo(s).stiffness() for s in servo_ids)


def _calibrate_kt(robot, overrides, names, noise=None):
    """Run the torque-constant routine on a free emulator; the calibration it produces."""
    defaults = ServoParams(id=1, **noise) if noise else None
    emu = emulated_free(robot, overrides=overrides, defaults=defaults)
    base = nominal_calibration(robot)
    with joint_bus(emu, robot) as j:
        res = measure_torque_constants(j, EmulatorRig(emu, Collect()), names, SETTINGS.torque_constant, SETTINGS.monitor)
    assert all(r.ok for r in res), [r.reason for r in res]
    return base.with_joints(apply_torque_constant_results(base, res), routine="torque-constant"), res


@pytest.mark.parametrize("noise, tol", [(None, 0.05), (NOISE, 0.10)], ids=["exact", "noisy"])
def test_torque_constant_per_servo(robot, noise, tol):
    names = ["LF_hip_yaw", "LF_knee", "RM_knee"]
    _, res = _calibrate_kt(robot, _overrides(KT, keys=("torque_constant_nm_per_a",)), names, noise)
    smap_ids = {"LF_hip_yaw": (1, 2), "LF_knee": (5, 6), "RM_knee": (29, 30)}
    for r in res:
        for k, sid in enumerate(smap_ids[r.joint]):
            assert r.torque_constants_nm_per_a[k] == pytest.approx(KT.get(sid, 1.615), rel=tol), (r.joint, sid)


@pytest.mark.parametrize("noise, tol", [(None, 0.05), (NOISE, 0.10)], ids=["exact", "noisy"])
def test_stiffness_after_torque_constants(robot, noise, tol):
    """The operator's order: torque constants first (free legs), then k with the toes blocked."""
    names = ["LF_hip_yaw", "LF_hip_pitch", "LF_knee", "RM_knee"]
    hidden = _overrides(STIFF, KT, keys=("stiffness_nm_per_rad", "torque_constant_nm_per_a"))
    cal, _ = _calibrate_kt(robot, hidden, names, noise)
    defaults = ServoParams(id=1, **noise) if noise else None
    er = emulated_stand(robot, overrides=hidden, defaults=defaults)
    out = Collect()
    with joint_bus(er.emulator, robot, cal, torque_joints=[j.name for leg in robot.legs if leg.name in ("LF", "RM")
                                                          for j in leg.joints]) as j:
        res = measure_stiffness(j, EmulatorRig(er.emulator, out), robot, names, SETTINGS.stiffness, SETTINGS.monitor)
        truth = {n: _true_pair_k(er.emulator, j.map.joint(n).servo_ids) for n in names}
        assert er.body.fall is None
    for r in res:
        assert r.ok, (r.joint, r.reason)
        assert r.k_nm_per_rad == pytest.approx(truth[r.joint], rel=tol), r.joint
    # far off nominal really was far off: the routine did not just return the nominal 82 N·m/rad
    assert truth["LF_hip_pitch"] < 0.65 * truth["LF_hip_yaw"] and truth["LF_knee"] > 1.4 * 82.0
    upd = apply_stiffness_results(cal, res)
    assert upd["LF_knee"].stiffness.k_nm_per_rad == pytest.approx(truth["LF_knee"], rel=tol)
    assert any("LF_knee (joint 3/4): step 9/17" in line for line in out.lines)       # progress: which joint, how far


@pytest.mark.parametrize("joints", [["RR_knee"], ["RR_hip_yaw", "RR_knee"]], ids=["knee", "yaw-then-knee"])
def test_a_toe_that_slips_is_refused_not_fitted(robot, joints):
    er = emulated_stand(robot, mu={"RR": 0.15})
    with joint_bus(er.emulator, robot, torque_joints=["RR_hip_yaw", "RR_hip_pitch", "RR_knee"]) as j:
        res = measure_stiffness(j, EmulatorRig(er.emulator, Collect()), robot, joints,
                                SETTINGS.stiffness, SETTINGS.monitor)
    assert [r.joint for r in res] == joints and not any(r.ok for r in res)
    first = res[0].reason
    assert "slipped" in first or "not linear" in first or "not blocked" in first, first
    for r in res[1:]:
        assert r.reason.startswith("not measured: the toe of leg RR moved during the RR_hip_yaw sweep"), r.reason
    assert apply_stiffness_results(nominal_calibration(robot), res) == {}


@pytest.mark.parametrize("noise, tol_counts", [(None, 1.0), (NOISE, 2.0)], ids=["exact", "noisy"])
def test_pair_offsets_within_an_encoder_count(robot, noise, tol_counts):
    names = ["LF_hip_yaw", "LF_knee", "LM_knee", "RM_knee", "RR_hip_yaw"]
    hidden = _overrides(ZERO, STIFF, keys=("zero_offset_error_rad", "stiffness_nm_per_rad"))
    defaults = ServoParams(id=1, **noise) if noise else None
    emu = emulated_free(robot, overrides=hidden, defaults=defaults)
    out = Collect()
    with joint_bus(emu, robot) as j:
        res, j2 = measure_pairs(j, EmulatorRig(emu, out), names, SETTINGS.pairs, SETTINGS.monitor)
        fights_after = {r.joint: r.fight_currents_after_a for r in res}
    by = {r.joint: r for r in res}
    for name in names:
        ids = j.map.joint(name).servo_ids
        dirs = j.map.joint(name).directions
        truth = dirs[0] * ZERO.get(ids[0], 0.0) - dirs[1] * ZERO.get(ids[1], 0.0)
        r = by[name]
        assert r.ok, r.reason
        got = r.offsets_rad[0] - r.offsets_rad[1]
        assert abs(got - truth) / RAD_PER_COUNT <= tol_counts, (name, got / RAD_PER_COUNT, truth / RAD_PER_COUNT)
    # the misaligned pairs fought (opposing currents) before, and no longer after
    assert by["RM_knee"].opposing and abs(by["RM_knee"].fight_currents_a[0]) > 0.3
    assert abs(fights_after["RM_knee"][0]) < 0.25 * abs(by["RM_knee"].fight_currents_a[0])
    assert not by["RR_hip_yaw"].opposing or abs(by["RR_hip_yaw"].fight_currents_a[0]) < 0.02


def test_homing_offset_written_only_without_load(robot):
    names = ["LF_knee", "RM_knee"]
    emu = emulated_free(robot, overrides=_overrides(ZERO, keys=("zero_offset_error_rad",)))
    rig = EmulatorRig(emu, Collect())
    base = nominal_calibration(robot)
    with joint_bus(emu, robot) as j:
        res, j2 = measure_pairs(j, rig, names, SETTINGS.pairs, SETTINGS.monitor)
        upd = apply_pair_results(base, res)
        emu.set_external_torque("LF_knee", 2.0)          # someone leans on the leg
        j2.read_telemetry()
        emu.advance(0.5)
        with pytest.raises(CalibrationAborted, match="carry load"):
            write_homing_offsets(j2, rig, upd, names, SETTINGS.pairs)
        assert all(emu.servo(s).read(Reg.HOMING_OFFSET) == 0 for s in (9, 10, 11, 12, 29, 30))
        emu.set_external_torque("LF_knee", 0.0)
        j2.read_telemetry()
        emu.advance(0.5)
        written, j3 = write_homing_offsets(j2, rig, upd, names, SETTINGS.pairs)
        for n in names:
            h = written[n].homing_offsets_counts
            ids = j3.map.joint(n).servo_ids
            assert [emu.servo(s).read(Reg.HOMING_OFFSET) for s in ids] == list(h)
            assert max(abs(x) for x in written[n].zero_offsets_rad) <= RAD_PER_COUNT   # the rest is sub-count
        assert written["RM_knee"].homing_offsets_counts[1] != 0
        # torque is back on, the pairs agree and do not fight with the new Homing Offsets
        j3.read_telemetry()
        emu.advance(0.5)
        frame = j3.read_telemetry()
        for n in names:
            assert all(emu.servo(s).torque_enabled for s in j3.map.joint(n).servo_ids)
            assert abs(frame.joints[n].disagreement_rad) <= 1.5 * RAD_PER_COUNT
            assert max(abs(s.current_a) for s in frame.joints[n].servos) < 0.1


def test_limit_passed_aborts_holding_then_back_to_start(robot):
    er = emulated_stand(robot)
    er.emulator.faults.heat(6, 100.0, at_s=0.0)             # LF_knee's second servo heats up fast
    limits = replace(SETTINGS.monitor, temperature_limit_c=40.0)
    with joint_bus(er.emulator, robot, torque_joints=["LF_hip_yaw", "LF_hip_pitch", "LF_knee"]) as j:
        start = j.goals_rad()
        with pytest.raises(CalibrationAborted, match=r"LF_knee: temperature \d+ °C passed the limit 40 °C.*torque on"):
            measure_stiffness(j, EmulatorRig(er.emulator, Collect()), robot, ["LF_knee"], SETTINGS.stiffness, limits)
        now = j.goals_rad()
        for n in ("LF_hip_yaw", "LF_hip_pitch", "LF_knee"):
            assert now[n] == pytest.approx(start[n], abs=2 * RAD_PER_COUNT)
            assert all(er.emulator.servo(s).torque_enabled for s in j.map.joint(n).servo_ids)


def test_a_preload_the_limits_cannot_carry_is_refused_before_moving(robot):
    er = emulated_stand(robot)
    limits = replace(SETTINGS.monitor, torque_limit_nm=3.0)
    with joint_bus(er.emulator, robot, torque_joints=["LF_hip_yaw", "LF_hip_pitch", "LF_knee"]) as j:
        start = j.goals_rad()
        with pytest.raises(CalibrationError, match="lower stiffness.preload_n"):
            measure_stiffness(j, EmulatorRig(er.emulator, Collect()), robot, ["LF_knee"], SETTINGS.stiffness, limits)
        assert j.goals_rad() == start


def test_a_pair_too_far_apart_for_torque_gets_provisional_offsets_first(robot):
    """A freshly assembled pair 59 counts apart: the joint layer refuses torque (> 0.05 rad), so the
    disagreement is first read with torque off, then measured properly with torque on."""
    from calibration.pairs import provisional_offsets
    from drivers.dynamixel.sdk_bus import DynamixelSdkBus
    from drivers.errors import PairFightError
    from drivers.joints import JointBus
    from drivers.servo_map import load_servo_map

    emu = emulated_free(robot, overrides={17: {"zero_offset_error_rad": 0.05}, 18: {"zero_offset_error_rad": 0.04}})
    port = emu.start()
    try:
        with DynamixelSdkBus(port, load_servo_map(robot.source).bus.baud_rate, num_retry=1,
                             latency_ms=emu.reply_latency_ms) as bus:
            j = JointBus(bus, load_servo_map(robot.source))
            j.bring_up()
            with pytest.raises(PairFightError):
                j.enable_torque(["LR_knee"])
            j2, found = provisional_offsets(j, ["LR_knee"])
            assert abs(found["LR_knee"]) > 0.05
            j2.enable_torque(["LR_knee"])
            res, _ = measure_pairs(j2, EmulatorRig(emu, Collect()), ["LR_knee"], SETTINGS.pairs, SETTINGS.monitor)
    finally:
        emu.stop()
    r = res[0]
    assert r.ok, r.reason
    assert abs((r.offsets_rad[0] - r.offsets_rad[1]) - 0.09) / RAD_PER_COUNT <= 1.0
