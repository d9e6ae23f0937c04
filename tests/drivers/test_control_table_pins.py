"""The control-table addresses the executor relies on, pinned against the ROBOTIS e-Manual.

The emulator and the driver share ``drivers/dynamixel/tables.py``: a wrong address there would be
wrong on both sides and every other test would pass. Here the numbers are written literally from
the e-Manual (MX-106(2.0) control table, https://emanual.robotis.com/docs/en/dxl/mx/mx-106-2/),
frames are built by hand (own CRC-16, own byte layout) and sent to the emulator, so each address
is checked by what the emulated firmware DOES with it, and the table and the codec are checked
against the same literals. The only import of the table is in the last test, which checks it.
"""

from __future__ import annotations

import struct

import pytest

from drivers.emulator import emulator_for_robot

# name: (address, size) as printed in the e-Manual
E_MANUAL = {
    "RETURN_DELAY_TIME": (9, 1), "OPERATING_MODE": (11, 1), "HOMING_OFFSET": (20, 4),
    "TEMPERATURE_LIMIT": (31, 1), "SHUTDOWN": (63, 1), "TORQUE_ENABLE": (64, 1),
    "STATUS_RETURN_LEVEL": (68, 1), "HARDWARE_ERROR_STATUS": (70, 1), "POSITION_D_GAIN": (80, 2),
    "POSITION_I_GAIN": (82, 2), "POSITION_P_GAIN": (84, 2), "GOAL_POSITION": (116, 4),
    "PRESENT_CURRENT": (126, 2), "PRESENT_VELOCITY": (128, 4), "PRESENT_POSITION": (132, 4),
    "PRESENT_INPUT_VOLTAGE": (144, 2), "PRESENT_TEMPERATURE": (146, 1),
}
INDIRECT_ADDRESS_1, INDIRECT_DATA_1 = 168, 224
SID = 3


def crc16(data: bytes) -> int:
    """Protocol 2.0 CRC-16 (polynomial 0x8005, init 0), bit by bit as in the e-Manual's C code."""
    crc = 0
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def frame(dxl_id: int, inst: int, params: bytes = b"") -> bytes:
    body = bytes([0xFF, 0xFF, 0xFD, 0x00, dxl_id]) + struct.pack("<H", len(params) + 3) + bytes([inst]) + params
    return body + struct.pack("<H", crc16(body))


def status(reply: bytes) -> tuple[int, bytes]:
    """(error byte, parameters) of the one status packet in ``reply``."""
    assert reply[:4] == b"\xff\xff\xfd\x00" and reply[7] == 0x55, reply.hex()
    length = struct.unpack("<H", reply[5:7])[0]
    assert len(reply) == 7 + length and struct.unpack("<H", reply[-2:])[0] == crc16(reply[:-2])
    return reply[8], reply[9:-2]


def read(emu, address: int, size: int) -> int:
    err, data = status(emu.handle_bytes(frame(SID, 0x02, struct.pack("<HH", address, size))))
    assert err & 0x7F == 0 and len(data) == size
    return int.from_bytes(data, "little", signed=True)


def write(emu, address: int, value: int, size: int) -> int:
    reply = emu.handle_bytes(frame(SID, 0x03, struct.pack("<H", address) + value.to_bytes(size, "little", signed=value < 0)))
    return status(reply)[0] & 0x7F if reply else -1


@pytest.fixture
def emu():
    return emulator_for_robot("silvia", realtime=False)


def test_model_number_and_eeprom_defaults_at_their_e_manual_addresses(emu) -> None:
    assert read(emu, 0, 2) == 321                     # Model Number of the MX-106(2.0)
    assert read(emu, 11, 1) == 3                      # Operating Mode: position control
    assert read(emu, 63, 1) == 52                     # Shutdown: overheating | electrical shock | overload
    assert write(emu, 31, 101, 1) == 4               # Temperature Limit 0..100: data range error
    assert write(emu, 9, 0, 1) == 0 and read(emu, 9, 1) == 0      # Return Delay Time


def test_torque_enable_64_locks_the_eeprom_at_11(emu) -> None:
    assert write(emu, 64, 1, 1) == 0 and read(emu, 64, 1) == 1
    assert write(emu, 11, 4, 1) == 7                  # Access Error: EEPROM while torque is on
    assert write(emu, 64, 0, 1) == 0 and write(emu, 11, 4, 1) == 0 and read(emu, 11, 1) == 4


def test_status_return_level_68_silences_reads_but_not_pings(emu) -> None:
    assert write(emu, 68, 0, 1) == 0
    assert emu.handle_bytes(frame(SID, 0x02, struct.pack("<HH", 132, 4))) == b""
    assert status(emu.handle_bytes(frame(SID, 0x01)))[0] == 0


def test_goal_116_moves_present_position_132_and_velocity_128_current_126(emu) -> None:
    start = read(emu, 132, 4)
    assert write(emu, 84, 850, 2) == 0 and read(emu, 84, 2) == 850          # Position P Gain
    assert write(emu, 82, 0, 2) == 0 and write(emu, 80, 0, 2) == 0          # I and D gains
    assert write(emu, 64, 1, 1) == 0
    assert write(emu, 116, start + 300, 4) == 0 and read(emu, 116, 4) == start + 300
    emu.advance(0.05)
    moving_v = read(emu, 128, 4)
    emu.advance(2.0)
    assert abs(read(emu, 132, 4) - (start + 300)) < 20 and moving_v > 0
    block = emu.handle_bytes(frame(SID, 0x02, struct.pack("<HH", 126, 10)))  # 126..135 in one read
    _, data = status(block)
    cur, vel, pos = struct.unpack("<hii", data)
    assert pos == read(emu, 132, 4) and vel == read(emu, 128, 4) and cur == read(emu, 126, 2)


def test_voltage_144_temperature_146_and_hardware_error_70(emu) -> None:
    assert 100 <= read(emu, 144, 2) <= 160            # 0.1 V units: 10..16 V supply
    assert 0 < read(emu, 146, 1) < 80                 # °C
    assert read(emu, 70, 1) == 0
    emu.faults.overheat(SID)
    emu.advance(0.05)
    assert read(emu, 70, 1) & 0x04                    # bit 2: overheating


def test_homing_offset_20_shifts_present_position(emu) -> None:
    before = read(emu, 132, 4)
    assert write(emu, 20, 100, 4) == 0
    assert read(emu, 132, 4) == before + 100


def test_indirect_address_1_at_168_maps_indirect_data_1_at_224(emu) -> None:
    addrs = b"".join(struct.pack("<H", 132 + k) for k in range(4))           # Present Position bytes
    reply = emu.handle_bytes(frame(SID, 0x03, struct.pack("<H", 168) + addrs))
    assert status(reply)[0] == 0
    assert read(emu, 224, 4) == read(emu, 132, 4)


def test_codec_and_joint_layer_use_the_e_manual_numbers() -> None:
    from drivers.dynamixel.protocol import crc16 as codec_crc
    from drivers.dynamixel.protocol import encode_instruction
    from drivers.joints import indirect_address_bytes

    for params in (b"", struct.pack("<HH", 132, 4), bytes(range(40))):
        assert encode_instruction(7, 0x02, params) == frame(7, 0x02, params)
    assert codec_crc(b"123456789") == crc16(b"123456789") == 0xFEE8
    # the telemetry block: position, velocity, current, voltage, temperature, hardware error
    want = [132, 133, 134, 135, 128, 129, 130, 131, 126, 127, 144, 145, 146, 70]
    assert list(struct.unpack(f"<{len(want)}H", indirect_address_bytes())) == want


def test_the_shared_table_matches_the_e_manual() -> None:
    from drivers.dynamixel import tables

    got = {name: (tables.Reg[name].address, tables.Reg[name].size) for name in E_MANUAL}
    assert got == E_MANUAL
    assert (tables.INDIRECT_ADDRESS_1, tables.INDIRECT_DATA_1) == (INDIRECT_ADDRESS_1, INDIRECT_DATA_1)
