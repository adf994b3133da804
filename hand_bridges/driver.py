"""Ruiyan hand driver: every cycle, send every motor's command, then read every reply."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from cdf_fabric.counters import Counters

from .ruiyan import REPLY_ID_OFFSET, Instr, Reply, Status, control_payload, decode_reply_data, simple_payload
from .transport import HandTransport

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DriverConfig:
    """reply_timeout_s: wait for the last reply of a cycle beyond its line time."""

    reply_timeout_s: float = 0.006
    baud: int = 460_800


class HandDriver:
    """Commands the motors of one hand over a transport and decodes their replies."""

    def __init__(self, motor_ids: tuple[int, ...], transport: HandTransport, cfg: DriverConfig = DriverConfig()):
        self.motor_ids = motor_ids
        self.transport = transport
        self.cfg = cfg
        self.counters = Counters()     # read by the status thread
        self.last: dict[int, Reply] = {}
        self.answered = False     # some motor has sent a valid reply since start

    def _line_time(self, frames: int) -> float:
        return frames * 13 * 10.0 / self.cfg.baud

    def cycle(self, positions: np.ndarray, velocity: int, current_limit: np.ndarray,
              drive: np.ndarray) -> list[Reply | None]:
        """Send 0xAA to each driven motor (0xA0 read to the others), collect replies in motor order."""
        frames = []
        for i, motor in enumerate(self.motor_ids):
            payload = control_payload(int(positions[i]), velocity, int(current_limit[i])) if drive[i] \
                else simple_payload(Instr.READ)
            frames.append((motor, payload))
        return self._exchange(frames)

    def clear_fault(self, motors: list[int]) -> list[Reply | None]:
        return self._exchange([(m, simple_payload(Instr.CLEAR_FAULT)) for m in motors])

    def _exchange(self, frames: list[tuple[int, bytes]]) -> list[Reply | None]:
        expected = {motor for motor, _ in frames}
        got: dict[int, Reply] = {}
        self.transport.send(frames)
        # replies need the line time of every request and reply, plus the timeout
        deadline = time.perf_counter() + self._line_time(2 * len(frames)) + self.cfg.reply_timeout_s
        while len(got) < len(expected):
            remaining = deadline - time.perf_counter()
            if remaining <= 0:
                break
            for cid, data in self.transport.receive(remaining):
                motor = cid - REPLY_ID_OFFSET
                if motor in expected:
                    got[motor] = decode_reply_data(motor, data)
                else:
                    self.counters["unexpected_frames"] += 1
        missing = expected - got.keys()
        self.counters["cycles"] += 1
        if missing:
            self.counters["reply_timeouts"] += len(missing)
        if got:
            self.answered = True
        elif not self.answered and self.counters["silent_cycles"] % 200 == 0:
            log.error("no valid reply from any of %d motors on %s at %d baud: check --baud (Ruiyan hands "
                      "ship at 460800 or 115200), then power and the RS485 wiring",
                      len(expected), getattr(getattr(self.transport, "cfg", None), "port", self.transport.name),
                      self.cfg.baud)
        if not got:
            self.counters["silent_cycles"] += 1
        self.last.update(got)
        return [got.get(motor) for motor, _ in frames]


def status_codes(replies: list[Reply | None]) -> list[int]:
    """Per-motor status, NO_REPLY (250) where the motor did not answer."""
    return [r.status if r is not None else int(Status.NO_REPLY) for r in replies]

