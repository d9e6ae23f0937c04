"""The ServoBus interface without a servo: value encoding, the backend registry, the lifecycle,
and the dynamixel backend's port checks (latency timer, baud rates, bad ports)."""

from __future__ import annotations

import logging
import re
from pathlib import Path

import pytest

from drivers.bus import BACKENDS, bus_class, bus_from_config, decode_value, encode_value, open_bus, status_error_text
from drivers.dynamixel.sdk_bus import DynamixelSdkBus, EmulatedDynamixelBus, check_latency_timer
from drivers.dynamixel.tables import Reg
from drivers.errors import BusClosedError, DriverInitError


@pytest.mark.parametrize("value, size, signed, wire", [
    (-1, 4, True, b"\xff\xff\xff\xff"),
    (2048, 4, True, b"\x00\x08\x00\x00"),
    (-300, 2, True, (-300).to_bytes(2, "little", signed=True)),
    (65535, 2, False, b"\xff\xff"),
])
def test_values_round_trip_two_complement(value: int, size: int, signed: bool, wire: bytes) -> None:
    assert encode_value(value, size, signed=signed) == wire
    assert decode_value(wire, signed=signed) == value


def test_out_of_range_value_is_refused_with_the_range() -> None:
    with pytest.raises(ValueError, match=re.escape("GOAL_CURRENT = 40000 does not fit a signed 2-byte item (range -32768..32767)")):
        encode_value(40000, 2, signed=True, name="GOAL_CURRENT")
    with pytest.raises(ValueError, match="must be an integer"):
        encode_value(1.5, 2, signed=False)  # type: ignore[arg-type]


def test_status_error_byte_text_names_error_and_alert() -> None:
    assert status_error_text(0x87) == "Access Error (7) + alert: hardware error, read Hardware Error Status (70)"
    assert status_error_text(0) == "no error"


def test_backends_are_found_by_name_and_unknown_names_list_the_choices() -> None:
    assert set(BACKENDS) == {"dynamixel", "emulator"}
    assert bus_class("dynamixel") is DynamixelSdkBus
    assert bus_class("emulator") is EmulatedDynamixelBus
    with pytest.raises(DriverInitError, match=re.escape("choose one of ['dynamixel', 'emulator']")):
        open_bus("socketcan")
    with pytest.raises(DriverInitError, match="bad options for servo-bus backend 'dynamixel'"):
        bus_from_config({"backend": "dynamixel", "prot": "/dev/ttyUSB0"})


def test_bad_port_says_how_to_find_the_port() -> None:
    with pytest.raises(DriverInitError, match=re.escape("cannot open serial port '/dev/does-not-exist'")) as info:
        open_bus("dynamixel", port="/dev/does-not-exist")
    assert "ls /dev/serial/by-id/" in str(info.value)


def test_four_and_a_half_megabaud_is_refused_with_the_reason() -> None:
    with pytest.raises(DriverInitError, match=re.escape("4.5 Mbps (MX baud code 7) cannot be opened by the Python dynamixel-sdk")):
        DynamixelSdkBus("/dev/ttyUSB0", 4_500_000)
    with pytest.raises(DriverInitError, match="not one the dynamixel-sdk can open"):
        DynamixelSdkBus("/dev/ttyUSB0", 1_234_567)


def test_closed_bus_raises_and_close_twice_is_fine() -> None:
    bus = DynamixelSdkBus("/dev/ttyUSB0")
    assert not bus.is_open
    with pytest.raises(BusClosedError, match="is not open"):
        bus.read(1, Reg.PRESENT_POSITION)
    bus.close()
    bus.close()


def test_latency_timer_above_one_ms_warns_with_the_fix(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    dev = tmp_path / "dev"
    dev.mkdir()
    (dev / "ttyUSB7").touch()
    knob = tmp_path / "sys" / "ttyUSB7"
    knob.mkdir(parents=True)
    (knob / "latency_timer").write_text("16\n")
    with caplog.at_level(logging.WARNING, logger="drivers.dynamixel.sdk_bus"):
        assert check_latency_timer(str(dev / "ttyUSB7"), sysfs_root=tmp_path / "sys") == 16
    assert "latency timer" in caplog.text and "16 ms" in caplog.text and "echo 1 | sudo tee" in caplog.text
    caplog.clear()
    (knob / "latency_timer").write_text("1\n")
    with caplog.at_level(logging.WARNING, logger="drivers.dynamixel.sdk_bus"):
        assert check_latency_timer(str(dev / "ttyUSB7"), sysfs_root=tmp_path / "sys") == 1
    assert caplog.text == ""
    # a pty has no latency timer: skipped quietly
    assert check_latency_timer("/dev/pts/0", sysfs_root=tmp_path / "sys") is None


@pytest.mark.parametrize("module", ["drivers.bus", "drivers.dynamixel.sdk_bus", "drivers.servo_map", "drivers.joints",
                                    "drivers.can_safety", "silvia.commands.scan_cmd", "drivers.errors"])
def test_every_public_name_resolves(module: str) -> None:
    import importlib

    mod = importlib.import_module(module)
    missing = [name for name in mod.__all__ if not hasattr(mod, name)]
    assert not missing


def test_a_status_packet_of_the_wrong_length_is_a_failed_try_not_data() -> None:
    """The SDK would take a late empty write status (same id) as a 4-byte read reply: CRC bytes as data."""
    from drivers.bus import TryFailed
    from drivers.dynamixel.sdk_bus import _check_status

    write_status = [0xFF, 0xFF, 0xFD, 0x00, 14, 0x04, 0x00, 0x55, 0x00, 0xA1, 0x0C]
    with pytest.raises(TryFailed, match=re.escape("status packet of id 14 carries 0 parameter bytes, expected 4")):
        _check_status(write_status, 4)
    read_status = [0xFF, 0xFF, 0xFD, 0x00, 14, 0x08, 0x00, 0x55, 0x00, 1, 2, 3, 4, 0, 0]
    _check_status(read_status, 4)
    _check_status(read_status[:8] + [0x87] + read_status[9:], 4)     # Access Error + alert: the servo's answer
    with pytest.raises(TryFailed, match="error byte 0x2a, not a Protocol 2.0 error number"):
        _check_status(read_status[:8] + [0x2A] + read_status[9:], 4)


def test_reply_timeout_latency_is_per_port_and_follows_the_usb_latency_timer(tmp_path, emu) -> None:
    """The SDK's global LATENCY_TIMER (16 ms) stays untouched; each port uses its own latency."""
    import dynamixel_sdk.port_handler as sdk_port

    from drivers.dynamixel.sdk_bus import DynamixelSdkBus

    import os

    sysfs = tmp_path / "sys"
    with DynamixelSdkBus(emu.port, 1_000_000, latency_ms=1.0) as fast, DynamixelSdkBus(emu.port, 1_000_000) as default:
        assert fast.reply_latency_ms == 1.0 and default.reply_latency_ms == 16.0    # a pty has no latency timer
        fast._port.setPacketTimeout(11)
        default._port.setPacketTimeout(11)
        byte_ms = fast._port.tx_time_per_byte * 11
        assert fast._port.packet_timeout == pytest.approx(byte_ms + 2 * 1.0 + 2.0)
        assert default._port.packet_timeout == pytest.approx(byte_ms + 2 * 16.0 + 2.0)
    assert sdk_port.LATENCY_TIMER == 16
    knob = sysfs / os.path.basename(os.path.realpath(emu.port)) / "latency_timer"   # as for a /dev/ttyUSBn
    knob.parent.mkdir(parents=True)
    knob.write_text("1\n")
    with DynamixelSdkBus(emu.port, 1_000_000, sysfs_root=sysfs) as measured:
        assert measured.latency_timer_ms == 1 and measured.reply_latency_ms == 1.0
        assert measured.ping(1).model_number == 321
    with pytest.raises(ValueError, match="latency_ms"):
        DynamixelSdkBus(emu.port, 1_000_000, latency_ms=0)
