"""Protocol 2.0 codec against the worked packets of the reference (section 2.5) and the e-Manual."""

from __future__ import annotations

import itertools
import random
import struct

import pytest

from drivers.dynamixel.protocol import (
    ALERT_BIT,
    BadPacket,
    ErrorNumber,
    Instruction,
    Packet,
    PacketDecoder,
    add_stuffing,
    crc16,
    encode_instruction,
    encode_status,
    remove_stuffing,
)


def h(text: str) -> bytes:
    return bytes.fromhex(text)


def test_crc_check_value():
    assert crc16(b"123456789") == 0xFEE8
    assert crc16(b"") == 0


def test_crc_can_be_continued():
    data = b"\xff\xff\xfd\x00\x01\x03\x00\x01"
    assert crc16(data[4:], crc16(data[:4])) == crc16(data)


@pytest.mark.parametrize(
    ("packet", "built"),
    [
        # e-Manual PING example; the reference's PING reply (model 321, fw 41).
        ("FF FF FD 00 01 03 00 01 19 4E", lambda: encode_instruction(1, Instruction.PING)),
        ("FF FF FD 00 01 07 00 55 00 41 01 29 2B 46", lambda: encode_status(1, 0, bytes((0x41, 0x01, 41)))),
        # e-Manual PING status example (model 1030, fw 38): CRC 65 5D.
        ("FF FF FD 00 01 07 00 55 00 06 04 26 65 5D", lambda: encode_status(1, 0, bytes((0x06, 0x04, 0x26)))),
        # Reference SYNC_WRITE Goal Position(116,4): id1=2048, id2=1024.
        ("FF FF FD 00 FE 11 00 83 74 00 04 00 01 00 08 00 00 02 00 04 00 00 98 4C",
         lambda: encode_instruction(0xFE, Instruction.SYNC_WRITE, struct.pack("<HHB", 116, 4, 1)
                                    + struct.pack("<i", 2048) + b"\x02" + struct.pack("<i", 1024))),
        # e-Manual SYNC_WRITE example (id1=150, id2=170): CRC 82 87.
        ("FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87",
         lambda: encode_instruction(0xFE, Instruction.SYNC_WRITE, struct.pack("<HHB", 116, 4, 1)
                                    + struct.pack("<i", 150) + b"\x02" + struct.pack("<i", 170))),
        # Reference SYNC_READ 126..146 (21 bytes) of ids 1, 2.
        ("FF FF FD 00 FE 09 00 82 7E 00 15 00 01 02 3E 1E",
         lambda: encode_instruction(0xFE, Instruction.SYNC_READ, struct.pack("<HHBB", 126, 21, 1, 2))),
        # e-Manual READ status example (Present Position 166): CRC 8C C0.
        ("FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0", lambda: encode_status(1, 0, struct.pack("<i", 166))),
    ],
)
def test_worked_packets(packet, built):
    assert built() == h(packet)
    (pkt,) = PacketDecoder().feed(h(packet))
    assert isinstance(pkt, Packet)
    assert pkt.wire_length == len(h(packet))


def test_stuffing_of_the_header_pattern():
    assert add_stuffing(b"\xff\xff\xfd") == b"\xff\xff\xfd\xfd"
    assert add_stuffing(b"\x01\xff\xff\xfd\x00") == b"\x01\xff\xff\xfd\xfd\x00"
    assert add_stuffing(b"\xff\xff\xff\xfd") == b"\xff\xff\xff\xfd\xfd"
    assert add_stuffing(b"\xff\xfd\xff\xff") == b"\xff\xfd\xff\xff"  # no full pattern
    assert remove_stuffing(b"\xff\xff\xfd\xfd\xff\xff\xfd\xfd") == b"\xff\xff\xfd\xff\xff\xfd"


def test_stuffing_round_trips_every_short_payload():
    for n in range(0, 7):
        for payload in itertools.product(b"\xff\xfd\x00", repeat=n):
            data = bytes(payload)
            stuffed = add_stuffing(data)
            assert remove_stuffing(stuffed) == data
            # After stuffing no FF FF FD is followed by anything but FD.
            for i in range(len(stuffed) - 3):
                if stuffed[i:i + 3] == b"\xff\xff\xfd":
                    assert stuffed[i + 3] == 0xFD


def test_status_with_header_pattern_is_stuffed_and_decodes_back():
    data = b"\xff\xff\xff\xff\xfd\xff\xff\xff"  # Present Velocity -1, Present Position 0xFFFFFFFD
    pkt = encode_status(5, 0, data)
    # LEN counts the inserted FD: 4 (inst, err, crc) + 8 data + 1 stuffing byte.
    assert pkt[5] | (pkt[6] << 8) == 4 + len(data) + 1
    assert b"\xff\xff\xfd\xfd" in pkt
    (dec,) = PacketDecoder().feed(pkt)
    assert dec.is_status and dec.id == 5 and dec.error == 0 and dec.params == data and dec.stuffed


def test_decoder_accepts_unstuffed_request_as_the_sdk_sends_it():
    # dynamixel-sdk 4.1.0 sends WRITE Goal Position bytes FF FF FD 00 without stuffing
    # (reference section 2.2: "FF FF FD 00 01 09 00 03 74 00 FF FF FD 00 C9 07").
    raw = h("FF FF FD 00 01 09 00 03 74 00 FF FF FD 00 C9 07")
    (pkt,) = PacketDecoder().feed(raw)
    assert isinstance(pkt, Packet)
    assert pkt.instruction == Instruction.WRITE and pkt.params == h("74 00 FF FF FD 00")


def test_decoder_on_single_byte_chunks_and_back_to_back_packets():
    stream = (encode_instruction(1, Instruction.PING) + encode_status(2, 0x80 | ErrorNumber.ACCESS)
              + encode_instruction(0xFE, Instruction.SYNC_READ, struct.pack("<HHBBB", 132, 4, 1, 2, 3)))
    dec = PacketDecoder()
    out = []
    for b in stream:
        out += dec.feed(bytes((b,)))
    assert [type(p) for p in out] == [Packet, Packet, Packet]
    assert out[0].id == 1 and out[0].instruction == Instruction.PING and out[0].params == b""
    assert out[1].error == ALERT_BIT | ErrorNumber.ACCESS
    assert out[2].params[4:] == b"\x01\x02\x03"
    assert dec.pending() == 0
    again = PacketDecoder().feed(stream)
    assert [(p.id, p.instruction, p.params) for p in again] == [(p.id, p.instruction, p.params) for p in out]


def test_decoder_reports_garbage_and_resynchronises():
    ping = encode_instruction(3, Instruction.PING)
    out = PacketDecoder().feed(b"\x00\x13\xff\x55" + ping)
    assert isinstance(out[0], BadPacket) and out[0].kind == "garbage"
    assert out[0].data == b"\x00\x13\xff\x55"
    assert isinstance(out[-1], Packet) and out[-1].id == 3


def test_decoder_does_not_take_stuffed_bytes_for_a_header():
    dec = PacketDecoder()
    out = dec.feed(b"\xff\xff\xfd\xfd\x01\x02" + encode_instruction(4, Instruction.PING))
    assert [p.id for p in out if isinstance(p, Packet)] == [4]


def test_decoder_reports_bad_crc_with_the_claimed_id_and_continues():
    bad = bytearray(encode_instruction(7, Instruction.READ, struct.pack("<HH", 132, 4)))
    bad[-1] ^= 0x01
    good = encode_instruction(8, Instruction.PING)
    dec = PacketDecoder()
    out = dec.feed(bytes(bad) + good)
    assert isinstance(out[0], BadPacket) and out[0].kind == "crc"
    assert out[0].id == 7 and out[0].instruction == Instruction.READ
    assert isinstance(out[1], Packet) and out[1].id == 8
    assert dec.crc_errors == 1


def test_decoder_waits_for_the_rest_of_a_frame():
    pkt = encode_status(1, 0, bytes(range(20)))
    dec = PacketDecoder()
    assert dec.feed(pkt[:10]) == []
    assert dec.pending() == 10
    (p,) = dec.feed(pkt[10:])
    assert p.params == bytes(range(20))


def test_random_packets_round_trip():
    rng = random.Random(3)
    dec = PacketDecoder()
    for _ in range(300):
        params = bytes(rng.choice((0x00, 0xFD, 0xFF, rng.randrange(256))) for _ in range(rng.randrange(30)))
        dxl_id = rng.randrange(253)
        if rng.random() < 0.5:
            (p,) = dec.feed(encode_status(dxl_id, 0, params))
            assert p.is_status and p.error == 0
        else:
            (p,) = dec.feed(encode_instruction(dxl_id, Instruction.WRITE, params))
            assert p.instruction == Instruction.WRITE
        assert p.id == dxl_id and p.params == params


def test_encoders_refuse_bad_arguments():
    with pytest.raises(ValueError, match="servo id"):
        encode_instruction(300, Instruction.PING)
    with pytest.raises(ValueError, match="error byte"):
        encode_status(1, 256)
