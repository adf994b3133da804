"""Collecting what a test sees: messages of one key, a child's JSON trace lines."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable

from cdf_fabric.pubsub import Subscription

from .wait import wait_until


class Collector:
    """Keeps every valid message of one key, with arrival time (monotonic s)."""

    def __init__(self, session, key, spec):
        self.items: list[tuple[float, object]] = []
        self.sub = Subscription(session, key, lambda m, k, t: self.items.append((time.monotonic(), m)), spec=spec)

    def wait(self, n: int, timeout: float = 10.0):
        """The first n or more messages (all received so far), waiting up to timeout s for n."""
        wait_until(lambda: len(self.items) >= n, timeout, f"{n} messages on {self.sub.key_expr}",
                   interval=0.02, detail=lambda: len(self.items))
        return [m for _, m in self.items]

    def latest(self, timeout: float = 10.0):
        """The newest message, waiting for a first one."""
        self.wait(1, timeout)
        return self.items[-1][1]

    def since(self, t: float) -> list:
        """Messages received at or after monotonic time t."""
        return [m for at, m in list(self.items) if at >= t]

    def wait_for(self, predicate, timeout: float = 10.0, what: str = "a matching message"):
        """The first message received that satisfies predicate, waiting up to timeout s."""
        def find():
            return next((m for _, m in list(self.items) if predicate(m)), None)

        return wait_until(find, timeout, f"{what} on {self.sub.key_expr}", interval=0.02,
                          detail=lambda: self.items[-1][1] if self.items else None)


class LineLog:
    """Collects a process's stdout lines with arrival times (for --trace-writes)."""

    def __init__(self, proc):
        self.lines: list[tuple[float, str]] = []
        self.thread = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self.thread.start()

    def _read(self, proc):
        try:
            for line in proc.stdout:
                self.lines.append((time.monotonic(), line))
        except (ValueError, OSError):
            pass

    def writes(self, address: int, since: float = 0.0) -> list[tuple[float, list[int]]]:
        """(arrival time in this process, values) of each traced write to `address` that arrived after `since`."""
        return [(t, values) for t, _, values in self.stamped_writes(address, since)]

    def stamped_writes(self, address: int, since: float = 0.0) -> list[tuple[float, int, list[int]]]:
        """As `writes`, with the emulator's own wall-clock stamp (ns) of each write: the device's view of
        when it happened, free of this process's lag in reading the lines."""
        out = []
        for t, line in list(self.lines):
            if t >= since and line.startswith("{"):
                d = json.loads(line)
                if d.get("write") == address:
                    out.append((t, d["t_ns"], d["values"]))
        return out


def routed(send: Callable[[], object], sub: Subscription, timeout: float = 10.0, settle_s: float = 0.3) -> int:
    """Call `send` (one sample) until the subscriber has received one (the route exists), then stop
    sending and wait until arrivals settle; returns how many the subscriber received.

    Declarations travel asynchronously: a sample sent before the route exists is lost (so the count
    sent is not the count received), and samples sent just after may still be in flight when the
    first arrives. A test proves the route instead of sleeping for it, and gets an exact baseline."""
    def arrived() -> bool:
        if sub.received == 0:
            send()
            return False
        return True
    wait_until(arrived, timeout, what="the subscriber's route", interval=0.02)
    seen, changed = sub.received, time.monotonic()

    def settled() -> bool:
        nonlocal seen, changed
        now = sub.received
        if now != seen:
            seen, changed = now, time.monotonic()
        return time.monotonic() - changed >= settle_s
    wait_until(settled, timeout, what="the route probes to settle", interval=0.02)
    return sub.received
