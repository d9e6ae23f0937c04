"""Physics, firmware protections and fault plans of the emulator, without the pty (manual clock)."""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path

import pytest

from drivers.dynamixel.tables import (
    CURRENT_UNIT_A,
    HW_ERR_OVERHEATING,
    HW_ERR_OVERLOAD,
    PULSES_PER_REV,
    Reg,
)
from drivers.emulator import (
    BusEmulator,
    FaultPlan,
    ServoParams,
    TimedFault,
    emulator_for_robot,
    load_fault_plan,
)
from silvia.errors import ConfigError

RAD_PER_PULSE = 2 * math.pi / PULSES_PER_REV


def single(**kw) -> BusEmulator:
    emu = BusEmulator([ServoParams(1, **kw)], realtime=False)
    emu.servo(1).poke(Reg.TORQUE_ENABLE, 1)
    return emu


def pair(e1: float = 0.0, e2: float = 0.0, **kw) -> BusEmulator:
    emu = BusEmulator([ServoParams(1, direction=1, zero_offset_error_rad=e1, **kw),
                       ServoParams(2, direction=-1, zero_offset_error_rad=e2, **kw)],
                      couplings=[(1, 2)], realtime=False)
    for i in (1, 2):
        emu.servo(i).poke(Reg.TORQUE_ENABLE, 1)
    return emu


def present_current_a(emu: BusEmulator, i: int) -> float:
    return emu.servo(i).read(Reg.PRESENT_CURRENT) * CURRENT_UNIT_A


def test_external_torque_deflects_the_position_spring():
    emu = single(stiffness_nm_per_rad=25.0, torque_constant_nm_per_a=1.6)
    emu.set_external_torque(1, 2.0)
    emu.advance(1.0)
    phi = emu.shaft(1).angle_rad
    assert phi == pytest.approx(2.0 / 25.0, rel=0.01)
    assert emu.servo(1).read(Reg.PRESENT_POSITION) == pytest.approx(2048 + phi / RAD_PER_PULSE, abs=1)
    # The servo resists the load: its current is -load/Kt, to one count (3.36 mA).
    assert present_current_a(emu, 1) == pytest.approx(-2.0 / 1.6, abs=CURRENT_UNIT_A)


def test_stiffness_is_proportional_to_the_p_gain():
    a, b = single(), single()
    b.servo(1).poke(Reg.POSITION_P_GAIN, 1700)
    for e in (a, b):
        e.set_external_torque(1, 1.5)
        e.advance(1.0)
    assert b.shaft(1).angle_rad == pytest.approx(a.shaft(1).angle_rad / 2, rel=0.01)


def test_a_paired_joint_shares_the_load():
    emu = pair()
    emu.set_external_torque("1+2", 3.0)
    emu.advance(1.0)
    k = ServoParams(1).reference_stiffness_nm_per_rad
    kt = ServoParams(1).torque_constant_nm_per_a
    assert emu.shaft(1).angle_rad == pytest.approx(3.0 / (2 * k), rel=0.01)
    # Joint frame (current x direction): both servos push against the load, half each.
    assert present_current_a(emu, 1) == pytest.approx(-1.5 / kt, abs=CURRENT_UNIT_A)
    assert -present_current_a(emu, 2) == pytest.approx(-1.5 / kt, abs=CURRENT_UNIT_A)
    # The mirrored servo reads the same deflection with the opposite sign.
    p1, p2 = (emu.servo(i).read(Reg.PRESENT_POSITION) - 2048 for i in (1, 2))
    assert p1 == -p2 and p1 > 0


def test_mismatched_zero_offsets_make_the_pair_fight_and_heat():
    calm, fight = pair(), pair(e1=0.1)
    for e in (calm, fight):
        for i in (1, 2):
            e.servo(i).poke(Reg.GOAL_POSITION, 2048)   # the same command, as an uncalibrated driver would
        e.advance(120.0)
    k = ServoParams(1).reference_stiffness_nm_per_rad
    kt = ServoParams(1).torque_constant_nm_per_a
    j1, j2 = present_current_a(fight, 1), -present_current_a(fight, 2)   # joint frame
    assert j1 * j2 < 0
    assert abs(j1) == pytest.approx(k * 0.1 / 2 / kt, rel=0.02)
    assert fight.shaft(1).angle_rad == pytest.approx(-0.05, abs=1e-3)
    assert calm.servo(1).current_a == 0
    assert fight.servo(1).temperature_c > calm.servo(1).temperature_c + 1.0


def test_thermal_first_order_rise_and_cooling():
    p = ServoParams(1, thermal_time_constant_s=60.0)
    emu = single(thermal_time_constant_s=60.0)
    emu.set_external_torque(1, 3.0)
    emu.advance(60.0)
    i = 3.0 / p.torque_constant_nm_per_a
    power = i * i * p.winding_resistance_ohm + p.supply_voltage_v * p.standby_current_a
    expected = p.ambient_c + p.thermal_resistance_c_per_w * power * (1 - math.exp(-1.0))
    assert emu.servo(1).temperature_c == pytest.approx(expected, abs=0.2)
    assert emu.servo(1).read(Reg.PRESENT_TEMPERATURE) == round(emu.servo(1).temperature_c)
    emu.set_external_torque(1, 0.0)
    emu.advance(600.0)
    idle = p.ambient_c + p.thermal_resistance_c_per_w * p.supply_voltage_v * p.standby_current_a
    assert emu.servo(1).temperature_c == pytest.approx(idle, abs=0.1)


def test_sustained_stall_trips_overload_and_torque_goes_off():
    emu = single()
    emu.set_external_torque(1, 10.0)   # above the 8.4 N·m stall torque
    emu.advance(1.0)
    s = emu.servo(1)
    assert s.hardware_error == 0 and s.torque_enabled
    assert abs(s.current_a) == pytest.approx(ServoParams(1).stall_current_a, rel=1e-6)
    emu.advance(1.5)
    assert s.hardware_error == HW_ERR_OVERLOAD
    assert not s.torque_enabled and s.current_a == 0
    # Without torque the load back-drives the gearbox.
    before = emu.shaft(1).angle_rad
    emu.advance(0.2)
    assert emu.shaft(1).angle_rad > before


def test_temperature_above_the_limit_trips_overheating():
    emu = single(initial_temperature_c=79.0, thermal_time_constant_s=10.0)
    emu.servo(1).poke(Reg.TEMPERATURE_LIMIT, 80)
    emu.set_external_torque(1, 6.0)
    emu.advance(5.0)
    assert emu.servo(1).hardware_error & HW_ERR_OVERHEATING
    assert not emu.servo(1).torque_enabled


def test_motion_is_rate_limited_and_reaches_the_goal():
    emu = single()
    s = emu.servo(1)
    goal = 2048 + round(1.0 / RAD_PER_PULSE)
    s.poke(Reg.GOAL_POSITION, goal)
    emu.advance(0.1)
    moved = emu.shaft(1).angle_rad
    assert 0 < moved <= ServoParams(1).no_load_speed_rad_s * 0.1 + 1e-9
    # Velocity Limit 210 x 0.229 rpm = 5.04 rad/s is above the 4.71 rad/s no-load speed.
    assert s.read(Reg.PRESENT_VELOCITY) * 0.229 * 2 * math.pi / 60 == pytest.approx(4.712, abs=0.03)
    s.poke(Reg.PROFILE_VELOCITY, 100)   # 22.9 rpm
    emu.advance(0.1)
    assert (emu.shaft(1).angle_rad - moved) == pytest.approx(100 * 0.229 * 2 * math.pi / 60 * 0.1, rel=0.01)
    emu.advance(3.0)
    assert s.read(Reg.PRESENT_POSITION) == pytest.approx(goal, abs=1)
    assert s.read(Reg.MOVING) == 0


def test_reverse_drive_mode_and_homing_offset():
    emu = BusEmulator([ServoParams(1, initial_shaft_angle_rad=0.1)], realtime=False)
    s = emu.servo(1)
    normal = s.read(Reg.PRESENT_POSITION)
    assert normal == 2048 + round(0.1 / RAD_PER_PULSE)
    assert s.write_bytes(Reg.DRIVE_MODE.address, b"\x01") == 0
    assert s.read(Reg.PRESENT_POSITION) == 4096 - normal
    assert s.write_bytes(Reg.HOMING_OFFSET.address, (100).to_bytes(4, "little", signed=True)) == 0
    assert s.read(Reg.PRESENT_POSITION) == 4096 - normal + 100   # offset not reversed
    # Goal = present, then torque on: nothing moves.
    s.poke(Reg.GOAL_POSITION, s.read(Reg.PRESENT_POSITION))
    assert s.write_bytes(Reg.TORQUE_ENABLE.address, b"\x01") == 0
    emu.advance(0.5)
    assert emu.shaft(1).angle_rad == pytest.approx(0.1, abs=RAD_PER_PULSE)
    # A goal 100 counts lower turns a reversed servo the positive way.
    s.poke(Reg.GOAL_POSITION, s.read(Reg.PRESENT_POSITION) - 100)
    emu.advance(0.5)
    assert emu.shaft(1).angle_rad == pytest.approx(0.1 + 100 * RAD_PER_PULSE, abs=RAD_PER_PULSE)


def test_reboot_resets_ram_and_keeps_eeprom():
    emu = single()
    s = emu.servo(1)
    s.poke(Reg.TORQUE_ENABLE, 0)
    assert s.write_bytes(Reg.RETURN_DELAY_TIME.address, b"\x00") == 0
    assert s.write_bytes(168, (132).to_bytes(2, "little")) == 0
    s.trip(HW_ERR_OVERLOAD)
    s.reboot()
    assert s.read(Reg.RETURN_DELAY_TIME) == 0            # EEPROM kept
    assert s.table[168] | (s.table[169] << 8) == 224     # Indirect Address back to its default
    assert s.hardware_error == 0 and not s.torque_enabled
    assert s.read(Reg.GOAL_POSITION) == s.read(Reg.PRESENT_POSITION)


def test_the_realtime_clock_moves_the_shaft_while_started():
    emu = BusEmulator([ServoParams(1)], realtime=True, clock_period_s=0.005)
    s = emu.servo(1)
    with emu:
        with emu._lock:
            s.poke(Reg.GOAL_POSITION, 2048 + 200)
            s.poke(Reg.TORQUE_ENABLE, 1)
        deadline = time.monotonic() + 5.0
        while s.read(Reg.PRESENT_POSITION) < 2048 + 199 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert s.read(Reg.PRESENT_POSITION) >= 2048 + 199
        assert emu.sim_time_s > 0


def test_robot_emulator_builds_paired_shafts_from_the_servo_map():
    emu = emulator_for_robot("silvia", realtime=False, overrides={3: {"zero_offset_error_rad": 0.05}})
    assert emu.servo_ids == list(range(1, 37))
    assert len(emu.shafts) == 18
    sh = emu.shaft("LF_hip_pitch")
    assert [s.params.id for s in sh.servos] == [3, 4]
    assert [s.params.direction for s in sh.servos] == [1, -1]
    assert emu.servo(3).read(Reg.PRESENT_POSITION) == 2048 + round(0.05 / RAD_PER_PULSE)
    assert emu.servo(1).read(Reg.BAUD_RATE) == 5   # 3 Mbps from the map
    with pytest.raises(ValueError, match="not in the servo map"):
        emulator_for_robot("silvia", overrides={99: {"ambient_c": 30.0}})


def test_bad_robot_file_names_the_field(tmp_path):
    original = (Path(__file__).resolve().parents[2] / "silvia" / "robots" / "silvia.yaml").read_text()
    text = original.replace("LF_knee: {servos: [5, 6]", "LF_knee: {servos: [5, 300]")
    assert text != original
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    with pytest.raises(ConfigError, match=r"servos\.joints\.LF_knee\.servos"):
        emulator_for_robot(bad)
    with pytest.raises(ConfigError, match="unknown robot"):
        emulator_for_robot("no-such-robot")


# -- fault plans -------------------------------------------------------------------------------

FAULTS_YAML = """\
schema: silvia-emulator-faults/1
seed: 7
drop_replies: {rate: 0.25, ids: [3, 4]}
corrupt_crc: {rate: 0.01}
silence: [12]
stick_temperature: [{id: 5, celsius: 40}]
overheat: [{id: 7, at_s: 1.0}]
overload: [{id: 8, at_s: 0.5}]
voltage_sag: [{volts: 9.0, at_s: 2.0, ids: [1, 2], duration_s: 1.0}]
"""


def test_fault_plan_from_yaml_applies(tmp_path):
    f = tmp_path / "faults.yaml"
    f.write_text(FAULTS_YAML)
    plan = load_fault_plan(f)
    assert plan.seed == 7 and plan.drop_rate == 0.25 and plan.drop_ids == (3, 4)
    assert plan.overheat == (TimedFault(7, 1.0),)
    emu = emulator_for_robot("silvia", faults=f, realtime=False)
    for i in (7, 8):
        emu.servo(i).poke(Reg.TORQUE_ENABLE, 1)
    assert emu.faults.silenced == {12}
    assert emu.servo(5).read(Reg.PRESENT_TEMPERATURE) == 25
    emu.advance(0.6)
    assert emu.servo(5).read(Reg.PRESENT_TEMPERATURE) == 40
    assert emu.servo(8).hardware_error == HW_ERR_OVERLOAD and emu.servo(7).hardware_error == 0
    emu.advance(0.6)
    assert emu.servo(7).hardware_error == HW_ERR_OVERHEATING
    emu.advance(1.0)
    assert emu.servo(1).read(Reg.PRESENT_INPUT_VOLTAGE) == 90 and emu.servo(3).read(Reg.PRESENT_INPUT_VOLTAGE) == 120
    emu.advance(1.0)
    assert emu.servo(1).read(Reg.PRESENT_INPUT_VOLTAGE) == 120


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("drop_replies: {rate: 1.5}", "drop_replies.rate"),
        ("overheat: [{at_s: 1.0}]", r"overheat\[0\]\.id"),
        ("silence: [7, 400]", r"silence\[1\]"),
        ("voltage_sag: [{volts: 9, duration_s: -1}]", r"voltage_sag\[0\]\.duration_s"),
        ("drop_reply: {rate: 0.1}", "unknown field"),
    ],
)
def test_bad_fault_plan_names_the_field(tmp_path, text, field):
    f = tmp_path / "faults.yaml"
    f.write_text("schema: silvia-emulator-faults/1\n" + text + "\n")
    with pytest.raises(ConfigError, match=field):
        load_fault_plan(f)


def test_fault_plan_needs_its_schema(tmp_path):
    f = tmp_path / "faults.yaml"
    f.write_text("seed: 1\n")
    with pytest.raises(ConfigError, match="schema"):
        load_fault_plan(f)
    with pytest.raises(ValueError, match="drop_rate"):
        FaultPlan(drop_rate=2.0)


def test_servo_params_are_validated():
    with pytest.raises(ValueError, match="direction"):
        ServoParams(1, direction=2)
    with pytest.raises(ValueError, match="stiffness"):
        replace(ServoParams(1), stiffness_nm_per_rad=0.0)
    with pytest.raises(ValueError, match="more than once"):
        BusEmulator([ServoParams(1), ServoParams(1)], realtime=False)
