"""Modbus RTU frames as the CDF board speaks them.

CRC-16 comes from pymodbus's RTU framer (init 0xFFFF, poly 0xA001, low byte
first on the wire).  Framing is our own because the board is not a standard
slave: read replies have a fixed length per address whatever count was
asked, and errors are never answered (no exception responses).
"""

from __future__ import annotations

import struct

from pymodbus.framer.rtu import FramerRTU

from .registers import SLAVE_ADDRESS, Fn


def crc16(data: bytes) -> bytes:
    """Modbus CRC of data, as the two bytes that go on the wire (low byte first)."""
    return FramerRTU.compute_CRC(data).to_bytes(2, "big")


def with_crc(body: bytes) -> bytes:
    return body + crc16(body)


def crc_ok(frame: bytes) -> bool:
    return len(frame) >= 4 and crc16(frame[:-2]) == frame[-2:]


def read_request(address: int, count: int, slave: int = SLAVE_ADDRESS) -> bytes:
    """FC 0x03 request (8 bytes)."""
    return with_crc(struct.pack(">BBHH", slave, Fn.READ_HOLDING, address, count))


def write_single_request(address: int, value: int, slave: int = SLAVE_ADDRESS) -> bytes:
    """FC 0x06 request (8 bytes); the reply is its echo."""
    return with_crc(struct.pack(">BBHH", slave, Fn.WRITE_SINGLE, address, value & 0xFFFF))


def write_multiple_request(address: int, values: list[int], slave: int = SLAVE_ADDRESS) -> bytes:
    """FC 0x10 request: address, register count, byte count, big-endian words."""
    body = struct.pack(">BBHHB", slave, Fn.WRITE_MULTIPLE, address, len(values), 2 * len(values))
    body += b"".join(struct.pack(">H", v & 0xFFFF) for v in values)
    return with_crc(body)


def read_reply(words: list[int], slave: int = SLAVE_ADDRESS) -> bytes:
    """FC 0x03 reply: slave, fc, byte count, words, CRC."""
    body = struct.pack(">BBB", slave, Fn.READ_HOLDING, 2 * len(words))
    body += b"".join(struct.pack(">H", w & 0xFFFF) for w in words)
    return with_crc(body)


def write_multiple_reply(address: int, count: int, slave: int = SLAVE_ADDRESS) -> bytes:
    """FC 0x10 reply: the 8-byte echo of address and count."""
    return with_crc(struct.pack(">BBHH", slave, Fn.WRITE_MULTIPLE, address, count))


def read_reply_length(words: int) -> int:
    return 5 + 2 * words


def parse_read_reply(frame: bytes, words: int, slave: int = SLAVE_ADDRESS) -> list[int]:
    """Check a read reply of `words` words and return them; ValueError says what is wrong."""
    if len(frame) != read_reply_length(words):
        raise ValueError(f"reply is {len(frame)} bytes, expected {read_reply_length(words)}")
    if not crc_ok(frame):
        raise ValueError("bad CRC")
    if frame[0] != slave or frame[1] != Fn.READ_HOLDING or frame[2] != 2 * words:
        raise ValueError(f"unexpected header {frame[:3].hex(' ')}")
    return list(struct.unpack(f">{words}H", frame[3:-2]))


def request_length(buffer: bytes) -> int | None:
    """Length of the request at the start of buffer if its function code fixes it, else None.

    Used by the emulator to cut frames as soon as they are complete; an unknown
    function code has no known length and is cut by the inter-frame gap.
    """
    if len(buffer) < 2:
        return None
    fc = buffer[1]
    if fc in (Fn.READ_HOLDING, Fn.WRITE_SINGLE):
        return 8
    if fc == Fn.WRITE_MULTIPLE:
        if len(buffer) < 7:
            return None
        return 9 + buffer[6]
    return None
