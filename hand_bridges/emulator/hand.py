"""Motor-level model of a Ruiyan hand, answering protocol frames byte for byte.

Each motor tracks its target at the commanded velocity (0.001 stroke/s) with
a current limit.  A virtual object per finger (reached at a fraction of the
stroke) blocks the finger's motors; pushing further makes the current rise
with the commanded push, up to the limit (force = current / 65 mA per N by
default, as in the paper).  Faults can be injected per motor (a status code,
or no reply at all); a motor in fault holds still until 0xA5 clears it.

Inferred units (sources disagree or are silent, so configurable): current
counts are current_unit_a amperes (default 1 mA); reply velocity counts are
10 position counts/s; pressure is 400 ADC counts per newton.  The reported
velocity is the motor's modelled velocity at the instant of the request.

Position words above 4095 (the lab's host sends int(p * 4096) = 4096 for a
fully closed finger) are undefined in the vendor table; the emulator
saturates them to 4095 and counts them (`out_of_range`).  Chosen because the
lab's hands close fully on 4096, which a 12-bit wrap (4096 -> 0, fully open)
would not do.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass, field

from cdf_fabric.hands import AMPS_PER_NEWTON
from cdf_fabric.joints import FINGERS

from ..ruiyan import (
    DATA_LEN,
    FRAME_LEN,
    HEADER,
    POSITION_MAX,
    PRESSURE_COUNTS_PER_N,
    Instr,
    Reply,
    Status,
    parse_frame,
    reply_frame,
)

# Motors a finger's object blocks (flexion motors; RY-H2 thumb rotation is not blocked).
FINGER_MOTORS = {
    "ry-h2": {"thumb": (2,), "index": (3,), "middle": (4,), "ring": (5,), "pinky": (6,)},
    "ry-h1": {f: (3 * i + 1, 3 * i + 2, 3 * i + 3) for i, f in enumerate(FINGERS)},
}


@dataclass
class MotorState:
    position: float = 0.0
    target: float = 0.0
    velocity_cmd: float = 3000.0        # 0.001 stroke/s
    current_limit: float = 1000.0       # counts
    velocity: float = 0.0               # counts/s, measured
    current: float = 0.0                # counts
    status: int = 0
    silent: bool = False
    block: float | None = None          # object contact position (counts)
    controls: int = 0                   # 0xAA commands received
    touching: bool = False


@dataclass
class HandEmulatorConfig:
    """Hand type, objects (finger -> closure fraction), faults, units."""

    hand: str = "ry-h2"
    motors: int = 6
    objects: dict[str, float] = field(default_factory=dict)
    push_ma_per_count: float = 0.1      # contact current per count of commanded push (1 N = 650 counts)
    free_current_ma: float = 5.0
    current_unit_a: float = 0.001
    newton_per_amp: float = 1.0 / AMPS_PER_NEWTON
    faults: dict[int, tuple[int, float]] = field(default_factory=dict)  # motor -> (status code, after s)
    on_contact: Callable[[int, bool], None] | None = None    # called at contact onset / end (motor, touching)
    silent_motors: tuple[int, ...] = ()


def frame_length(buf: bytes) -> int:
    """Requests are fixed 13-byte frames; a stray byte is cut alone (and ignored)."""
    return FRAME_LEN if buf[0] == HEADER else 1


class EmulatedHand:
    """All motors of one hand; `handle(frame, now)` is the bus behaviour."""

    def __init__(self, cfg: HandEmulatorConfig):
        self.cfg = cfg
        self.motors = {m: MotorState() for m in range(1, cfg.motors + 1)}
        for finger, closure in cfg.objects.items():
            for m in FINGER_MOTORS[cfg.hand][finger]:
                if m in self.motors:
                    self.motors[m].block = closure * POSITION_MAX
        self._pending_faults = dict(cfg.faults)
        for m in cfg.silent_motors:
            self.motors[m].silent = True
        self._now = 0.0
        self.requests = 0
        self.ignored = 0
        self.out_of_range = 0      # 0xAA position words above 4095 (saturated to 4095)

    def apply_faults(self, now: float) -> None:
        """Injected faults whose time has come latch their status code."""
        for m, (code, after) in list(self._pending_faults.items()):
            if now >= after:
                self.motors[m].status = code
                del self._pending_faults[m]

    def advance(self, now: float) -> None:
        self.apply_faults(now)
        dt = max(0.0, now - self._now)
        self._now = now
        if dt == 0:
            return
        unit_ma = self.cfg.current_unit_a * 1000.0
        for s in self.motors.values():
            if s.status in (Status.OVER_CURRENT, Status.STALL, Status.DRIVER_FAULT, Status.OVER_TORQUE):
                s.velocity = 0.0
                continue
            speed = max(1.0, s.velocity_cmd) * 1e-3 * POSITION_MAX
            step = max(-speed * dt, min(speed * dt, s.target - s.position))
            s.position = min(POSITION_MAX, max(0.0, s.position + step))
            push = 0.0
            if s.block is not None and s.position > s.block:
                s.position = s.block
            if s.block is not None and s.position >= s.block - 0.5 and s.target > s.block:
                push = s.target - s.block
            s.velocity = self._velocity_now(s, speed)
            touching = push > 0
            if touching != s.touching:
                s.touching = touching
                if self.cfg.on_contact is not None:
                    self.cfg.on_contact(self._motor_of(s), touching)
            current_ma = self.cfg.free_current_ma + self.cfg.push_ma_per_count * push
            s.current = min(s.current_limit, current_ma / unit_ma)

    @staticmethod
    def _velocity_now(s: MotorState, speed: float) -> float:
        """The motor's velocity at this instant (counts/s): full speed towards an unreached target, else 0.

        Not the average since the previous request: a motor that arrived and
        stopped reports 0, one still travelling reports its speed.
        """
        gap = s.target - s.position
        blocked = s.block is not None and s.position >= s.block - 0.5 and gap > 0
        if abs(gap) < 1e-6 or blocked:
            return 0.0
        return speed if gap > 0 else -speed

    def _motor_of(self, state: MotorState) -> int:
        return next(m for m, s in self.motors.items() if s is state)

    def force_n(self, motor: int) -> float:
        s = self.motors[motor]
        push = max(0.0, s.current * self.cfg.current_unit_a * 1000.0 - self.cfg.free_current_ma)
        return push / 1000.0 * self.cfg.newton_per_amp

    def reply(self, motor: int, instr: int) -> bytes:
        s = self.motors[motor]
        pressure = int(min(4095, PRESSURE_COUNTS_PER_N * self.force_n(motor)))
        return reply_frame(Reply(motor=motor, instr=instr, status=s.status, position=int(round(s.position)),
                                 velocity=int(max(-2048, min(2047, s.velocity / 10.0))),
                                 current=int(max(-2048, min(2047, round(s.current)))), pressure=pressure))

    def handle(self, frame: bytes, now: float) -> bytes | None:
        self.requests += 1
        parsed = parse_frame(frame) if len(frame) == FRAME_LEN else None
        if parsed is None:
            self.ignored += 1
            return None
        motor, data = parsed
        s = self.motors.get(motor)
        if s is None or s.silent or len(data) != DATA_LEN:
            self.ignored += 1
            return None
        self.advance(now)
        instr = data[0]
        if instr == Instr.CONTROL:
            s.controls += 1
            _, position, velocity, current_limit, _ = struct.unpack("<BHHHB", data)
            if position > POSITION_MAX:
                self.out_of_range += 1     # saturated, see the module doc
            if s.status == Status.OK or s.status == Status.OVER_TEMPERATURE_WARNING:
                s.target = float(min(POSITION_MAX, position))
                s.velocity_cmd = float(velocity)
                s.current_limit = float(current_limit)
        elif instr == Instr.CLEAR_FAULT:
            s.status = int(Status.OK)
            s.target = s.position
        return self.reply(motor, instr)

    def snapshot(self) -> dict[int, tuple[float, float, int, int]]:
        """(position, current counts, status, control commands received) per motor."""
        return {m: (s.position, s.current, s.status, s.controls) for m, s in self.motors.items()}

