"""The Ruiyan hand protocol (docs/hands.md, "Protocol"): frames, payloads, reply bit field.

RS485 frame, 13 bytes:  A5 | id_lo | id_hi | 08 | 8 data bytes | sum
where sum = (sum of the 12 preceding bytes) & 0xFF.  Replies carry the motor
id + 0x100.  Multi-byte values are little-endian.  Over CAN the same 8 data
bytes travel in one frame with the 11-bit id.

Command data for instruction 0xAA: AA, position u16 (0..4095, 0 = open),
velocity u16 (0.001 stroke/s), current limit u16, 00.
Reply data: one 64-bit little-endian field: bits 0-7 instruction echo,
8-15 status, 16-27 position (u12), 28-39 velocity (s12), 40-51 current (s12),
52-63 fingertip pressure ADC (u12).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import IntEnum

HEADER = 0xA5
FRAME_LEN = 13
DATA_LEN = 8
REPLY_ID_OFFSET = 0x100
POSITION_MAX = 4095
# Fingertip pressure (reply bits 52-63): counts per newton. Not published by Ruiyan; our assumption, used by the
# emulators and by bridges that turn a contact force into a pressure reading (the simulated Shadow).
PRESSURE_COUNTS_PER_N = 400.0


class Instr(IntEnum):
    CONTROL = 0xAA      # position / velocity / current limit
    READ = 0xA0         # read motor info
    CLEAR_FAULT = 0xA5


class Status(IntEnum):
    OK = 0
    OVER_TEMPERATURE_WARNING = 1
    OVER_TEMPERATURE = 2
    UNDER_VOLTAGE = 3
    OVER_VOLTAGE = 4
    OVER_CURRENT = 5
    OVER_TORQUE = 6
    FUSE = 7
    STALL = 8
    DRIVER_FAULT = 9
    HALL_SENSOR = 10
    HOMING_NOT_DONE = 11
    NO_REPLY = 250      # ours: the motor did not answer this cycle


STATUS_TEXT = {
    0: "ok", 1: "over-temperature warning", 2: "over-temperature error", 3: "under-voltage",
    4: "over-voltage", 5: "over-current", 6: "over-torque", 7: "fuse", 8: "stall", 9: "driver fault",
    10: "hall sensor", 11: "homing not done", 250: "no reply",
}
# Statuses that mean "stop driving this motor until the fault is cleared".
FAULT_STATUSES = frozenset({2, 3, 4, 5, 6, 7, 8, 9, 10})


def checksum(data: bytes) -> int:
    return sum(data) & 0xFF


def frame(can_id: int, data: bytes) -> bytes:
    """A 13-byte RS485 frame around 8 data bytes."""
    if len(data) != DATA_LEN:
        raise ValueError("Ruiyan payloads are 8 bytes")
    body = bytes([HEADER, can_id & 0xFF, (can_id >> 8) & 0xFF, DATA_LEN]) + data
    return body + bytes([checksum(body)])


def control_payload(position: int, velocity: int, current_limit: int) -> bytes:
    """Instruction 0xAA: target position (0..4095), velocity (0.001 stroke/s), current limit (u16).

    Out-of-range values raise ValueError instead of being clamped or wrapped:
    the lab's `int(p * 4096)` gives 4096 for a fully closed finger, a word the
    protocol does not define (what the emulator does with it: docs/hands.md).
    """
    fields = {"position": (position, POSITION_MAX), "velocity": (velocity, 0xFFFF),
              "current limit": (current_limit, 0xFFFF)}
    for name, (value, top) in fields.items():
        if not 0 <= int(value) <= top:
            raise ValueError(f"Ruiyan {name} {value} outside 0..{top}")
    return struct.pack("<BHHHB", Instr.CONTROL, int(position), int(velocity), int(current_limit), 0)


def simple_payload(instr: Instr) -> bytes:
    """Instructions without arguments (0xA0 read, 0xA5 clear fault)."""
    return bytes([instr]) + bytes(7)


@dataclass(frozen=True)
class Reply:
    """A decoded motor reply."""

    motor: int
    instr: int
    status: int
    position: int       # 0..4095
    velocity: int       # signed counts
    current: int        # signed counts
    pressure: int       # 0..4095


def _signed12(v: int) -> int:
    return v - 0x1000 if v & 0x800 else v


def encode_reply_data(r: Reply) -> bytes:
    """The 8 data bytes of a reply (used by the emulator)."""
    value = (r.instr & 0xFF) | (r.status & 0xFF) << 8 | (r.position & 0xFFF) << 16 \
        | (r.velocity & 0xFFF) << 28 | (r.current & 0xFFF) << 40 | (r.pressure & 0xFFF) << 52
    return value.to_bytes(8, "little")


def decode_reply_data(motor: int, data: bytes) -> Reply:
    value = int.from_bytes(data, "little")
    return Reply(motor=motor, instr=value & 0xFF, status=(value >> 8) & 0xFF, position=(value >> 16) & 0xFFF,
                 velocity=_signed12((value >> 28) & 0xFFF), current=_signed12((value >> 40) & 0xFFF),
                 pressure=(value >> 52) & 0xFFF)


def reply_frame(r: Reply) -> bytes:
    return frame(r.motor + REPLY_ID_OFFSET, encode_reply_data(r))


def parse_frame(buf: bytes) -> tuple[int, bytes] | None:
    """(can_id, data) of a well-formed 13-byte frame, else None."""
    if len(buf) != FRAME_LEN or buf[0] != HEADER or buf[3] != DATA_LEN or checksum(buf[:12]) != buf[12]:
        return None
    return buf[1] | (buf[2] << 8), bytes(buf[4:12])


class FrameScanner:
    """Finds frames in a byte stream, resynchronising on lost or garbled bytes.

    It never splits blindly every 13 bytes: it looks for the header, checks
    the length byte and the checksum, and on a bad candidate skips one byte
    and looks again.  Skipped bytes are counted.
    """

    def __init__(self) -> None:
        self.buffer = bytearray()
        self.skipped = 0
        self.bad_checksums = 0

    def feed(self, data: bytes) -> list[tuple[int, bytes]]:
        self.buffer += data
        out: list[tuple[int, bytes]] = []
        buf = self.buffer
        while len(buf) >= FRAME_LEN:
            start = buf.find(HEADER)
            if start < 0:
                self.skipped += len(buf)
                buf.clear()
                break
            if start:
                self.skipped += start
                del buf[:start]
                continue
            if len(buf) < FRAME_LEN:
                break
            parsed = parse_frame(bytes(buf[:FRAME_LEN]))
            if parsed is None:
                if buf[3] == DATA_LEN:
                    self.bad_checksums += 1
                self.skipped += 1
                del buf[:1]
                continue
            out.append(parsed)
            del buf[:FRAME_LEN]
        return out
