"""Rate-limited logging for errors that can repeat every cycle.

The first occurrence is logged at once; after that at most one line per
`period_s`, saying how many were suppressed in between, so a bus that fails
at 200 Hz neither floods the log nor goes silent.
"""

from __future__ import annotations

import logging
import threading
import time


class RateLimitedLog:
    """Logs the first event at once, then at most one line per period with the count since."""

    def __init__(self, logger: logging.Logger, level: int = logging.WARNING, period_s: float = 5.0):
        self.logger = logger
        self.level = level
        self.period_s = period_s
        self.total = 0
        self._suppressed = 0
        self._last: float | None = None
        self._lock = threading.Lock()

    def __call__(self, msg: str, *args: object, exc_info: bool = False) -> bool:
        """Count one event; log it unless one was logged within the period. True if it was logged."""
        now = time.monotonic()
        with self._lock:
            self.total += 1
            if self._last is not None and now - self._last < self.period_s:
                self._suppressed += 1
                return False
            suppressed, self._suppressed, self._last = self._suppressed, 0, now
        if suppressed:
            msg = f"{msg} ({suppressed} more in the last {self.period_s:g} s)"
        self.logger.log(self.level, msg, *args, exc_info=exc_info)
        return True
