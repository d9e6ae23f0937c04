"""The emulator behaves as the real bus under hostile traffic (issue 11): no amplification, no
deadlock, resynchronisation after garbage, a clock thread that cannot die of a bad fault plan."""

from __future__ import annotations

import os
import struct
import time

import pytest
from dynamixel_sdk import COMM_SUCCESS, PacketHandler, PortHandler

from drivers.dynamixel.protocol import BROADCAST_ID, HEADER, Instruction, PacketDecoder, encode_instruction
from drivers.dynamixel.tables import Reg
from drivers.emulator import FaultPlan, TimedFault, emulator_for_robot
from silvia.errors import ConfigError


@pytest.fixture
def emu():
    e = emulator_for_robot("silvia", realtime=False)
    yield e
    e.stop()


def replies(data: bytes) -> list:
    return [p for p in PacketDecoder().feed(data)]


def sync_read(ids: bytes, address: int = Reg.PRESENT_POSITION.address, length: int = 4) -> bytes:
    return encode_instruction(BROADCAST_ID, Instruction.SYNC_READ, struct.pack("<HH", address, length) + ids)


def test_broadcast_id_inside_a_sync_read_list_addresses_nobody(emu) -> None:
    out = replies(emu.handle_bytes(sync_read(bytes([BROADCAST_ID] * 50 + [3]))))
    assert [p.id for p in out] == [3]


def test_duplicate_ids_in_a_read_list_are_answered_once(emu) -> None:
    out = replies(emu.handle_bytes(sync_read(bytes([5, 5, 7, 5, 7]))))
    assert [p.id for p in out] == [5, 7]
    bulk = b"".join(struct.pack("<BHH", i, Reg.PRESENT_TEMPERATURE.address, 1) for i in (9, 9, BROADCAST_ID, 10))
    out = replies(emu.handle_bytes(encode_instruction(BROADCAST_ID, Instruction.BULK_READ, bulk)))
    assert [p.id for p in out] == [9, 10]


def test_broadcast_id_inside_a_write_list_writes_nobody(emu) -> None:
    before = {sid: emu.servo(sid).read(Reg.LED) for sid in emu.servo_ids}
    sw = encode_instruction(BROADCAST_ID, Instruction.SYNC_WRITE,
                            struct.pack("<HH", Reg.LED.address, 1) + bytes([BROADCAST_ID, 1, 4, 1]))
    bw = encode_instruction(BROADCAST_ID, Instruction.BULK_WRITE,
                            struct.pack("<BHH", BROADCAST_ID, Reg.LED.address, 1) + b"\x01")
    assert emu.handle_bytes(sw) == b"" and emu.handle_bytes(bw) == b""
    after = {sid: emu.servo(sid).read(Reg.LED) for sid in emu.servo_ids}
    assert after == {**before, 4: 1}


def test_a_fault_plan_naming_an_absent_servo_is_bad_input_naming_the_field() -> None:
    with pytest.raises(ConfigError, match=r"overheat\[1\]\.id.*servo id 99 is not on this bus"):
        emulator_for_robot("silvia", realtime=False,
                           faults=FaultPlan(overheat=(TimedFault(3, 1.0), TimedFault(99, 1.0)), source="f.yaml"))


def test_the_clock_thread_survives_a_failing_step(emu) -> None:
    """A step that raises is logged and counted; simulated time keeps moving (no frozen bus)."""
    e = emulator_for_robot("silvia", realtime=True, clock_period_s=0.005)
    try:
        e.start()
        e.faults._schedule(e.sim_time_s + 0.01, "bad fault", lambda: 1 / 0)
        deadline = time.monotonic() + 5.0
        while e.stats.clock_errors == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        t0 = e.sim_time_s
        while e.sim_time_s < t0 + 0.05 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert e.stats.clock_errors >= 1 and e.sim_time_s >= t0 + 0.05
    finally:
        e.stop()


def test_decoder_drops_a_frame_that_stops_arriving() -> None:
    d = PacketDecoder(frame_timeout_s=0.01)
    stray = HEADER + bytes([1, 0xA0, 0x0F, Instruction.WRITE])           # claims LEN 4000
    ping = encode_instruction(1, Instruction.PING)
    assert d.feed(stray + ping, now=0.0) == []                            # swallowed, as on a real servo
    out = d.feed(ping, now=0.05)
    assert [getattr(p, "instruction", None) for p in out] == [None, Instruction.PING]
    assert d.stale_frames == 1
    assert d.feed(stray, now=1.0) == [] and d.feed(ping, now=1.005) == []  # within the timeout it waits


def _ping_after(port_name: str, payload: bytes, *, wait_s: float = 10.0) -> float:
    """Write ``payload`` raw on the pty without reading anything back, then ping id 1 until it
    answers; returns the seconds from the payload to the answer (generous bound in the test)."""
    fd = os.open(port_name, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        view = memoryview(payload)
        t0 = time.monotonic()
        while view and time.monotonic() - t0 < wait_s:
            try:
                view = view[os.write(fd, view):]
            except BlockingIOError:
                time.sleep(0.001)
    finally:
        os.close(fd)
    port = PortHandler(port_name)
    assert port.openPort()
    ph = PacketHandler(2.0)
    try:
        while time.monotonic() - t0 < wait_s:
            _, result, _ = ph.ping(port, 1)
            if result == COMM_SUCCESS:
                return time.monotonic() - t0
        raise AssertionError(f"no ping answer within {wait_s} s")
    finally:
        port.closePort()


HOSTILE = {
    "garbage": bytes(range(256)) * 16,
    "stray header": HEADER + bytes([1, 0xA0, 0x0F, Instruction.WRITE]),
    "amplifying sync read": sync_read(bytes([BROADCAST_ID] * 4000), Reg.MODEL_NUMBER.address, 600),
    "huge bulk reads": encode_instruction(BROADCAST_ID, Instruction.BULK_READ, b"".join(
        struct.pack("<BHH", i, 0, 146) for i in range(1, 37)) * 20),
    "broadcast read flood": encode_instruction(BROADCAST_ID, Instruction.PING) * 200,
}


@pytest.mark.parametrize("name", list(HOSTILE))
def test_hostile_frames_never_block_the_emulator(emu, name: str) -> None:
    port = emu.start()
    elapsed = _ping_after(port, HOSTILE[name])
    assert elapsed < 10.0
    assert emu.stats.bytes_out < 2_000_000, "a request must not produce megabytes of replies"
