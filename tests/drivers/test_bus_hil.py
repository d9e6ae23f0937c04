"""The dynamixel-sdk backend against the wire-level emulator: dynamixel-sdk itself does the talking."""

from __future__ import annotations

import re

import pytest

from drivers.bus import open_bus
from drivers.dynamixel.tables import HW_ERR_OVERLOAD, INDIRECT_DATA_1, Reg
from drivers.errors import CommTimeout, ServoRejectedError


def test_ping_read_write_round_trip_with_signed_values(sdk_bus, emu) -> None:
    p = sdk_bus.ping(3)
    assert (p.servo_id, p.model_number) == (3, 321)
    sdk_bus.write(3, Reg.HOMING_OFFSET, -500)            # EEPROM, torque is off
    assert sdk_bus.read(3, Reg.HOMING_OFFSET) == -500     # signed, not 4294966796
    assert emu.servo(3).read(Reg.HOMING_OFFSET) == -500
    assert sdk_bus.read(3, Reg.MODEL_NUMBER) == 321


def test_eeprom_write_refused_while_torque_on(sdk_bus, emu) -> None:
    sdk_bus.set_torque([5], True)
    with pytest.raises(ServoRejectedError, match=re.escape("Access Error (7); OPERATING_MODE is an EEPROM item")) as info:
        sdk_bus.write(5, Reg.OPERATING_MODE, 4)
    assert info.value.servo_id == 5 and info.value.error_code == 7
    assert emu.servo(5).read(Reg.OPERATING_MODE) == 3        # unchanged
    assert sdk_bus.error_count(5) == 0                         # a refusal is not a comm error


def test_out_of_range_goal_is_rejected_not_retried(sdk_bus) -> None:
    with pytest.raises(ServoRejectedError, match=re.escape("Data Range Error (4)")):
        sdk_bus.write(5, Reg.GOAL_POSITION, 5000)                # mode 3: 0..4095


def test_dropped_reply_is_retried_and_counted(sdk_bus, emu) -> None:
    emu.faults.drop_next(4, 1)
    assert sdk_bus.read(4, Reg.PRESENT_TEMPERATURE, num_retry=1) == 25
    s = sdk_bus.comm_stats()[4]
    assert (s.failures, s.timeouts, s.ok) == (1, 1, 1)


def test_silent_servo_names_servo_and_tries_in_the_error(sdk_bus, emu) -> None:
    emu.faults.silence(9)
    sdk_bus.servo_names[9] = "LM_hip_pitch, servo 1 of 2"
    with pytest.raises(CommTimeout, match=re.escape("ping of id 9 (LM_hip_pitch, servo 1 of 2) failed after 2 tries")) as info:
        sdk_bus.ping(9, num_retry=1)
    assert "There is no status packet" in str(info.value) and "silvia scan" in str(info.value)
    assert info.value.tries == 2 and isinstance(info.value, TimeoutError)


def test_sync_read_recovers_servos_after_a_dropped_one(sdk_bus, emu) -> None:
    ids = list(range(1, 37))
    emu.faults.drop_next(10, 1)
    r = sdk_bus.sync_read(Reg.PRESENT_POSITION.address, 4, ids, num_retry=1)
    assert r.ok and sorted(r.data) == ids
    assert sdk_bus.error_count(10) == 1 and sdk_bus.error_count(11) == 0
    emu.faults.silence(10)
    r = sdk_bus.sync_read(Reg.PRESENT_POSITION.address, 4, ids, num_retry=1)
    assert list(r.failed) == [10] and "2 tries" in r.failed[10]
    assert sorted(r.data) == [i for i in ids if i != 10]        # never a stale block for 10


def test_corrupt_crc_reply_is_retried(sdk_bus, emu) -> None:
    emu.faults.corrupt_crc(1.0, ids=[12])
    r = sdk_bus.sync_read(Reg.PRESENT_TEMPERATURE.address, 1, [11, 12, 13], num_retry=2)
    assert list(r.failed) == [12]
    assert sdk_bus.comm_stats()[12].corrupt == 3
    emu.faults.corrupt_crc(0.0)
    assert sdk_bus.sync_read(Reg.PRESENT_TEMPERATURE.address, 1, [11, 12, 13]).ok


def test_sync_write_is_one_packet_for_many_servos(sdk_bus, emu) -> None:
    before = emu.stats.requests
    sdk_bus.sync_write(Reg.GOAL_POSITION, {1: 1000, 2: 3000, 3: 2048})
    sdk_bus.ping(1)                                              # a round trip: the write has landed
    assert emu.stats.requests - before == 2
    assert [emu.servo(i).read(Reg.GOAL_POSITION) for i in (1, 2, 3)] == [1000, 3000, 2048]


def test_alert_bit_is_counted_and_hardware_error_read_explicitly(sdk_bus, emu) -> None:
    emu.faults.overload(6)
    assert sdk_bus.read(6, Reg.HARDWARE_ERROR_STATUS) == HW_ERR_OVERLOAD
    assert sdk_bus.comm_stats()[6].alerts == 1


def test_reboot_clears_a_latched_error(sdk_bus, emu) -> None:
    emu.faults.overload(6)
    sdk_bus.reboot(6)
    assert sdk_bus.read(6, Reg.HARDWARE_ERROR_STATUS) == 0


def test_emulator_backend_starts_and_stops_its_own_emulator() -> None:
    with open_bus("emulator", num_retry=0) as bus:
        assert bus.ping(36).model_number == 321
        assert bus.sync_read(INDIRECT_DATA_1, 1, [1, 2]).ok
        emulator = bus.emulator
        assert emulator.running
    assert not emulator.running
