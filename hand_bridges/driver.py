"""Ruiyan hand driver: every cycle, send every motor's command, then read every reply.

A cycle can go out in `groups` writes: the next group is sent once the bus is
idle again (every reply of the previous group in, or its deadline passed),
and just before it a `refresh` callable may return newer positions, so a
glove sample that arrives mid-cycle reaches every motor whose frame has not
been written yet.  `on_sent` runs once the last group is written, while its
replies are still on the line: work that needs the cycle's frames but not its
replies (publishing the command) then costs no bus time.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from cdf_fabric.counters import Counters

from .ruiyan import REPLY_ID_OFFSET, Instr, Reply, Status, control_payload, decode_reply_data, simple_payload
from .transport import HandTransport

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DriverConfig:
    """reply_timeout_s: wait for the last reply of a group beyond its line time.

    groups: writes per cycle when a refresh is given (1: every frame at once).
    """

    reply_timeout_s: float = 0.006
    baud: int = 460_800
    groups: int = 2


class HandDriver:
    """Commands the motors of one hand over a transport and decodes their replies."""

    def __init__(self, motor_ids: tuple[int, ...], transport: HandTransport, cfg: DriverConfig = DriverConfig()):
        self.motor_ids = motor_ids
        self.transport = transport
        self.cfg = cfg
        self.counters = Counters()     # read by the status thread
        self.last: dict[int, Reply] = {}
        self.sent_positions = np.zeros(len(motor_ids), dtype=np.int64)   # words of the last cycle, as written
        self.answered = False     # some motor has sent a valid reply since start

    def _line_time(self, frames: int) -> float:
        return frames * 13 * 10.0 / self.cfg.baud

    def _frames(self, positions: np.ndarray, velocity: int, current_limit: np.ndarray, drive: np.ndarray,
                start: int = 0) -> list[tuple[int, bytes]]:
        frames = []
        for i in range(start, len(self.motor_ids)):
            payload = control_payload(int(positions[i]), velocity, int(current_limit[i])) if drive[i] \
                else simple_payload(Instr.READ)
            frames.append((self.motor_ids[i], payload))
        return frames

    def cycle(self, positions: np.ndarray, velocity: int, current_limit: np.ndarray, drive: np.ndarray,
              refresh: Callable[[], np.ndarray | None] | None = None,
              on_sent: Callable[[], None] | None = None) -> list[Reply | None]:
        """Send 0xAA to each driven motor (0xA0 read to the others), collect replies in motor order.

        refresh: called before each later group; newer positions (motor words) or None (keep).
        on_sent: called once every frame of the cycle is written, before the last replies are read.
        """
        n = len(self.motor_ids)
        groups = max(1, min(self.cfg.groups, n)) if refresh is not None else 1
        bounds = [round(k * n / groups) for k in range(groups + 1)]
        got: dict[int, Reply] = {}
        for k in range(groups):
            if k:
                newer = refresh()
                if newer is not None:
                    positions = newer
            frames = self._frames(positions, velocity, current_limit, drive, bounds[k])[:bounds[k + 1] - bounds[k]]
            self.sent_positions[bounds[k]:bounds[k + 1]] = positions[bounds[k]:bounds[k + 1]]
            got.update(self._exchange(frames, flush=k == 0, on_sent=on_sent if k == groups - 1 else None))
        self.counters["cycles"] += 1
        return [got.get(motor) for motor in self.motor_ids]

    def clear_fault(self, motors: list[int]) -> list[Reply | None]:
        got = self._exchange([(m, simple_payload(Instr.CLEAR_FAULT)) for m in motors])
        self.counters["cycles"] += 1
        return [got.get(m) for m in motors]

    def _exchange(self, frames: list[tuple[int, bytes]], flush: bool = True,
                  on_sent: Callable[[], None] | None = None) -> dict[int, Reply]:
        expected = {motor for motor, _ in frames}
        got: dict[int, Reply] = {}
        self.transport.send(frames, flush=flush)
        # replies need the line time of every request and reply, plus the timeout
        deadline = time.perf_counter() + self._line_time(2 * len(frames)) + self.cfg.reply_timeout_s
        if on_sent is not None:
            on_sent()
        final = False
        while len(got) < len(expected) and not final:
            # past the deadline, one last look at what has arrived: this process may have been off the
            # CPU while the replies came in on time, and they must not be read as the next cycle's
            remaining = deadline - time.perf_counter()
            final = remaining <= 0
            for cid, data in self.transport.receive(max(0.0, remaining)):
                motor = cid - REPLY_ID_OFFSET
                if motor in expected:
                    got[motor] = decode_reply_data(motor, data)
                else:
                    self.counters["unexpected_frames"] += 1
        missing = expected - got.keys()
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
        return got


def status_codes(replies: list[Reply | None]) -> list[int]:
    """Per-motor status, NO_REPLY (250) where the motor did not answer."""
    return [r.status if r is not None else int(Status.NO_REPLY) for r in replies]

