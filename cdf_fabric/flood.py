"""Flood guard: bound the work a flood of samples on one key can cause, before anything is decoded.

Every legitimate stream of the contract runs below 1 kHz (the glove at its
line rate is the fastest).  A key whose samples arrive much faster than
that is being flooded, by a buggy or hostile client.  Each subscription
keeps a token bucket per key: `rate_hz` tokens a second, at most `burst`
saved up.  A sample that finds the bucket empty is dropped before it is
decoded and counted as a `flood` drop, so a flood costs a dictionary lookup
per sample instead of a decode, validation and producer check.

The bucket is per key, not per producer: the producer id is inside the
payload, and reading it is the decode the guard avoids.  So during a flood
the legitimate producer's samples on that key are dropped too and its
consumers see stale data: the hand holds, cable force releases.  A flood can
deny service on that key, never take control (single-producer binding
refuses foreign producers); the node's other keys keep their own budgets,
but the flood's cost per sample in Zenoh's callback (which the guard cannot
avoid) still competes with them for CPU; keeping flooding clients
off the fabric is the job of TLS + access control (docs/deploy.md).
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from dataclasses import dataclass

from .errors import ConfigError

FLOOD_RATE_HZ = 5000.0      # per key; 5x the fastest stream of the contract
# samples a key may bring at once: a TCP backlog after a link cut up to the hand's stale timeouts
# and beyond (several seconds of a ~600 Hz glove stream) must not be mistaken for a flood
FLOOD_BURST = 5000
MAX_TRACKED_KEYS = 1024     # a wildcard subscriber's buckets; beyond this the least recent key is forgotten


@dataclass(frozen=True)
class FloodLimit:
    """Per-key sample budget of a subscription."""

    rate_hz: float = FLOOD_RATE_HZ
    burst: int = FLOOD_BURST

    def __post_init__(self) -> None:
        if not self.rate_hz > 0 or not isinstance(self.burst, int) or self.burst < 1:
            raise ConfigError(f"flood limit needs rate_hz > 0 and a whole burst >= 1, got {self}")


DEFAULT_LIMIT = FloodLimit()


class FloodGuard:
    """Token buckets per key; `admit(key)` is False for a sample beyond the key's budget."""

    def __init__(self, limit: FloodLimit | None = None, clock=time.monotonic):
        self.limit = limit or DEFAULT_LIMIT
        self._clock = clock
        self._buckets: OrderedDict[str, list[float]] = OrderedDict()   # key -> [tokens, last refill time]
        self._lock = threading.Lock()

    def admit(self, key: str) -> bool:
        """Take one token of `key`'s bucket; False (drop it undecoded) when the bucket is empty."""
        now = self._clock()
        with self._lock:
            bucket = self._buckets.get(key)
            if bucket is None:
                if len(self._buckets) >= MAX_TRACKED_KEYS:
                    self._buckets.popitem(last=False)
                bucket = self._buckets[key] = [float(self.limit.burst), now]
            else:
                self._buckets.move_to_end(key)
                bucket[0] = min(float(self.limit.burst), bucket[0] + (now - bucket[1]) * self.limit.rate_hz)
                bucket[1] = now
            if bucket[0] < 1.0:
                return False
            bucket[0] -= 1.0
            return True
