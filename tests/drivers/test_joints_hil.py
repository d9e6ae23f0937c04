"""The joint layer against the emulator: bring-up, paired commands, SI telemetry, torque enable."""

from __future__ import annotations

import math
import re

import pytest

from drivers.dynamixel.tables import INDIRECT_ADDRESS_1, Reg
from drivers.errors import BringUpError, DriverError, PairFightError
from drivers.joints import TELEMETRY_ITEMS, JointBus, indirect_address_bytes

RAD_PER_PULSE = 2 * math.pi / 4096


def test_bring_up_of_all_36_servos_enforces_the_servo_map(sdk_bus, emu, servo_map) -> None:
    j = JointBus(sdk_bus, servo_map)
    report = j.bring_up()
    assert len(report.servos) == 36 and not report.warnings
    assert all(s.model_number == 321 and s.firmware_version >= 39 for s in report.servos)
    ind = indirect_address_bytes()
    for sid in range(1, 37):
        s = emu.servo(sid)
        assert s.read(Reg.RETURN_DELAY_TIME) == 0            # factory 250
        assert s.read(Reg.TEMPERATURE_LIMIT) == 75           # factory 80
        assert s.read(Reg.OPERATING_MODE) == 3 and s.read(Reg.DRIVE_MODE) == 0
        assert s.read(Reg.POSITION_P_GAIN) == 850 and s.read(Reg.STATUS_RETURN_LEVEL) == 2
        assert bytes(s.table[INDIRECT_ADDRESS_1:INDIRECT_ADDRESS_1 + len(ind)]) == ind
        assert s.read(Reg.GOAL_POSITION) == s.read(Reg.PRESENT_POSITION)
        assert not s.torque_enabled                              # bring-up never enables torque
    assert any("RETURN_DELAY_TIME 250 -> 0" in c for c in report.changed)
    assert Reg.HARDWARE_ERROR_STATUS in TELEMETRY_ITEMS
    # a second bring-up finds nothing to change
    assert JointBus(sdk_bus, servo_map).bring_up().changed == ()


def test_missing_and_wrong_servos_are_all_named_in_one_error(sdk_bus, emu, servo_map) -> None:
    emu.faults.silence(7)
    emu.servo(20).poke(Reg.MODEL_NUMBER, 1020)
    emu.servo(33).poke(Reg.FIRMWARE_VERSION, 38)
    with pytest.raises(BringUpError) as info:
        JointBus(sdk_bus, servo_map).bring_up()
    msg = str(info.value)
    assert "bring-up refused: 3 of 36 servos missing or wrong" in msg
    assert "id 7 (LM_hip_yaw, servo 1 of 2): no reply to ping after 6 tries" in msg
    assert "id 20 (RF_hip_yaw, servo 2 of 2): model 1020 found, expected 321" in msg
    assert "id 33 (RR_hip_pitch, servo 1 of 2): firmware 38 found, expected >= 39" in msg
    assert "check the cable / power" in msg and "silvia scan" in msg
    assert info.value.servo_ids == [7, 20, 33]


def test_command_before_bring_up_is_refused(sdk_bus, servo_map) -> None:
    with pytest.raises(DriverError, match="call bring_up"):
        JointBus(sdk_bus, servo_map).command({"LF_knee": 0.1})


def test_first_goal_after_torque_enable_equals_present_position(make_emulator, servo_map) -> None:
    from drivers.dynamixel.sdk_bus import DynamixelSdkBus

    emu = make_emulator(overrides={5: {"initial_shaft_angle_rad": 0.4}, 6: {"initial_shaft_angle_rad": 0.4}})
    with DynamixelSdkBus(emu.port) as bus:
        j = JointBus(bus, servo_map)
        report = j.bring_up()
        assert report.positions_rad["LF_knee"] == pytest.approx(0.4, abs=RAD_PER_PULSE)
        j.enable_torque()
        for sid in (5, 6):
            s = emu.servo(sid)
            assert s.torque_enabled and s.read(Reg.GOAL_POSITION) == s.read(Reg.PRESENT_POSITION)
        emu.advance(1.0)
        assert emu.shaft("LF_knee").angle_rad == pytest.approx(0.4, abs=2 * RAD_PER_PULSE)   # no jump
        assert j.goals_rad()["LF_knee"] == pytest.approx(0.4, abs=RAD_PER_PULSE)


def test_one_joint_command_lands_on_both_servos_with_signs_in_one_packet(joints, sdk_bus, emu) -> None:
    joints.enable_torque()
    before = emu.stats.requests
    joints.command({"LF_knee": 0.5, "RR_hip_yaw": -0.25})
    sdk_bus.ping(1)
    assert emu.stats.requests - before == 2                     # the sync write + the ping
    d = round(0.5 / RAD_PER_PULSE)
    assert emu.servo(5).read(Reg.GOAL_POSITION) == 2048 + d     # direction +1
    assert emu.servo(6).read(Reg.GOAL_POSITION) == 2048 - d     # mirrored servo
    assert emu.servo(31).read(Reg.GOAL_POSITION) == 2048 - round(0.25 / RAD_PER_PULSE)
    assert emu.servo(32).read(Reg.GOAL_POSITION) == 2048 + round(0.25 / RAD_PER_PULSE)
    assert emu.servo(3).read(Reg.GOAL_POSITION) == 2048          # other joints untouched
    emu.advance(1.0)
    t = joints.read_telemetry()["LF_knee"]
    assert t.position_rad == pytest.approx(0.5, abs=2 * RAD_PER_PULSE)
    assert t.servo_positions_rad[0] == pytest.approx(t.servo_positions_rad[1], abs=RAD_PER_PULSE)
    assert emu.shaft("LF_knee").angle_rad == pytest.approx(0.5, abs=2 * RAD_PER_PULSE)


def test_bad_commands_are_refused_naming_the_joint(joints) -> None:
    with pytest.raises(ValueError, match=re.escape("unknown joint 'LF_ankle'")):
        joints.command({"LF_ankle": 0.1})
    with pytest.raises(ValueError, match=re.escape("goal +3.5000 rad of LF_knee needs raw position 4330 on servo id 5")):
        joints.command({"LF_knee": 3.5})
    with pytest.raises(ValueError, match="finite"):
        joints.command({"LF_knee": math.nan})


@pytest.mark.parametrize("external_nm", [3.0, -3.0])
def test_joint_torque_from_current_has_the_right_sign_and_magnitude(joints, emu, external_nm: float) -> None:
    """A load pushing the joint towards +q deflects it towards +q and is resisted by a negative torque."""
    joints.enable_torque()
    emu.set_external_torque("LM_knee", external_nm)
    emu.advance(1.0)
    t = joints.read_telemetry()["LM_knee"]
    assert t.torque_nm == pytest.approx(-external_nm, abs=0.02)           # sum of both servos, N·m
    assert t.servos[0].torque_nm == pytest.approx(-external_nm / 2, abs=0.01)
    assert t.servos[0].current_a == pytest.approx(-external_nm / 2 / 1.615, abs=0.01)   # A, joint frame
    assert math.copysign(1, t.position_rad) == math.copysign(1, external_nm)   # deflected with the load
    k = emu.servo(11).params.reference_stiffness_nm_per_rad        # 41.1 N·m/rad per servo at P = 850
    assert abs(t.position_rad) == pytest.approx(abs(external_nm) / (2 * k), abs=3 * RAD_PER_PULSE)
    assert not t.fighting and not t.pair_mismatch and t.healthy
    assert t.voltage_v == pytest.approx(12.0) and t.temperature_c >= 25.0
    other = joints.read_telemetry()["LF_knee"]
    assert other.torque_nm == 0.0 and other.position_rad == 0.0


def test_pair_that_disagrees_is_refused_torque(make_emulator, servo_map) -> None:
    """A servo mounted a few teeth off (hidden offset error) makes the pair disagree: no torque."""
    from drivers.dynamixel.sdk_bus import DynamixelSdkBus

    emu = make_emulator(overrides={11: {"zero_offset_error_rad": 0.1}})
    with DynamixelSdkBus(emu.port) as bus:
        j = JointBus(bus, servo_map)
        report = j.bring_up()
        assert any("LM_knee" in w and "disagree by +0.09" in w for w in report.warnings)
        with pytest.raises(PairFightError, match="LM_knee.*disagree") as info:
            j.enable_torque()
        assert info.value.servo_ids == (11, 12)
        assert not emu.servo(11).torque_enabled and not emu.servo(12).torque_enabled
        j.enable_torque(["LF_knee"])                       # healthy joints still can
        assert emu.servo(5).torque_enabled


def test_paired_servos_fighting_are_detected(joints, emu) -> None:
    """After torque is on, one servo slips a gear tooth: the two push against each other."""
    from dataclasses import replace

    joints.enable_torque()
    s = emu.servo(17)
    s.params = replace(s.params, zero_offset_error_rad=0.15)
    emu.advance(1.0)
    frame = joints.read_telemetry()
    t = frame["LR_knee"]
    a, b = (x.current_a for x in t.servos)
    assert a * b < 0 and min(abs(a), abs(b)) > 1.0             # opposite signs in the joint frame
    assert t.fighting and t.pair_mismatch and not t.healthy
    assert abs(t.torque_nm) < 0.05                              # the fight cancels out at the joint
    with pytest.raises(PairFightError, match=re.escape("LR_knee (ids 17/18): servos fighting")):
        frame.raise_for_faults()


def test_telemetry_is_one_sync_read_per_cycle(joints, emu) -> None:
    before = emu.stats.requests
    frame = joints.read_telemetry()
    assert emu.stats.requests - before == 1
    assert len(frame.joints) == 18 and not frame.problems()


def test_real_hardware_bring_up_and_telemetry(servo_map) -> None:
    """The same path on a real bus: SILVIA_HIL_PORT=/dev/ttyUSB0 (robot safely supported; torque untouched)."""
    import os

    from drivers.dynamixel.sdk_bus import DynamixelSdkBus

    port = os.environ.get("SILVIA_HIL_PORT")
    if not port:
        pytest.skip("set SILVIA_HIL_PORT to the U2D2's port to run against real servos")
    with DynamixelSdkBus(port, servo_map.bus.baud_rate) as bus:
        j = JointBus(bus, servo_map)
        report = j.bring_up()
        assert len(report.servos) == len(servo_map.servo_ids)
        frame = j.read_telemetry()
        assert not frame.failed
        assert all(8.0 < t.voltage_v < 16.5 and 0.0 < t.temperature_c < 90.0 for t in frame.joints.values())


def test_status_return_level_1_makes_writes_unacknowledged_but_checked(sdk_bus, emu, servo_map) -> None:
    """With SRL 1 the servos answer only reads: writes go out without waiting ~34 ms for a reply."""
    from dataclasses import replace

    srl1 = replace(servo_map, bus=replace(servo_map.bus, status_return_level=1))
    j = JointBus(sdk_bus, srl1)
    j.bring_up()
    assert emu.servo(5).read(Reg.STATUS_RETURN_LEVEL) == 1 and sdk_bus.status_return_level == 1
    j.enable_torque(["LF_knee"])                          # read-backs confirm what was not acknowledged
    assert emu.servo(5).torque_enabled and emu.servo(6).torque_enabled
    assert sdk_bus.error_count(5) == 0


def test_bring_up_recovers_servos_left_at_status_return_level_0(sdk_bus, emu, servo_map) -> None:
    """An earlier session may have left servos answering pings only; bring-up must still work."""
    for sid in (3, 4, 30):
        emu.servo(sid).poke(Reg.STATUS_RETURN_LEVEL, 0)
    report = JointBus(sdk_bus, servo_map).bring_up()
    assert len(report.servos) == 36
    assert all(emu.servo(i).read(Reg.STATUS_RETURN_LEVEL) == 2 for i in (3, 4, 30))
    assert emu.servo(3).read(Reg.RETURN_DELAY_TIME) == 0
