"""The released CDF board firmware as a pure state machine: request bytes in, reply bytes (or silence) out.

Behaviour reproduced from the released firmware (docs/glove.md, "Board quirks"):
- FC 0x03 / 0x06 / 0x10 only; never an exception response.  Silence for a
  frame shorter than 6 bytes, a bad CRC, another slave address, an unknown
  function code, an unhandled read address (0x00C0, 0x00C1, ...), a write
  whose byte count is not twice its register count, or a wrong register
  count at 0x0002 / 0x0045 / 0x00B0.
- Reads answer a fixed length per address, whatever count was asked.
- Position words: normal channel raw - zero + 500, inverted channel (B)
  zero - raw + 500, servo pos - servo_zero + 500, all modulo 65536.
- Servo words refresh at 50 Hz (the board polls its servos every 20 ms);
  potentiometer channels are live.
- 0x0020 zero calibration captures the current pose (average of several
  ADC samples) for all 21 channels.
- 0x0002 sets raw servo targets (no zero offset), torque on, position mode;
  0x0045 takes PWM torque from the even registers, 0 = torque off;
  0x00B0 stores six (mode, gain) LRA words.  Other FC 0x10 addresses are
  acknowledged without action.
Inferred (not stated by the sources): FC 0x06 to an address other than
0x0010 / 0x0020 is silent.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

import numpy as np

from cdf_fabric.joints import FINGERS

from ..registers import (
    INVERTED_WORDS,
    LRA_OFF,
    POT_WORDS,
    READS,
    SERVO_WORDS,
    SLAVE_ADDRESS,
    WORD_OFFSET,
    WRITE_MULTIPLE_COUNTS,
    Fn,
    Reg,
)
from ..rtu import crc_ok, read_reply, write_multiple_reply
from .operator_hand import OperatorHand

ADC_MAX = 4095
SERVO_POLL_S = 0.020


@dataclass
class ServoModel:
    """One Feetech HLS3606M behind the board: position mode with a speed limit, or limp."""

    position: float = 2048.0        # raw ticks
    target: float = 2048.0
    torque_on: bool = False
    pwm: int = 0
    speed_ticks_s: float = 4000.0   # about 350 deg/s

    def step(self, dt: float, backdrive_to: float) -> None:
        if self.torque_on:
            step = self.speed_ticks_s * dt
            self.position += max(-step, min(step, self.target - self.position))
        else:
            # Limp: the finger pulls the cable and back-drives the flange to where the cable is taut.
            self.position = backdrive_to


@dataclass
class FirmwareConfig:
    """Board emulator settings: slave address, ADC base values, factory zero error."""

    slave: int = SLAVE_ADDRESS
    base_raw_normal: int = 600      # raw ADC of a normal channel in the flat pose
    base_raw_inverted: int = 3600   # raw ADC of an inverted channel in the flat pose
    servo_home: int = 2048
    zero_error_counts: float = 0.0  # random error of the zeros stored in flash at boot
    zero_samples: int = 16
    seed: int = 7
    servo_speed_ticks_s: float = 4000.0
    cable_r_s_mm: float = 10.0      # true servo flange radius (what `cdf calibrate cable` must find)


@dataclass
class FirmwareCounters:
    requests: int = 0
    replies: int = 0
    silent: dict[str, int] = field(default_factory=dict)

    def silence(self, why: str) -> None:
        self.silent[why] = self.silent.get(why, 0) + 1


class BoardFirmware:
    """State of one CDF board and its answer to each request frame."""

    def __init__(self, hand: OperatorHand, cfg: FirmwareConfig | None = None):
        self.cfg = cfg = cfg or FirmwareConfig()
        self.hand = hand
        self.counters = FirmwareCounters()
        self._rng = np.random.default_rng(cfg.seed)
        self.servos = [ServoModel(position=cfg.servo_home, target=cfg.servo_home,
                                  speed_ticks_s=cfg.servo_speed_ticks_s) for _ in FINGERS]
        self.lra = [LRA_OFF] * 6
        self.beep = False
        self.zero_calibrations = 0
        self.write_log: list[tuple[float, int, list[int]]] = []   # (time, address, values) of FC 0x10
        self._now = 0.0
        err = self._rng.normal(0.0, cfg.zero_error_counts, 21) if cfg.zero_error_counts else np.zeros(21)
        # plain floats: numpy scalars would cost more than the arithmetic on every read
        self.zeros = [0.0] * 21
        for w, _, _ in POT_WORDS:
            self.zeros[w] = float(self._base(w) + err[w])
        for w in SERVO_WORDS:
            self.zeros[w] = float(cfg.servo_home + err[w])
        self._pots = tuple((w, w in INVERTED_WORDS, float(self._base(w))) for w, _, _ in POT_WORDS)
        self._servo_snapshot = [s.position for s in self.servos]
        self._last_poll = -1.0

    def _base(self, word: int) -> float:
        return self.cfg.base_raw_inverted if word in INVERTED_WORDS else self.cfg.base_raw_normal

    # physics ---------------------------------------------------------------
    def advance(self, now: float) -> None:
        """Move the servos to time `now` (s) and refresh the 50 Hz servo snapshot."""
        dt = max(0.0, now - self._now)
        if dt > 0:
            # a back-driven cable is taut
            taut = self.hand.physics.servo_backdrive_ticks(self.hand.joints(now), self.cfg.cable_r_s_mm)
            for i, servo in enumerate(self.servos):
                servo.step(dt, self.zeros[SERVO_WORDS[i]] + taut[i])
        self._now = now
        if now - self._last_poll >= SERVO_POLL_S:
            self._servo_snapshot = [s.position for s in self.servos]
            self._last_poll = now

    def raw_adc(self, now: float) -> dict[int, float]:
        """Raw 12-bit ADC value per potentiometer word at time `now`."""
        counts = self.hand.counts(now)
        top = float(ADC_MAX)
        return {w: min(top, max(0.0, base - counts[w] if inverted else base + counts[w]))
                for w, inverted, base in self._pots}

    def position_words(self, now: float) -> list[int]:
        raw = self.raw_adc(now)
        zeros = self.zeros
        words = [0] * 21
        for w, inverted, _ in self._pots:
            delta = zeros[w] - raw[w] if inverted else raw[w] - zeros[w]
            words[w] = round(delta + WORD_OFFSET) & 0xFFFF
        for i, w in enumerate(SERVO_WORDS):
            words[w] = int(round(self._servo_snapshot[i] - self.zeros[w] + WORD_OFFSET)) & 0xFFFF
        return words

    # protocol --------------------------------------------------------------
    def handle(self, frame: bytes, now: float) -> bytes | None:
        """The reply to one request frame at time `now`, or None for silence."""
        self.counters.requests += 1
        reply = self._dispatch(frame, now)
        if reply is not None:
            self.counters.replies += 1
        return reply

    def _dispatch(self, frame: bytes, now: float) -> bytes | None:
        c = self.counters
        if len(frame) < 6:
            return c.silence("short")
        if not crc_ok(frame):
            return c.silence("crc")
        if frame[0] != self.cfg.slave:
            return c.silence("slave")
        fc = frame[1]
        if fc != Fn.READ_HOLDING or now - self._last_poll >= SERVO_POLL_S:
            # reads between two servo polls see the same snapshot: the servos need not move for them
            self.advance(now)
        if fc == Fn.READ_HOLDING and len(frame) == 8:
            address, _count_ignored = struct.unpack(">HH", frame[2:6])
            return self._read(address, now)
        if fc == Fn.WRITE_SINGLE and len(frame) == 8:
            address, value = struct.unpack(">HH", frame[2:6])
            return self._write_single(address, value, frame, now)
        if fc == Fn.WRITE_MULTIPLE and len(frame) >= 9:
            address, count, nbytes = struct.unpack(">HHB", frame[2:7])
            data = frame[7:-2]
            if nbytes != 2 * count or len(data) != nbytes:
                return c.silence("byte_count")
            values = list(struct.unpack(f">{count}H", data))
            return self._write_multiple(address, values, now)
        return c.silence("function")

    def _read(self, address: int, now: float) -> bytes | None:
        spec = READS.get(address)
        if spec is None:
            return self.counters.silence("read_address")
        if address == Reg.POSITIONS:
            return read_reply(self.position_words(now), self.cfg.slave)
        if address == Reg.SERVO_RAW:
            words: list[int] = []
            for s in self._servo_snapshot:
                words += [int(round(s)) & 0xFFFF, 0]
            words.append(int(round(self.raw_adc(now)[1])))
            return read_reply(words, self.cfg.slave)
        return read_reply([0] * spec.words, self.cfg.slave)   # speed / current / load: always 0

    def _write_single(self, address: int, value: int, frame: bytes, now: float) -> bytes | None:
        if address == Reg.BEEP:
            self.beep = value != 0
        elif address == Reg.ZERO_CALIBRATION:
            self._zero_calibrate(now)
        else:
            return self.counters.silence("write_address")
        return bytes(frame)   # echo

    def _zero_calibrate(self, now: float) -> None:
        samples = [self.raw_adc(now) for _ in range(self.cfg.zero_samples)]
        for w, _, _ in POT_WORDS:
            self.zeros[w] = float(np.mean([s[w] for s in samples]))
        for i, w in enumerate(SERVO_WORDS):
            self.zeros[w] = self.servos[i].position
        self._servo_snapshot = [s.position for s in self.servos]
        self.zero_calibrations += 1

    def _write_multiple(self, address: int, values: list[int], now: float) -> bytes | None:
        required = WRITE_MULTIPLE_COUNTS.get(address)
        if required is not None and len(values) != required:
            return self.counters.silence("register_count")
        if address == Reg.SERVO_TARGETS:
            for servo, target in zip(self.servos, values, strict=True):
                servo.target = float(target)
                servo.torque_on = True
        elif address == Reg.TORQUE:
            for servo, pwm in zip(self.servos, values[0::2], strict=True):
                servo.pwm = pwm
                servo.torque_on = pwm != 0 and servo.torque_on
        elif address == Reg.LRA:
            self.lra = list(values)
        self.write_log.append((now, address, list(values)))
        if len(self.write_log) > 1000:
            del self.write_log[:500]
        return write_multiple_reply(address, len(values), self.cfg.slave)
