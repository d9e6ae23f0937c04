"""The bus emulator driven by the REAL dynamixel-sdk over a pseudo-terminal.

Every test gets a fresh emulator with a manual clock (realtime=False): physics only moves on
``emu.advance``. The port waits for an expected reply as long as the emulator's
``reply_latency_ms`` allows (about 2 s): the serve thread shares this process and a loaded host
can starve it for 0.2 s, past the SDK's 34 ms. Where a test expects NO reply it says so with
``expect_silence(bus)`` (the SDK's own 34 ms, so each costs only that).
"""

from __future__ import annotations

import struct
from contextlib import contextmanager
from types import SimpleNamespace

import pytest
from dynamixel_sdk import (
    COMM_RX_CORRUPT,
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    GroupBulkRead,
    GroupBulkWrite,
    GroupSyncRead,
    GroupSyncWrite,
    PacketHandler,
    PortHandler,
)
from dynamixel_sdk.port_handler import LATENCY_TIMER

from drivers.dynamixel.protocol import ALERT_BIT, ErrorNumber, Instruction, encode_instruction
from drivers.dynamixel.tables import (
    HW_ERR_INPUT_VOLTAGE,
    HW_ERR_OVERHEATING,
    HW_ERR_OVERLOAD,
    MX106_MODEL_NUMBER,
    Reg,
)
from drivers.emulator import emulator_for_robot

ALL_IDS = list(range(1, 37))


@pytest.fixture
def emu():
    e = emulator_for_robot("silvia", realtime=False)
    e.start()
    yield e
    e.stop()


class PatientPort(PortHandler):
    """The SDK's PortHandler with its reply timeout formula at ``latency_ms`` per direction."""

    latency_ms: float = float(LATENCY_TIMER)

    def setPacketTimeout(self, packet_length):  # noqa: N802 - the SDK's name
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = (self.tx_time_per_byte * packet_length) + (self.latency_ms * 2.0) + 2.0


@contextmanager
def expect_silence(bus):
    """No reply is expected: wait the SDK's own timeout for it, not the patient one."""
    bus.port.latency_ms = float(LATENCY_TIMER)
    try:
        yield
    finally:
        bus.port.latency_ms = bus.emu.reply_latency_ms


@pytest.fixture
def bus(emu):
    port = PatientPort(emu.port)
    port.latency_ms = emu.reply_latency_ms
    assert port.openPort()
    assert port.setBaudRate(1_000_000)
    yield SimpleNamespace(port=port, ph=PacketHandler(2.0), emu=emu)
    port.closePort()


def raw_request(bus, packet: bytes):
    """Send raw bytes and return (error byte, params, result) of the status packet that follows."""
    bus.port.clearPort()
    bus.port.writePort(packet)
    bus.port.setPacketTimeout(14)
    rx, result = bus.ph.rxPacket(bus.port, False)
    if result != COMM_SUCCESS:
        return None, None, result
    return rx[8], bytes(rx[9:-2]), result


def u32(value: int) -> int:
    return value & 0xFFFFFFFF


# -- identity, reads, writes -------------------------------------------------------------------

def test_ping_finds_all_36_servos_of_the_servo_map(bus):
    for i in ALL_IDS:
        model, result, error = bus.ph.ping(bus.port, i)
        assert (model, result, error) == (MX106_MODEL_NUMBER, COMM_SUCCESS, 0), i
    with expect_silence(bus):
        _, result, _ = bus.ph.ping(bus.port, 37)
    assert result == COMM_RX_TIMEOUT


def test_read_write_round_trip_and_signed_values(bus):
    ph, port = bus.ph, bus.port
    assert ph.write1ByteTxRx(port, 4, Reg.RETURN_DELAY_TIME.address, 0) == (COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 4, Reg.RETURN_DELAY_TIME.address) == (0, COMM_SUCCESS, 0)
    assert ph.write4ByteTxRx(port, 4, Reg.HOMING_OFFSET.address, u32(-100)) == (COMM_SUCCESS, 0)
    value, result, error = ph.read4ByteTxRx(port, 4, Reg.HOMING_OFFSET.address)
    assert (result, error) == (COMM_SUCCESS, 0)
    assert value == u32(-100)  # two's complement; the SDK hands it back unsigned
    assert bus.emu.servo(4).read(Reg.HOMING_OFFSET) == -100
    # Homing Offset shifts Present Position: present = actual + offset.
    assert ph.read4ByteTxRx(port, 4, Reg.PRESENT_POSITION.address)[0] == 2048 - 100


def test_eeprom_write_refused_while_torque_is_on(bus):
    ph, port = bus.ph, bus.port
    assert ph.write1ByteTxRx(port, 3, Reg.TORQUE_ENABLE.address, 1) == (COMM_SUCCESS, 0)
    result, error = ph.write1ByteTxRx(port, 3, Reg.OPERATING_MODE.address, 4)
    assert (result, error) == (COMM_SUCCESS, ErrorNumber.ACCESS)
    assert bus.emu.servo(3).read(Reg.OPERATING_MODE) == 3
    assert ph.write1ByteTxRx(port, 3, Reg.TORQUE_ENABLE.address, 0) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 3, Reg.OPERATING_MODE.address, 4) == (COMM_SUCCESS, 0)
    assert bus.emu.servo(3).read(Reg.OPERATING_MODE) == 4


@pytest.mark.parametrize(
    ("address", "data", "error"),
    [
        (Reg.PRESENT_POSITION.address, struct.pack("<i", 0), ErrorNumber.ACCESS),   # read-only
        (Reg.MODEL_NUMBER.address, struct.pack("<H", 1), ErrorNumber.ACCESS),       # read-only
        (14, b"\x00", ErrorNumber.ACCESS),                                          # undefined
        (Reg.GOAL_POSITION.address, struct.pack("<H", 100), ErrorNumber.DATA_LENGTH),  # 2 of 4 bytes
        (Reg.GOAL_POSITION.address, struct.pack("<i", 5000), ErrorNumber.DATA_RANGE),  # > Max Position Limit
        (Reg.STATUS_RETURN_LEVEL.address, b"\x03", ErrorNumber.DATA_RANGE),
        (Reg.OPERATING_MODE.address, b"\x02", ErrorNumber.DATA_RANGE),
        (Reg.TEMPERATURE_LIMIT.address, bytes((101,)), ErrorNumber.DATA_RANGE),
    ],
)
def test_write_errors(bus, address, data, error):
    before = bytes(bus.emu.servo(2).table)
    result, err = bus.ph.writeTxRx(bus.port, 2, address, len(data), list(data))
    assert (result, err) == (COMM_SUCCESS, error)
    assert bytes(bus.emu.servo(2).table) == before


def test_read_errors(bus):
    assert bus.ph.readTxRx(bus.port, 2, 14, 1)[1:] == (COMM_SUCCESS, ErrorNumber.ACCESS)
    assert bus.ph.readTxRx(bus.port, 2, 660, 4)[1:] == (COMM_SUCCESS, ErrorNumber.ACCESS)


def test_sync_write_lands_on_every_servo(bus):
    gsw = GroupSyncWrite(bus.port, bus.ph, Reg.GOAL_POSITION.address, 4)
    goals = {i: 1000 + 50 * i for i in ALL_IDS}
    for i, g in goals.items():
        assert gsw.addParam(i, list(struct.pack("<i", g)))
    assert gsw.txPacket() == COMM_SUCCESS
    # No reply to a sync write; the next transaction sees the values.
    assert bus.ph.read4ByteTxRx(bus.port, 36, Reg.GOAL_POSITION.address)[0] == goals[36]
    assert {i: bus.emu.servo(i).read(Reg.GOAL_POSITION) for i in ALL_IDS} == goals


def test_sync_read_answers_in_request_order(bus):
    gsr = GroupSyncRead(bus.port, bus.ph, Reg.ID.address, 1)
    order = list(reversed(ALL_IDS))
    for i in order:
        assert gsr.addParam(i)
    assert gsr.txRxPacket() == COMM_SUCCESS
    assert [gsr.getData(i, Reg.ID.address, 1) for i in order] == order


def test_sync_read_telemetry_block(bus):
    for i in (7, 8):
        bus.emu.servo(i).poke(Reg.TORQUE_ENABLE, 1)
    bus.emu.set_external_torque("LM_hip_yaw", 2.0)
    bus.emu.advance(0.5)
    gsr = GroupSyncRead(bus.port, bus.ph, 126, 21)
    for i in ALL_IDS:
        gsr.addParam(i)
    assert gsr.txRxPacket() == COMM_SUCCESS
    for i in (7, 8):
        s = bus.emu.servo(i)
        assert gsr.getData(i, 132, 4) == u32(s.read(Reg.PRESENT_POSITION))
        assert gsr.getData(i, 126, 2) == s.read(Reg.PRESENT_CURRENT) & 0xFFFF
        assert gsr.getData(i, 144, 2) == 120
        assert gsr.getData(i, 146, 1) == 25
    assert gsr.getData(7, 126, 2) != 0


def test_stuffed_reply_is_decoded_by_the_sdk(bus):
    s = bus.emu.servo(5)
    s.poke(Reg.PRESENT_VELOCITY, -1)   # FF FF FF FF
    s.poke(Reg.PRESENT_POSITION, -3)   # FD FF FF FF: the reply needs byte stuffing
    data, result, error = bus.ph.readTxRx(bus.port, 5, 128, 8)
    assert (result, error) == (COMM_SUCCESS, 0)
    assert bytes(data) == bytes.fromhex("ffffffff fdffffff")


def test_bad_crc_request_is_answered_with_crc_error(bus):
    pkt = bytearray(encode_instruction(6, Instruction.READ, struct.pack("<HH", 132, 4)))
    pkt[-2] ^= 0x5A
    error, params, result = raw_request(bus, bytes(pkt))
    assert result == COMM_SUCCESS
    assert (error, params) == (ErrorNumber.CRC, b"")
    # The bus is not stuck afterwards.
    assert bus.ph.ping(bus.port, 6)[1] == COMM_SUCCESS


def test_unknown_instruction_is_answered_with_instruction_error(bus):
    error, _, result = raw_request(bus, encode_instruction(6, 0x40, b""))
    assert (result, error) == (COMM_SUCCESS, ErrorNumber.INSTRUCTION)


def test_status_return_level(bus):
    ph, port = bus.ph, bus.port
    assert ph.write1ByteTxRx(port, 9, Reg.STATUS_RETURN_LEVEL.address, 1) == (COMM_SUCCESS, 0)
    # Level 1: writes are executed but not answered; reads and pings are.
    with expect_silence(bus):
        assert ph.write1ByteTxRx(port, 9, Reg.LED.address, 1)[0] == COMM_RX_TIMEOUT
    assert bus.emu.servo(9).read(Reg.LED) == 1
    assert ph.read1ByteTxRx(port, 9, Reg.LED.address) == (1, COMM_SUCCESS, 0)
    ph.write1ByteTxOnly(port, 9, Reg.STATUS_RETURN_LEVEL.address, 0)
    assert ph.ping(port, 9)[1] == COMM_SUCCESS
    # Broadcast writes are never answered and land everywhere.
    assert ph.write1ByteTxOnly(port, 0xFE, Reg.LED.address, 1) == COMM_SUCCESS
    assert ph.ping(port, 1)[1] == COMM_SUCCESS  # a round trip: the write has been processed
    assert all(bus.emu.servo(i).read(Reg.LED) == 1 for i in ALL_IDS)


def test_indirect_telemetry_block(bus):
    ph, port = bus.ph, bus.port
    targets = [132, 133, 134, 135, 126, 127, 146, 70]   # position, current, temperature, hw error
    block = b"".join(struct.pack("<H", a) for a in targets)
    for i in (1, 2):
        assert ph.writeTxRx(port, i, 168, len(block), list(block)) == (COMM_SUCCESS, 0)
    bus.emu.servo(1).poke(Reg.TORQUE_ENABLE, 1)
    bus.emu.servo(2).poke(Reg.TORQUE_ENABLE, 1)
    bus.emu.set_external_torque(1, -1.5)
    bus.emu.advance(0.5)
    gsr = GroupSyncRead(port, ph, 224, len(targets))
    gsr.addParam(1)
    gsr.addParam(2)
    assert gsr.txRxPacket() == COMM_SUCCESS
    for i in (1, 2):
        s = bus.emu.servo(i)
        assert gsr.getData(i, 224, 4) == u32(s.read(Reg.PRESENT_POSITION))
        assert gsr.getData(i, 228, 2) == s.read(Reg.PRESENT_CURRENT) & 0xFFFF
        assert gsr.getData(i, 230, 1) == s.read(Reg.PRESENT_TEMPERATURE)
        assert gsr.getData(i, 231, 1) == 0
    # Indirect write: Indirect Data 20 -> LED.
    assert ph.write2ByteTxRx(port, 1, 168 + 2 * 19, Reg.LED.address) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 1, 224 + 19, 1) == (COMM_SUCCESS, 0)
    assert bus.emu.servo(1).read(Reg.LED) == 1
    # Only the RAM area (64..661) can be pointed at.
    assert ph.write2ByteTxRx(port, 1, 168, Reg.OPERATING_MODE.address) == (COMM_SUCCESS, ErrorNumber.DATA_RANGE)


def test_bulk_read_and_bulk_write(bus):
    ph, port = bus.ph, bus.port
    gbw = GroupBulkWrite(port, ph)
    assert gbw.addParam(10, Reg.LED.address, 1, [1])
    assert gbw.addParam(11, Reg.GOAL_POSITION.address, 4, list(struct.pack("<i", 3000)))
    assert gbw.txPacket() == COMM_SUCCESS
    gbr = GroupBulkRead(port, ph)
    assert gbr.addParam(11, Reg.GOAL_POSITION.address, 4)
    assert gbr.addParam(10, Reg.LED.address, 1)
    assert gbr.addParam(12, Reg.MODEL_NUMBER.address, 2)
    assert gbr.txRxPacket() == COMM_SUCCESS
    assert gbr.getData(11, Reg.GOAL_POSITION.address, 4) == 3000
    assert gbr.getData(10, Reg.LED.address, 1) == 1
    assert gbr.getData(12, Reg.MODEL_NUMBER.address, 2) == MX106_MODEL_NUMBER


def test_reg_write_then_action(bus):
    ph, port = bus.ph, bus.port
    assert ph.regWriteTxRx(port, 13, Reg.LED.address, 1, [1]) == (COMM_SUCCESS, 0)
    assert bus.emu.servo(13).read(Reg.LED) == 0
    assert ph.read1ByteTxRx(port, 13, Reg.REGISTERED_INSTRUCTION.address)[0] == 1
    assert ph.action(port, 0xFE) == COMM_SUCCESS
    assert ph.read1ByteTxRx(port, 13, Reg.LED.address)[0] == 1
    assert ph.read1ByteTxRx(port, 13, Reg.REGISTERED_INSTRUCTION.address)[0] == 0


# -- faults ------------------------------------------------------------------------------------

def test_dropped_reply_times_out_then_the_bus_recovers(bus):
    bus.emu.faults.drop_next(5)
    with expect_silence(bus):
        assert bus.ph.ping(bus.port, 5)[1] == COMM_RX_TIMEOUT
    assert bus.ph.ping(bus.port, 5)[1:] == (COMM_SUCCESS, 0)
    bus.emu.faults.drop_replies(1.0, ids=[20])
    gsr = GroupSyncRead(bus.port, bus.ph, 132, 4)
    for i in ALL_IDS:
        gsr.addParam(i)
    with expect_silence(bus):
        assert gsr.txRxPacket() != COMM_SUCCESS
    bus.emu.faults.drop_replies(0.0)
    assert gsr.txRxPacket() == COMM_SUCCESS


def test_drop_rate_is_seeded_and_deterministic():
    def decisions(seed: int) -> list[bool]:
        e = emulator_for_robot("silvia", realtime=False)
        e.faults._rng.seed(seed)
        e.faults.drop_replies(0.3)
        return [e.faults.filter_reply(1, b"\x00" * 11) is None for _ in range(200)]

    a, b = decisions(11), decisions(11)
    assert a == b
    assert 30 < sum(a) < 90


def test_corrupted_crc_is_reported_by_the_sdk(bus):
    bus.emu.faults.corrupt_crc(1.0, ids=[7])
    assert bus.ph.ping(bus.port, 7)[1] == COMM_RX_CORRUPT
    assert bus.ph.ping(bus.port, 8)[1] == COMM_SUCCESS
    bus.emu.faults.corrupt_crc(0.0)
    assert bus.ph.ping(bus.port, 7)[1] == COMM_SUCCESS


def test_silenced_servo_stops_answering_until_unsilenced(bus):
    bus.emu.faults.silence(9)
    with expect_silence(bus):
        assert bus.ph.ping(bus.port, 9)[1] == COMM_RX_TIMEOUT
    # It hears nothing either: a write to it is lost.
    bus.ph.write1ByteTxOnly(bus.port, 9, Reg.LED.address, 1)
    assert bus.ph.ping(bus.port, 8)[1] == COMM_SUCCESS  # the write has been processed
    bus.emu.faults.unsilence(9)
    assert bus.ph.ping(bus.port, 9)[1] == COMM_SUCCESS
    assert bus.ph.read1ByteTxRx(bus.port, 9, Reg.LED.address)[0] == 0


def test_stuck_temperature_sensor_fools_the_overheat_protection(bus):
    emu = bus.emu
    emu.faults.stick_temperature(11, 42)
    assert bus.ph.read1ByteTxRx(bus.port, 11, Reg.PRESENT_TEMPERATURE.address)[0] == 25  # until refreshed
    emu.servo(11).poke(Reg.TORQUE_ENABLE, 1)
    emu.faults.overheat(11)
    emu.advance(0.1)
    assert emu.servo(11).temperature_c > 80
    assert bus.ph.read1ByteTxRx(bus.port, 11, Reg.PRESENT_TEMPERATURE.address) == (42, COMM_SUCCESS, 0)
    assert bus.ph.read1ByteTxRx(bus.port, 11, Reg.TORQUE_ENABLE.address)[0] == 1


def test_overheat_shuts_down_with_alert_until_reboot(bus):
    ph, port, emu = bus.ph, bus.port, bus.emu
    assert ph.write1ByteTxRx(port, 13, Reg.TORQUE_ENABLE.address, 1) == (COMM_SUCCESS, 0)
    emu.faults.overheat(13, at_s=1.0)
    emu.advance(0.5)
    assert ph.read1ByteTxRx(port, 13, Reg.HARDWARE_ERROR_STATUS.address) == (0, COMM_SUCCESS, 0)
    emu.advance(1.0)
    status, result, error = ph.read1ByteTxRx(port, 13, Reg.HARDWARE_ERROR_STATUS.address)
    assert (status, result, error) == (HW_ERR_OVERHEATING, COMM_SUCCESS, ALERT_BIT)
    assert ph.read1ByteTxRx(port, 13, Reg.TORQUE_ENABLE.address)[0] == 0
    assert ph.ping(port, 13)[2] == ALERT_BIT
    # Torque cannot come back before a REBOOT.
    ph.write1ByteTxRx(port, 13, Reg.TORQUE_ENABLE.address, 1)
    assert ph.read1ByteTxRx(port, 13, Reg.TORQUE_ENABLE.address)[0] == 0
    assert ph.reboot(port, 13)[0] == COMM_SUCCESS
    assert ph.read1ByteTxRx(port, 13, Reg.HARDWARE_ERROR_STATUS.address) == (0, COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 13, Reg.TORQUE_ENABLE.address, 1) == (COMM_SUCCESS, 0)
    # Still hot: the next control step trips it again.
    emu.advance(0.05)
    assert ph.read1ByteTxRx(port, 13, Reg.HARDWARE_ERROR_STATUS.address)[0] == HW_ERR_OVERHEATING


def test_overload_at_a_given_time(bus):
    emu = bus.emu
    emu.servo(15).poke(Reg.TORQUE_ENABLE, 1)
    emu.faults.overload(15, at_s=0.2)
    emu.advance(0.3)
    status, _, error = bus.ph.read1ByteTxRx(bus.port, 15, Reg.HARDWARE_ERROR_STATUS.address)
    assert (status, error) == (HW_ERR_OVERLOAD, ALERT_BIT)
    assert emu.servo(15).torque_enabled is False


def test_voltage_sag_reports_input_voltage_error(bus):
    emu = bus.emu
    emu.servo(17).poke(Reg.TORQUE_ENABLE, 1)
    emu.faults.voltage_sag(9.0, at_s=0.1, ids=[17], duration_s=0.2)
    emu.advance(0.15)
    assert bus.ph.read2ByteTxRx(bus.port, 17, Reg.PRESENT_INPUT_VOLTAGE.address) == (90, COMM_SUCCESS, ALERT_BIT)
    assert bus.ph.read2ByteTxRx(bus.port, 18, Reg.PRESENT_INPUT_VOLTAGE.address) == (120, COMM_SUCCESS, 0)
    assert emu.servo(17).hardware_error == HW_ERR_INPUT_VOLTAGE
    # Input voltage is not in the default Shutdown mask (52): torque stays on.
    assert emu.servo(17).torque_enabled
    emu.advance(0.3)
    assert bus.ph.read2ByteTxRx(bus.port, 17, Reg.PRESENT_INPUT_VOLTAGE.address)[0] == 120


# -- timing ------------------------------------------------------------------------------------

def test_wire_timing_delays_replies_by_at_least_the_wire_time():
    import time

    with emulator_for_robot("silvia", baud=57_600, realtime=False) as emu:
        port = PatientPort(emu.port)
        port.latency_ms = emu.reply_latency_ms
        assert port.openPort() and port.setBaudRate(57_600)
        ph = PacketHandler(2.0)
        rtts = []
        for _ in range(5):
            t = time.perf_counter()
            assert ph.ping(port, 1)[1] == COMM_SUCCESS
            rtts.append(time.perf_counter() - t)
        port.closePort()
    # 10-byte request + 14-byte reply at 10 bits/byte, plus Return Delay Time 250 x 2 us.
    wire = 24 * 10 / 57_600 + 500e-6
    assert min(rtts) >= wire * 0.95


# -- less common instructions and port handling --------------------------------------------------

def test_factory_reset_keeps_id_and_baud_with_option_2(bus):
    ph, port = bus.ph, bus.port
    assert ph.write1ByteTxRx(port, 21, Reg.RETURN_DELAY_TIME.address, 0) == (COMM_SUCCESS, 0)
    assert ph.factoryReset(port, 21, 0x02) == (COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 21, Reg.RETURN_DELAY_TIME.address) == (250, COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 21, Reg.BAUD_RATE.address)[0] == 5   # kept: 3 Mbps, the robot map's rate


def test_changing_the_id_moves_the_servo_on_the_bus(bus):
    ph, port = bus.ph, bus.port
    assert ph.write1ByteTxRx(port, 22, Reg.ID.address, 100) == (COMM_SUCCESS, 0)
    assert ph.ping(port, 100) == (MX106_MODEL_NUMBER, COMM_SUCCESS, 0)
    assert bus.emu.servo(22).id == 100


def test_reopening_the_port_at_another_rate_keeps_the_bus(bus):
    # PortHandler.setBaudRate closes and reopens the device; the emulator keeps serving.
    assert bus.port.setBaudRate(4_000_000)
    assert bus.ph.ping(bus.port, 1)[1] == COMM_SUCCESS
    bus.port.closePort()
    assert bus.port.openPort()
    assert bus.ph.ping(bus.port, 2)[1] == COMM_SUCCESS
