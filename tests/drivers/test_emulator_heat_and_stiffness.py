"""The gradual heating fault (so a monitor can act before the firmware shuts down) and the
emulator's default stiffness, derived from the P gain like the executor's nominal one."""

from __future__ import annotations

import math

import pytest

from drivers.dynamixel.tables import HW_ERR_OVERHEATING, Reg
from drivers.emulator import BusEmulator, Heating, ServoParams, emulator_for_robot, load_fault_plan, p_gain_stiffness
from silvia.errors import ConfigError


def test_default_stiffness_follows_the_p_gain_derivation():
    p = ServoParams(1)
    nominal = 8.4 * (850 / 128) / 885 * 4096 / (2 * math.pi)
    assert p.stiffness_nm_per_rad is None
    assert p.reference_stiffness_nm_per_rad == pytest.approx(nominal) == pytest.approx(41.09, abs=0.01)
    assert ServoParams(1, stall_torque_nm=10.0).reference_stiffness_nm_per_rad == pytest.approx(nominal * 10 / 8.4)
    assert p_gain_stiffness(8.4, 425) == pytest.approx(nominal / 2)
    # hidden truth may differ from the nominal (what calibration must find)
    off = ServoParams(1, stiffness_nm_per_rad=0.8 * nominal)
    emu = BusEmulator([off], realtime=False)
    assert emu.servo(1).stiffness() == pytest.approx(0.8 * nominal)
    emu.servo(1).poke(Reg.POSITION_P_GAIN, 425)
    assert emu.servo(1).stiffness() == pytest.approx(0.4 * nominal)


def test_heat_fault_raises_the_temperature_gradually_then_the_firmware_trips(tmp_path):
    f = tmp_path / "faults.yaml"
    f.write_text("schema: silvia-emulator-faults/1\nheat: [{id: 5, at_s: 10.0, watts: 20.0}]\n")
    plan = load_fault_plan(f)
    assert plan.heat == (Heating(5, 20.0, 10.0),)
    emu = emulator_for_robot("silvia", faults=plan, realtime=False)
    s = emu.servo(5)
    s.poke(Reg.TORQUE_ENABLE, 1)
    limit = s.read(Reg.TEMPERATURE_LIMIT)
    emu.advance(9.9)
    assert s.extra_heat_w == 0.0
    emu.advance(0.2)
    idle = s.temperature_c
    assert idle < 26.0 and s.extra_heat_w == 20.0
    p = s.params
    t_ss = p.ambient_c + p.thermal_resistance_c_per_w * (p.supply_voltage_v * p.standby_current_a + 20.0)
    emu.advance(60.0)
    expected = t_ss + (idle - t_ss) * math.exp(-60.0 / p.thermal_time_constant_s)
    assert s.temperature_c == pytest.approx(expected, abs=0.05)      # first order, exact over the steps
    crossed: dict[str, float] = {}
    while emu.sim_time_s < 1000.0 and "limit" not in crossed:
        emu.advance(1.0)
        if "warn" not in crossed and s.temperature_c > limit - 15.0:
            crossed["warn"] = emu.sim_time_s
        if s.hardware_error & HW_ERR_OVERHEATING:
            crossed["limit"] = emu.sim_time_s
    assert crossed["limit"] - crossed["warn"] > 30.0          # s: time for a monitor to abort
    assert not s.torque_enabled                               # the firmware's own protection still works
    assert emu.servo(6).temperature_c < s.temperature_c - 30.0  # its pair partner only idles


def test_heat_fault_from_the_injector_and_validation(tmp_path):
    emu = emulator_for_robot("silvia", realtime=False)
    emu.faults.heat(3, 15.0, at_s=1.0)
    emu.advance(0.5)
    assert emu.servo(3).extra_heat_w == 0.0
    emu.advance(1.0)
    assert emu.servo(3).extra_heat_w == 15.0
    with pytest.raises(ValueError, match="heat power"):
        emu.faults.heat(3, -1.0)
    for text, field in (("heat: [{id: 3, at_s: 1.0}]", r"heat\[0\]\.watts"),
                        ("heat: [{id: 3, watts: -2}]", r"heat\[0\]\.watts"),
                        ("heat: [{id: 3, watts: 2, when: 1}]", "unknown field")):
        f = tmp_path / "faults.yaml"
        f.write_text("schema: silvia-emulator-faults/1\n" + text + "\n")
        with pytest.raises(ConfigError, match=field):
            load_fault_plan(f)


def test_heat_fault_on_a_servo_that_is_not_on_the_bus_names_the_field(tmp_path):
    f = tmp_path / "faults.yaml"
    f.write_text("schema: silvia-emulator-faults/1\nheat: [{id: 99, watts: 5}]\n")
    with pytest.raises(ConfigError, match=r"heat\[0\]\.id"):
        emulator_for_robot("silvia", faults=f, realtime=False)
