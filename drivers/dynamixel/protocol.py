"""Dynamixel Protocol 2.0 packet codec, written from the ROBOTIS e-Manual (protocol2 page).

Frame layout (all multi-byte fields little-endian)::

    Instruction: FF FF FD 00 | ID | LEN_L LEN_H | INST | P1 .. Pn | CRC_L CRC_H
    Status:      FF FF FD 00 | ID | LEN_L LEN_H | 0x55 | ERR | P1 .. Pn | CRC_L CRC_H

LEN counts every byte after itself (instruction, error, parameters after stuffing, CRC).
Byte stuffing: inside INST..last parameter, every ``FF FF FD`` is followed by an extra ``FD``;
the CRC covers the stuffed bytes. dynamixel-sdk 4.1.0 never stuffs what it sends (reference
section 2.2), so :class:`PacketDecoder` accepts both forms.

This module knows nothing of servos or control tables; the emulator and tools build on it.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from enum import IntEnum

__all__ = [
    "ALERT_BIT",
    "BROADCAST_ID",
    "HEADER",
    "MAX_ID",
    "BadPacket",
    "ErrorNumber",
    "Instruction",
    "Packet",
    "PacketDecoder",
    "add_stuffing",
    "crc16",
    "encode_instruction",
    "encode_status",
    "remove_stuffing",
]

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
MAX_ID = 252
ALERT_BIT = 0x80
_PATTERN = b"\xff\xff\xfd"
#: Largest LEN the decoder accepts; longer candidates are treated as garbage (the SDK uses 1024
#: for status packets; a 36-servo bulk write of 21 bytes each needs about 900).
MAX_LENGTH = 4096


class Instruction(IntEnum):
    """Protocol 2.0 instruction codes (e-Manual protocol2, Instruction Details)."""

    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    FACTORY_RESET = 0x06
    REBOOT = 0x08
    CLEAR = 0x10
    STATUS = 0x55
    SYNC_READ = 0x82
    SYNC_WRITE = 0x83
    FAST_SYNC_READ = 0x8A
    BULK_READ = 0x92
    BULK_WRITE = 0x93
    FAST_BULK_READ = 0x9A


class ErrorNumber(IntEnum):
    """Bits 6..0 of a status packet's error byte; bit 7 is :data:`ALERT_BIT`."""

    RESULT_FAIL = 1
    INSTRUCTION = 2
    CRC = 3
    DATA_RANGE = 4
    DATA_LENGTH = 5
    DATA_LIMIT = 6
    ACCESS = 7


def _make_crc_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _make_crc_table()


def crc16(data: bytes | bytearray | memoryview, crc: int = 0) -> int:
    """CRC-16 of Protocol 2.0: polynomial 0x8005, initial value 0, MSB first, no final XOR.

    ``crc16(b"123456789") == 0xFEE8``. Pass ``crc`` to continue a running CRC.
    """
    table = _CRC_TABLE
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ table[((crc >> 8) ^ b) & 0xFF]
    return crc


def add_stuffing(payload: bytes | bytearray) -> bytes:
    """Insert ``FD`` after every ``FF FF FD`` of the INST..parameters span."""
    out = bytearray()
    run = 0  # how much of FF FF FD has just been seen
    for b in payload:
        out.append(b)
        if run == 2 and b == 0xFD:
            out.append(0xFD)
            run = 0
        elif b == 0xFF:
            run = 2 if run >= 1 else 1
        else:
            run = 0
    return bytes(out)


def remove_stuffing(payload: bytes | bytearray) -> bytes:
    """Drop the ``FD`` that follows every ``FF FF FD`` (inverse of :func:`add_stuffing`)."""
    out = bytearray()
    run = 0
    skip = False
    for b in payload:
        if skip:
            skip = False
            if b == 0xFD:
                run = 0
                continue
            # Not a stuffed byte (the sender did not stuff): keep it.
        out.append(b)
        if run == 2 and b == 0xFD:
            skip = True
            run = 0
        elif b == 0xFF:
            run = 2 if run >= 1 else 1
        else:
            run = 0
    return bytes(out)


def _frame(dxl_id: int, body: bytes) -> bytes:
    if isinstance(dxl_id, bool) or not isinstance(dxl_id, int) or not (0 <= dxl_id <= MAX_ID or dxl_id == BROADCAST_ID):
        raise ValueError(f"servo id must be 0..{MAX_ID} or {BROADCAST_ID} (broadcast), got {dxl_id!r}")
    stuffed = add_stuffing(body)
    length = len(stuffed) + 2
    head = HEADER + bytes((dxl_id, length & 0xFF, length >> 8))
    pkt = head + stuffed
    crc = crc16(pkt)
    return pkt + bytes((crc & 0xFF, crc >> 8))


def encode_instruction(dxl_id: int, instruction: int, params: bytes | bytearray | Iterable[int] = b"") -> bytes:
    """An instruction packet, byte-stuffed as the spec requires (0x55 is a status: use encode_status)."""
    inst = int(instruction)
    if not 0 <= inst <= 0xFF or inst == Instruction.STATUS:
        raise ValueError(f"instruction must be a byte other than 0x55 (status), got {instruction!r}")
    return _frame(dxl_id, bytes((inst,)) + bytes(params))


def encode_status(dxl_id: int, error: int, params: bytes | bytearray | Iterable[int] = b"") -> bytes:
    """A status packet (instruction 0x55), always byte-stuffed."""
    if not 0 <= error <= 0xFF:
        raise ValueError(f"error byte must be 0..255, got {error}")
    return _frame(dxl_id, bytes((Instruction.STATUS, error)) + bytes(params))


@dataclass(frozen=True)
class Packet:
    """One decoded packet. For a status packet ``error`` is the error byte, else None.

    ``params`` are de-stuffed; ``raw_params`` are the bytes as they came off the wire (they differ
    only when the packet contained ``FF FF FD FD``). ``stuffed`` tells whether de-stuffing removed
    anything.
    """

    id: int
    instruction: int
    params: bytes
    error: int | None = None
    raw_params: bytes = b""
    stuffed: bool = False
    wire_length: int = 0

    @property
    def is_status(self) -> bool:
        return self.instruction == Instruction.STATUS


@dataclass(frozen=True)
class BadPacket:
    """Bytes that did not decode: ``kind`` is "crc" (a frame whose CRC is wrong; ``id`` and
    ``instruction`` are what the frame claimed) or "garbage" (bytes outside any frame)."""

    kind: str
    data: bytes
    id: int | None = None
    instruction: int | None = None


@dataclass
class PacketDecoder:
    """Incremental decoder: feed arbitrary byte chunks, get whole packets back in order.

    ``for item in decoder.feed(chunk): ...`` yields :class:`Packet` or :class:`BadPacket`.
    Header search skips ``FF FF FD FD`` (a stuffed sequence, not a header) and rejects candidates
    whose reserved byte is not 0 or whose LEN is out of range. A frame whose CRC is wrong is
    consumed by its LEN and reported; resynchronisation happens on the next header.

    ``frame_timeout_s`` (with ``feed(chunk, now=...)``): bytes held for an incomplete frame for
    longer than this are dropped as garbage before the next chunk is decoded, as the firmware
    drops a packet that stops arriving. Without it, one stray header claiming a large LEN would
    swallow the valid requests after it.
    """

    max_length: int = MAX_LENGTH
    frame_timeout_s: float | None = None
    _buf: bytearray = field(default_factory=bytearray, repr=False)
    _pending_since: float | None = field(default=None, repr=False)
    crc_errors: int = 0
    garbage_bytes: int = 0
    stale_frames: int = 0

    def pending(self) -> int:
        """Bytes held back waiting for the rest of a frame."""
        return len(self._buf)

    def reset(self) -> None:
        self._buf.clear()
        self._pending_since = None

    def feed(self, chunk: bytes | bytearray, now: float | None = None) -> list[Packet | BadPacket]:
        """Decode what ``chunk`` completes; ``now`` [s, any monotonic clock] enables the frame timeout."""
        out: list[Packet | BadPacket] = []
        if (now is not None and self.frame_timeout_s is not None and self._buf
                and self._pending_since is not None and now - self._pending_since > self.frame_timeout_s):
            self.stale_frames += 1
            out.append(self._garbage(len(self._buf)))
        before = len(self._buf)
        self._buf.extend(chunk)
        out.extend(self._drain())
        consumed = before + len(chunk) - len(self._buf)
        if not self._buf:
            self._pending_since = None
        elif before == 0 or consumed > 0:         # what is held now started in this chunk
            self._pending_since = now
        return out

    def _garbage(self, n: int) -> BadPacket:
        data = bytes(self._buf[:n])
        del self._buf[:n]
        self.garbage_bytes += n
        return BadPacket("garbage", data)

    def _drain(self) -> Iterator[Packet | BadPacket]:
        buf = self._buf
        while buf:
            i = buf.find(_PATTERN)
            if i < 0:
                # Keep a possible partial header (FF, FF FF) at the end.
                keep = 2 if buf.endswith(b"\xff\xff") else (1 if buf.endswith(b"\xff") else 0)
                if len(buf) > keep:
                    yield self._garbage(len(buf) - keep)
                return
            if i > 0:
                yield self._garbage(i)
                continue
            if len(buf) < 7:
                return
            if buf[3] == 0xFD or buf[3] != 0x00:
                # FF FF FD FD is stuffing inside a packet; a non-zero reserved byte is no header.
                yield self._garbage(1)
                continue
            dxl_id = buf[4]
            length = buf[5] | (buf[6] << 8)
            if dxl_id in (0xFD, 0xFF) or length < 3 or length > self.max_length:
                yield self._garbage(1)
                continue
            total = 7 + length
            if len(buf) < total:
                return
            frame = bytes(buf[:total])
            del buf[:total]
            crc_got = frame[-2] | (frame[-1] << 8)
            inst = frame[7]
            if crc16(frame[:-2]) != crc_got:
                self.crc_errors += 1
                yield BadPacket("crc", frame, id=dxl_id, instruction=inst)
                continue
            raw = frame[8:-2]
            params = remove_stuffing(raw) if _PATTERN in raw else raw
            error: int | None = None
            if inst == Instruction.STATUS:
                if not params:
                    yield BadPacket("garbage", frame, id=dxl_id, instruction=inst)
                    continue
                error = params[0]
                params = params[1:]
                raw = raw[1:]
            yield Packet(id=dxl_id, instruction=inst, params=bytes(params), error=error,
                         raw_params=bytes(raw), stuffed=len(params) != len(raw), wire_length=total)
