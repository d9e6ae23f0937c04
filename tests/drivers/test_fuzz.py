"""Property-based fuzzing (hypothesis) of the packet codec, the emulator's frame handler and the
file readers: whatever the bytes or the data, no exception escapes but the documented ones, the
decoder accounts for every byte, and a request never makes a servo answer twice.

Bounded by default (``SILVIA_FUZZ_EXAMPLES``, 150 examples per property); for a long campaign:
``SILVIA_FUZZ_EXAMPLES=20000 pytest tests/drivers/test_fuzz.py``.
"""

from __future__ import annotations

import copy
import math
import os
import struct

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drivers.dynamixel.protocol import BROADCAST_ID, MAX_ID, BadPacket, Instruction, Packet, PacketDecoder, crc16, encode_instruction
from drivers.emulator import emulator_for_robot
from silvia.errors import ConfigError
from silvia.robot import bundled_robot_path, robot_from_dict
from silvia.yamlio import parse_yaml_text

EXAMPLES = int(os.environ.get("SILVIA_FUZZ_EXAMPLES", "150"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow],
                derandomize=EXAMPLES <= 150)   # the default run is reproducible; a long one explores
_EMU = []


def emulator():
    """One emulator for the fuzz run, rebuilt when a fuzzed WRITE has moved a servo's ID (two
    servos on one ID both answer, as on a real bus, which is not what these properties test)."""
    if not _EMU or sorted(_EMU[0].servo(i).id for i in _EMU[0].servo_ids) != _EMU[0].servo_ids:
        _EMU[:] = [emulator_for_robot("silvia", realtime=False)]
    return _EMU[0]


ids = st.one_of(st.integers(0, MAX_ID), st.just(BROADCAST_ID))
instructions = st.sampled_from([int(i) for i in Instruction if i != Instruction.STATUS] + [0x00, 0x07, 0x99, 0xFF])
chunks = st.lists(st.binary(max_size=300), max_size=12)


@FUZZ
@given(chunks)
def test_decoder_accounts_for_every_byte_whatever_the_chunks(parts: list[bytes]) -> None:
    d = PacketDecoder()
    out = [item for part in parts for item in d.feed(part)]
    consumed = sum(len(i.data) if isinstance(i, BadPacket) else i.wire_length for i in out)
    assert consumed + d.pending() == sum(map(len, parts))


def test_encoders_refuse_reserved_ids_and_the_status_instruction() -> None:
    import pytest

    for bad in (0xFD, 0xFF, -1, 256):
        with pytest.raises(ValueError, match="servo id"):
            encode_instruction(bad, Instruction.PING)
    with pytest.raises(ValueError, match="0x55"):
        encode_instruction(1, Instruction.STATUS)


@FUZZ
@given(ids, instructions, st.binary(max_size=200), st.integers(1, 50))
def test_instruction_round_trips_through_any_chunking(dxl_id: int, inst: int, params: bytes, cut: int) -> None:
    pkt = encode_instruction(dxl_id, inst, params)
    d = PacketDecoder()
    out = [x for k in range(0, len(pkt), cut) for x in d.feed(pkt[k:k + cut])]
    assert len(out) == 1 and isinstance(out[0], Packet)
    assert (out[0].id, out[0].instruction, out[0].params) == (dxl_id, inst, params)
    assert crc16(pkt[:-2]) == struct.unpack("<H", pkt[-2:])[0]


def _replies(data: bytes) -> list[Packet]:
    out = PacketDecoder().feed(data)
    assert all(isinstance(p, Packet) and p.is_status for p in out), "the emulator sent a malformed reply"
    return out  # type: ignore[return-value]


@FUZZ
@given(st.binary(max_size=600))
def test_emulator_survives_arbitrary_bytes(data: bytes) -> None:
    emu = emulator()
    for p in _replies(emu.handle_bytes(data)):
        assert 0 <= p.id <= MAX_ID


@FUZZ
@given(ids, instructions, st.binary(max_size=400))
def test_a_request_never_makes_a_servo_answer_twice(dxl_id: int, inst: int, params: bytes) -> None:
    emu = emulator()
    replies = _replies(emu.handle_bytes(encode_instruction(dxl_id, inst, params)))
    answered = [p.id for p in replies]
    assert len(answered) == len(set(answered)) <= len(emu.servo_ids)
    if dxl_id != BROADCAST_ID:
        assert set(answered) <= {dxl_id}


@FUZZ
@given(st.lists(st.integers(0, 255), max_size=300), st.integers(0, 700), st.integers(0, 300))
def test_sync_read_lists_are_answered_once_per_listed_servo(listed: list[int], address: int, length: int) -> None:
    emu = emulator()
    pkt = encode_instruction(BROADCAST_ID, Instruction.SYNC_READ, struct.pack("<HH", address, length) + bytes(listed))
    answered = [p.id for p in _replies(emu.handle_bytes(pkt))]
    assert len(answered) == len(set(answered))
    assert set(answered) <= {i for i in listed if i <= MAX_ID}


@FUZZ
@given(st.text(max_size=400))
def test_yaml_loader_raises_only_config_errors(text: str) -> None:
    try:
        parse_yaml_text(text, source="fuzz.yaml")
    except ConfigError as e:
        assert str(e).startswith("fuzz.yaml")


yaml_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10**30, 10**30) | st.floats(allow_nan=True) | st.text(max_size=8),
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=6), kids, max_size=4),
    max_leaves=12)
_ROBOT = yaml.safe_load(bundled_robot_path("silvia").read_text())


def _paths(d, prefix=()):
    yield prefix
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield from _paths(v, prefix + (i,))


_ROBOT_PATHS = [p for p in _paths(_ROBOT) if p]


@FUZZ
@given(st.sampled_from(_ROBOT_PATHS), yaml_values)
def test_robot_validation_raises_only_config_errors(path: tuple, value: object) -> None:
    data = copy.deepcopy(_ROBOT)
    parent = data
    for k in path[:-1]:
        parent = parent[k]
    parent[path[-1]] = value
    try:
        robot = robot_from_dict(data, source="fuzz.yaml")
    except ConfigError as e:
        assert "fuzz.yaml" in str(e)
        return
    assert math.isfinite(robot.mass) and 0 < robot.mass <= 1000
