"""Flood guard: bound the work a flood of samples on one key can cause, before anything is decoded.

Every legitimate stream of the contract runs below 1 kHz (the glove at its
line rate is the fastest).  A source whose samples on a key arrive much
faster than that is flooding it, by bug or by intent.  Each subscription
keeps a token bucket per key and source: `rate_hz` tokens a second, at most
`burst` saved up.  A sample that finds its bucket empty is dropped before
it is decoded and counted as a `flood` drop, so a flood costs a dictionary
lookup per sample instead of a decode, validation and producer check.

The source is the sample's attachment: our publishers attach their producer
id (the `pid` of the header, cdf_fabric.pubsub), which is read without
decoding the payload; samples without one (a foreign client) are one source.
So a flooder does not use up the legitimate producer's budget: the hand
keeps following its glove while the flood is dropped.  A key tracks at most
`SOURCES_PER_KEY` sources; a source silent for `SOURCE_IDLE_S` gives its
place up, a source that holds a live producer token (single-producer
subscriptions know them) takes the place of one that does not, and samples
of further sources share the key's one overflow bucket (a flooder that changes its id per sample gets that bucket's budget,
never the producer's).  A new source starts with `NEW_SOURCE_CREDIT` tokens,
not the whole burst, so changing ids cannot buy fresh bursts either.

The attachment can be forged: a flooder that attaches the producer's own id
shares its bucket and denies service on that key (the hand holds, cable
force releases).  It cannot take control (single-producer binding refuses
foreign producers), the node's other keys keep their own budgets, and the
flood's cost per sample in Zenoh's callback (which the guard cannot avoid)
still competes for CPU: keeping flooding clients off the fabric is the job
of TLS + access control (docs/deploy.md).
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

from .errors import ConfigError

FLOOD_RATE_HZ = 5000.0      # per key and source; 5x the fastest stream of the contract
# samples a source may bring at once: a TCP backlog after a link cut up to the hand's stale timeouts
# and beyond (several seconds of a ~600 Hz glove stream) must not be mistaken for a flood
FLOOD_BURST = 5000
MAX_TRACKED_KEYS = 1024     # a wildcard subscriber's keys; beyond this the least recent key is forgotten
SOURCES_PER_KEY = 4         # a key has one producer; a few more cover a restart and a takeover tool
SOURCE_IDLE_S = 2.0         # a source silent this long gives its place to a new one
NEW_SOURCE_CREDIT = 250     # tokens of a new source's bucket (0.05 s at the rate); it fills up to the burst
MAX_SOURCE_BYTES = 64       # a longer attachment is not a producer id of ours: it counts as the overflow source
OVERFLOW = None             # the bucket shared by the sources beyond SOURCES_PER_KEY


@dataclass(frozen=True)
class FloodLimit:
    """Per-key, per-source sample budget of a subscription."""

    rate_hz: float = FLOOD_RATE_HZ
    burst: int = FLOOD_BURST

    def __post_init__(self) -> None:
        if not self.rate_hz > 0 or not isinstance(self.burst, int) or self.burst < 1:
            raise ConfigError(f"flood limit needs rate_hz > 0 and a whole burst >= 1, got {self}")


DEFAULT_LIMIT = FloodLimit()


class FloodGuard:
    """Token buckets per key and source; `admit(key, source)` is False for a sample beyond its budget."""

    def __init__(self, limit: FloodLimit | None = None, clock=time.monotonic,
                 trusted: Callable[[bytes], bool] | None = None):
        self.limit = limit or DEFAULT_LIMIT
        self._clock = clock
        self._trusted = trusted          # a source with a live producer token: it may take a place from another
        self._credit = float(min(self.limit.burst, NEW_SOURCE_CREDIT))
        # key -> source -> [tokens, last refill time]; OVERFLOW is the shared bucket of late sources
        self._buckets: OrderedDict[str, dict[bytes | None, list[float]]] = OrderedDict()
        self._lock = threading.Lock()

    def admit(self, key: str, source: bytes | None = b"") -> bool:
        """Take one token of the bucket of `source` on `key`; False (drop it undecoded) when it is empty."""
        now = self._clock()
        with self._lock:
            sources = self._buckets.get(key)
            if sources is None:
                if len(self._buckets) >= MAX_TRACKED_KEYS:
                    self._buckets.popitem(last=False)
                sources = self._buckets[key] = {}
            else:
                self._buckets.move_to_end(key)
            if source is not None and len(source) > MAX_SOURCE_BYTES:
                source = OVERFLOW
            bucket = sources.get(source)
            if bucket is None:
                bucket = self._place(sources, source, now)
            else:
                self._refill(bucket, now)
            if bucket[0] < 1.0:
                return False
            bucket[0] -= 1.0
            return True

    def _refill(self, bucket: list[float], now: float) -> None:
        bucket[0] = min(float(self.limit.burst), bucket[0] + (now - bucket[1]) * self.limit.rate_hz)
        bucket[1] = now

    def _place(self, sources: dict, source: bytes | None, now: float) -> list[float]:
        """The bucket of a source not tracked yet: a new one, an idle source's place, or the overflow."""
        named = [s for s in sources if s is not OVERFLOW]
        if source is not OVERFLOW and len(named) >= SOURCES_PER_KEY:
            idle = next((s for s in named if now - sources[s][1] >= SOURCE_IDLE_S), None)
            if idle is None and self._trusted is not None and self._trusted(source):
                # a live producer is never left to share the overflow with a flood: it takes the
                # place of the least recently seen source that holds no token
                untrusted = [s for s in named if not self._trusted(s)]
                idle = min(untrusted, key=lambda s: sources[s][1]) if untrusted else None
            if idle is not None:
                del sources[idle]
            else:
                source = OVERFLOW
                if OVERFLOW in sources:
                    self._refill(sources[OVERFLOW], now)
                    return sources[OVERFLOW]
        bucket = sources[source] = [self._credit, now]
        return bucket
