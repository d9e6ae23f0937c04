"""Injected faults, each detected and reported by the joint layer (dynamixel-sdk against the emulator)."""

from __future__ import annotations

import re
from dataclasses import replace

import pytest

from drivers.dynamixel.sdk_bus import DynamixelSdkBus
from drivers.dynamixel.tables import HW_ERR_INPUT_VOLTAGE, HW_ERR_OVERHEATING, HW_ERR_OVERLOAD, Reg
from drivers.errors import BringUpError, ServoFaultError, ServoLostError
from drivers.joints import JointBus


def test_dropped_replies_are_recovered_by_retries(joints, sdk_bus, emu) -> None:
    emu.faults.drop_next(5, 2)            # its first retry is lost too
    frame = joints.read_telemetry()
    assert not frame.failed and not frame.problems()
    assert all(t.servos[0].fresh and t.servos[1].fresh for t in frame.joints.values())
    assert sdk_bus.error_count(5) == 2 and sdk_bus.error_count(6) == 0


def test_random_reply_loss_never_yields_a_partial_frame(joints, sdk_bus, emu) -> None:
    emu.faults.drop_replies(0.02)
    for _ in range(10):
        frame = joints.read_telemetry()
        assert not frame.failed and all(t.healthy for t in frame.joints.values())
    # a lost reply cuts the sync read short; replies after it are discarded unread (and re-read),
    # so a drop among the discarded ones is never seen by the client
    assert 0 < sum(s.timeouts for s in sdk_bus.comm_stats().values()) <= emu.faults.dropped


def test_silent_servo_is_stale_then_lost_after_the_window(sdk_bus, emu, servo_map, fake_clock) -> None:
    fast = replace(servo_map, monitor=replace(servo_map.monitor, num_retry=0, loss_window_s=0.25))
    clock = fake_clock
    j = JointBus(sdk_bus, fast, clock=clock)
    j.bring_up()
    emu.faults.silence(11)
    clock.t = 10.1
    frame = j.read_telemetry()
    t = frame["LM_knee"]
    assert 11 in frame.failed and t.stale and not t.lost
    assert t.servos[0].age_s == pytest.approx(0.1) and not t.servos[0].fresh and t.servos[1].fresh
    assert not frame["LR_hip_yaw"].stale                      # servos after the silent one were re-read
    clock.t = 10.4
    frame = j.read_telemetry()
    assert frame["LM_knee"].lost and not frame["LF_knee"].lost
    with pytest.raises(ServoLostError, match=re.escape("LM_knee (ids 11/12): LOST, servo(s) [11] silent for 0.400 s")) as info:
        frame.raise_for_faults()
    assert (info.value.servo_id, info.value.joint) == (11, "LM_knee")
    emu.faults.unsilence(11)
    clock.t = 10.5
    assert not j.read_telemetry()["LM_knee"].lost             # back as soon as it answers


def test_overheat_is_a_servo_fault_with_the_bits(joints, emu) -> None:
    joints.enable_torque()
    emu.faults.overheat(23)
    emu.advance(0.05)
    frame = joints.read_telemetry()
    t = frame["RF_knee"]
    assert t.hardware_error & HW_ERR_OVERHEATING and t.temperature_c >= 80
    with pytest.raises(ServoFaultError, match=re.escape("RF_knee (id 23): hardware error overheating")) as info:
        frame.raise_for_faults()
    assert (info.value.servo_id, info.value.joint) == (23, "RF_knee")
    assert info.value.error_bits & HW_ERR_OVERHEATING
    assert not emu.servo(23).torque_enabled                   # the firmware switched it off, not us
    with pytest.raises(ServoFaultError):
        joints.enable_torque(["RF_knee"])


def test_overload_then_explicit_reboot_recovers_the_joint(joints, emu) -> None:
    joints.enable_torque()
    emu.faults.overload(8)
    emu.advance(0.05)
    t = joints.read_telemetry()["LM_hip_yaw"]
    assert t.hardware_error == HW_ERR_OVERLOAD and t.servos[1].hardware_error == HW_ERR_OVERLOAD
    joints.reboot_joint("LM_hip_yaw")
    t = joints.read_telemetry()["LM_hip_yaw"]                 # indirect block re-applied after the reboot
    assert t.hardware_error == 0 and t.healthy
    joints.enable_torque(["LM_hip_yaw"])
    assert emu.servo(7).torque_enabled and emu.servo(8).torque_enabled


def test_voltage_sag_is_visible_and_the_low_voltage_bit_reported(joints, emu) -> None:
    joints.enable_torque()
    emu.faults.voltage_sag(10.4)
    emu.advance(0.05)
    frame = joints.read_telemetry()
    assert all(t.voltage_v == pytest.approx(10.4) for t in frame.joints.values())
    assert not frame.problems()
    emu.faults.voltage_sag(9.0, ids=[1, 2])                   # below Min Voltage Limit 9.5 V
    emu.advance(0.05)
    t = joints.read_telemetry()["LF_hip_yaw"]
    assert t.voltage_v == pytest.approx(9.0) and t.hardware_error & HW_ERR_INPUT_VOLTAGE
    assert emu.servo(1).torque_enabled                        # not in the Shutdown mask: still holding


def test_stuck_temperature_sensor_is_flagged(make_emulator, servo_map) -> None:
    fast_heat = {"thermal_time_constant_s": 1.0}
    emu = make_emulator(overrides={5: fast_heat, 6: fast_heat})
    with DynamixelSdkBus(emu.port) as bus:
        j = JointBus(bus, servo_map)
        j.bring_up()
        j.enable_torque()
        emu.faults.stick_temperature(5, 25.0)
        emu.set_external_torque("LF_knee", 4.0)               # ~1.2 A per servo: it warms up
        emu.advance(5.0)
        t = j.read_telemetry()["LF_knee"]
        assert t.servos[0].temperature_c == 25.0 and t.servos[1].temperature_c > 40.0
        assert t.temperature_c == t.servos[1].temperature_c    # the hotter one
        assert t.temperature_suspect
        assert any("stuck sensor" in p for p in j.read_telemetry().problems())


def test_bring_up_with_torque_on_refuses_eeprom_changes_and_keeps_holding(sdk_bus, emu, servo_map) -> None:
    s = emu.servo(13)
    s.poke(Reg.TORQUE_ENABLE, 1)
    s.poke(Reg.GOAL_POSITION, 2100)                             # holding a load off its present position
    with pytest.raises(BringUpError, match=re.escape("id 13 (LR_hip_yaw): RETURN_DELAY_TIME is 250, expected 0, "
                                                     "and the servo holds torque")):
        JointBus(sdk_bus, servo_map).bring_up()
    assert s.torque_enabled and s.read(Reg.RETURN_DELAY_TIME) == 250 and s.read(Reg.GOAL_POSITION) == 2100


def test_bring_up_keeps_the_goal_of_a_servo_already_holding(sdk_bus, emu, servo_map) -> None:
    JointBus(sdk_bus, servo_map).bring_up()                     # EEPROM now right
    s = emu.servo(13)
    s.poke(Reg.TORQUE_ENABLE, 1)
    s.poke(Reg.GOAL_POSITION, 2100)
    j = JointBus(sdk_bus, servo_map)
    j.bring_up()
    assert s.read(Reg.GOAL_POSITION) == 2100 and s.torque_enabled   # no sag, no limp


def test_closing_the_bus_never_turns_torque_off(emu, servo_map) -> None:
    with DynamixelSdkBus(emu.port) as bus:
        j = JointBus(bus, servo_map)
        j.bring_up()
        j.enable_torque()
    assert all(emu.servo(i).torque_enabled for i in range(1, 37))
    with DynamixelSdkBus(emu.port) as bus:
        j = JointBus(bus, servo_map)
        j.bring_up()
        j.disable_torque(["LF_knee"])                           # only an explicit call does
    assert not emu.servo(5).torque_enabled and emu.servo(7).torque_enabled
