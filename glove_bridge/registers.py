"""The CDF control board's register map, as data (docs/glove.md, "Cycle" and "Board quirks").

One table says, for every address the released firmware handles, which
function code reaches it and how long the reply is.  Both the driver and the
emulator read it, so the two cannot disagree about the wire.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

from cdf_fabric.caps import LRA_OFF_WORD

SLAVE_ADDRESS = 0x01
DEFAULT_BAUD = 500_000
WORD_OFFSET = 500          # every position word is reported as value - zero + 500
SERVO_TICKS_PER_TURN = 4096
ADC_COUNTS_PER_TURN = 4096  # 12-bit potentiometer ADC over a full turn (0.0879 deg / count)
LRA_OFF = LRA_OFF_WORD      # (mode 0xFF, gain 0xFF) as one register word; defined by the core


class Fn(IntEnum):
    READ_HOLDING = 0x03
    WRITE_SINGLE = 0x06
    WRITE_MULTIPLE = 0x10


class Reg(IntEnum):
    POSITIONS = 0x0001      # 21 words
    SERVO_TARGETS = 0x0002  # write 5 words
    SERVO_SPEED = 0x0003    # 5 words, always 0 in the released firmware
    SERVO_CURRENT = 0x0005  # 5 words, always 0
    SERVO_LOAD = 0x0006     # 5 words, always 0
    BEEP = 0x0010
    ZERO_CALIBRATION = 0x0020
    TORQUE = 0x0045         # write 10 registers, even ones used
    SERVO_RAW = 0x0080      # 11 words: (raw position, load) x 5, raw ADC
    LRA = 0x00B0            # write 6 registers (mode byte, gain byte)
    CALIB_STATUS = 0x00C0   # declared in firmware, NOT handled: silence
    CALIB_VALUES = 0x00C1   # declared in firmware, NOT handled: silence


@dataclass(frozen=True)
class ReadSpec:
    words: int  # fixed reply length in words, whatever count was asked


READS: dict[int, ReadSpec] = {
    Reg.POSITIONS: ReadSpec(21),
    Reg.SERVO_SPEED: ReadSpec(5),
    Reg.SERVO_CURRENT: ReadSpec(5),
    Reg.SERVO_LOAD: ReadSpec(5),
    Reg.SERVO_RAW: ReadSpec(11),
}

# Write-multiple addresses with a required register count (other counts: silence).
WRITE_MULTIPLE_COUNTS: dict[int, int] = {
    Reg.SERVO_TARGETS: 5,
    Reg.TORQUE: 10,
    Reg.LRA: 6,
}

# Layout of the 21 position words: per finger, the servo word then its channels.
# (word index, finger, channel name); channel "servo" is the servo position.
FINGER_WORDS: dict[str, tuple[int, ...]] = {
    "thumb": (0, 1, 2, 3, 4),
    "index": (5, 6, 7, 8),
    "middle": (9, 10, 11, 12),
    "ring": (13, 14, 15, 16),
    "pinky": (17, 18, 19, 20),
}
SERVO_WORDS: tuple[int, ...] = (0, 5, 9, 13, 17)
CHANNEL_NAMES = ("A", "B", "C", "D")
# Potentiometer words in board order with their channel letter.
POT_WORDS: tuple[tuple[int, str, str], ...] = tuple(
    (w, finger, CHANNEL_NAMES[i]) for finger, words in FINGER_WORDS.items() for i, w in enumerate(words[1:])
)
# Channel B of every finger is wired inverted: the board reports zero - raw + 500.
INVERTED_WORDS: frozenset[int] = frozenset(w for w, _, ch in POT_WORDS if ch == "B")


def line_time_s(n_bytes: int, baud: int) -> float:
    """Time n bytes take on an 8N1 line (10 bits per byte)."""
    return n_bytes * 10.0 / baud


def signed_offset_word(word: int) -> int:
    """Undo the +500 offset and the modulo-65536 wrap: a board word -> signed counts."""
    value = (word - WORD_OFFSET) & 0xFFFF
    return value - 0x10000 if value >= 0x8000 else value


def encode_offset_word(delta: int) -> int:
    """Signed counts -> the word the board reports (delta + 500, modulo 65536)."""
    return (delta + WORD_OFFSET) & 0xFFFF
