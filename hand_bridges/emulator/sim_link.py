"""The hand emulator as a front end of the simulated world (`cdf emulate hand ... --sim`).

The bus behaviour is the emulator's own (EmulatedHand: the same frames,
replies, faults and counters, so a bridge cannot tell); only the motors'
measurements come from the world instead of the toy motor model:

  bus 0xAA (target, speed, current limit) -> sim/{side}/hand/command -> cdf sim
  cdf sim -> sim/{side}/hand/state (position, velocity, current, contact) -> bus replies

Units on the bus: position 0..4095 = the full stroke, velocity commands in
0.001 stroke/s, current counts of `current_unit_a`; the world speaks stroke
fractions, strokes/s and amperes.  Fingertip pressure (reply bits 52-63) is
the world's contact force on the motor's links, 400 counts per newton as in
the stand-alone emulator.  Without a fresh world state (no `cdf sim`, or
none for `stale_s`) the hand is unpowered: it answers nothing.
"""

from __future__ import annotations

from cdf_fabric.messages import SimHandCommand
from cdf_fabric.pubsub import Latest

from ..ruiyan import POSITION_MAX, Status
from .hand import EmulatedHand, HandEmulatorConfig

DRIVEN = (Status.OK, Status.OVER_TEMPERATURE_WARNING)
TOUCH_N = 0.05          # contact force above which a motor's links count as touching (contact trace)


class SimLinkedHand(EmulatedHand):
    """An EmulatedHand whose motors are the world's actuators."""

    def __init__(self, cfg: HandEmulatorConfig, state: Latest, stale_s: float = 0.5):
        if cfg.objects:
            raise ValueError("--object is for the stand-alone emulator; in --sim the world has the objects")
        super().__init__(cfg)
        self.state = state
        self.stale_s = stale_s
        self.unpowered = 0          # requests left unanswered for want of a world state
        self.changed = False        # a command changed since the last SimHandCommand was taken
        self._contact = [0.0] * cfg.motors

    def advance(self, now: float) -> None:
        self.apply_faults(now)
        got = self.state.get(self.stale_s)
        if got is None or len(got.msg.position) != len(self.motors):
            return
        msg = got.msg
        unit = self.cfg.current_unit_a
        for i, s in enumerate(self.motors.values()):
            s.position = msg.position[i] * POSITION_MAX
            s.velocity = msg.velocity[i] * POSITION_MAX
            s.current = msg.current[i] / unit
            touching = msg.contact[i] > TOUCH_N
            if touching != s.touching:
                s.touching = touching
                if self.cfg.on_contact is not None:
                    self.cfg.on_contact(i + 1, touching)
        self._contact = list(msg.contact)

    def force_n(self, motor: int) -> float:
        return self._contact[motor - 1]

    def handle(self, frame: bytes, now: float) -> bytes | None:
        if self.state.get(self.stale_s) is None:
            self.requests += 1
            self.unpowered += 1
            return None
        before = [(s.target, s.velocity_cmd, s.current_limit, s.status) for s in self.motors.values()]
        reply = super().handle(frame, now)
        after = [(s.target, s.velocity_cmd, s.current_limit, s.status) for s in self.motors.values()]
        if reply is not None and after != before:
            self.changed = True
        return reply

    def command(self) -> SimHandCommand:
        """The world's view of the motors' latest commands (a faulted or never commanded motor is not driven)."""
        self.changed = False
        motors = list(self.motors.values())
        return SimHandCommand(
            hand=self.cfg.hand,
            target=[s.target / POSITION_MAX for s in motors],
            speed=[max(0.0, min(100.0, s.velocity_cmd / 1000.0)) for s in motors],
            current_limit=[max(0.0, min(20.0, s.current_limit * self.cfg.current_unit_a)) for s in motors],
            enabled=[s.controls > 0 and s.status in DRIVEN for s in motors])
