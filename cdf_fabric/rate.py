"""Fixed-rate loop timing with jitter and overrun statistics."""

from __future__ import annotations

import threading
import time
from collections import deque

import numpy as np


class RateLoop:
    """Paces a loop at `hz` and records how well it keeps time.

    Call `wait()` at the end of each cycle.  Deadlines are absolute
    (start + k * period), so a slow cycle does not shift every later one; when
    a cycle overruns by more than a whole period the schedule is reset instead
    of bursting to catch up.  `stop` (an Event) makes waits return at once.
    """

    def __init__(self, hz: float, stop: threading.Event | None = None, window: int = 2000, paced: bool = True):
        """paced=False: never sleep (the step waits for its own event); the stats are still recorded."""
        if hz <= 0:
            raise ValueError("rate must be positive")
        self.period = 1.0 / hz
        self.paced = paced
        self.stop = stop or threading.Event()
        self._next = time.perf_counter() + self.period
        self._cycle_start = time.perf_counter()
        self._last_tick = self._cycle_start
        self.cycles = 0
        self.overruns = 0
        self._jitter_us: deque[float] = deque(maxlen=window)
        self._busy_us: deque[float] = deque(maxlen=window)
        self._periods: deque[float] = deque(maxlen=window)
        self._lock = threading.Lock()     # stats() runs on the status thread while the loop appends

    def wait(self) -> bool:
        """Sleep until the next deadline; return False when stop is set."""
        now = time.perf_counter()
        with self._lock:
            self._busy_us.append((now - self._cycle_start) * 1e6)
        self.cycles += 1
        if not self.paced:
            self._next = now
        elif now > self._next:
            self.overruns += 1
            if now - self._next > self.period:
                self._next = now
        else:
            if self.stop.wait(self._next - now):
                return False
        woke = time.perf_counter()
        with self._lock:
            self._jitter_us.append((woke - self._next) * 1e6)
            self._periods.append(woke - self._last_tick)
        self._last_tick = woke
        self._cycle_start = woke
        self._next += self.period
        return not self.stop.is_set()

    def stats(self) -> dict[str, float]:
        """Achieved rate (Hz), wake-up jitter p50/p99 (us), busy time p50/p99 (us)."""
        out: dict[str, float] = {"loop_target_hz": 1.0 / self.period}
        with self._lock:
            periods, jitter, busy = list(self._periods), list(self._jitter_us), list(self._busy_us)
        if periods:
            out["loop_hz"] = 1.0 / float(np.mean(periods))
        if jitter:
            j = np.asarray(jitter)
            out["jitter_p50_us"] = float(np.percentile(j, 50))
            out["jitter_p99_us"] = float(np.percentile(j, 99))
        if busy:
            b = np.asarray(busy)
            out["busy_p50_us"] = float(np.percentile(b, 50))
            out["busy_p99_us"] = float(np.percentile(b, 99))
        return out
