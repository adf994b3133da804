"""Queueing delay of a stream without synchronised clocks: how much later than its fastest recent sample one arrived.

A sample's lag is `recv_ns - pub_ns` (receiver's wall clock minus the
publisher's): the clock offset between the two machines plus the path's
delay plus whatever time the sample spent queued.  The offset and the fixed
path delay are the same for every sample, so the smallest lag seen is their
sum (the base), and `lag - base` is the time this sample waited in a queue
on the way.  Arrival time alone cannot see such a wait: a link whose
transport buffers seconds of data (QUIC over a lossy link, measured 6-9 s in
docs/deploy.md section 8) delivers a steady stream of samples that are all
seconds old, and a consumer that judges freshness by arrival would follow
them.

How the base moves:
- down only when `CONFIRM` samples in a row are below it (one forged or
  glitched sample with a future `pub_ns` cannot pull it down);
- up by at most `DRIFT` (100 ppm) of the elapsed time, so clocks drifting
  apart are followed while a standing queue never becomes the new base by
  ageing;
- up in one step only when the excess looks like a clock step, not a
  queue: above `MAX_QUEUE_S` for `REBASE_S` without a single sequence gap
  and within `STEP_SPREAD_S`.  A queue that stands is a link that cannot
  carry the stream, and every stream a device consumer judges drops on
  congestion: a standing queue shows gaps, a clock step does not.
Each producer (`pid`) has its own estimate (a few kept, least recent
forgotten): a restarted or takeover producer starts afresh, and its first
samples set its base (a queue that already stands when a producer starts
is not seen).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass

# A sample that waited longer than this in a queue is stale for the consumers that drive a
# device (hand, glove, haptics, arm clutch). Above TCP's 200 ms minimum retransmission timeout,
# so one retransmission on an ordinary lossy link is not a hold; far below the seconds a
# buffering transport builds up.
MAX_QUEUE_S = 0.3
DRIFT = 1e-4                # the base may rise this much per second (clock drift, 100 ppm)
CONFIRM = 5                 # samples in a row below the base that lower it
REBASE_S = 5.0              # a steady excess without gaps this long is a clock step
STEP_SPREAD_S = 0.05        # ... if it stayed within this band
MAX_SOURCES = 8


@dataclass
class _Estimate:
    base_ns: int
    base_t: float
    last_seq: int
    low_run: int = 0
    low_max_ns: int = 0
    high_since: float | None = None
    high_min_ns: int = 0
    high_max_ns: int = 0
    high_gap: bool = False


class QueueingDelay:
    """Per-producer estimate of a stream's queueing delay (seconds) for each sample."""

    def __init__(self, max_queue_s: float = MAX_QUEUE_S):
        self.max_queue_s = max_queue_s
        self._sources: OrderedDict[str, _Estimate] = OrderedDict()
        self._lock = threading.Lock()        # Zenoh may run one subscriber's callbacks on several threads
        self.rebases = 0

    def observe(self, source: str, seq: int, pub_ns: int, recv_ns: int, now_s: float) -> float:
        """This sample's queueing delay (s, >= 0); 0 for a producer's first sample or one without pub_ns."""
        if not pub_ns:
            return 0.0
        with self._lock:
            return self._observe(source, seq, pub_ns, recv_ns, now_s)

    def _observe(self, source: str, seq: int, pub_ns: int, recv_ns: int, now_s: float) -> float:
        lag = recv_ns - pub_ns
        est = self._sources.get(source)
        if est is None:
            if len(self._sources) >= MAX_SOURCES:
                self._sources.popitem(last=False)
            self._sources[source] = _Estimate(lag, now_s, seq)
            return 0.0
        self._sources.move_to_end(source)
        gap = seq != est.last_seq + 1
        est.last_seq = seq
        # the base ages upward by at most DRIFT of the elapsed time
        est.base_ns += int(DRIFT * max(0.0, now_s - est.base_t) * 1e9)
        est.base_t = now_s
        if lag < est.base_ns:
            est.low_run += 1
            est.low_max_ns = lag if est.low_run == 1 else max(est.low_max_ns, lag)
            if est.low_run >= CONFIRM:
                est.base_ns, est.low_run = est.low_max_ns, 0
            return 0.0
        est.low_run = 0
        excess = lag - est.base_ns
        if excess <= self.max_queue_s * 1e9:
            est.high_since = None
            return excess / 1e9
        if est.high_since is None:
            est.high_since, est.high_min_ns, est.high_max_ns, est.high_gap = now_s, lag, lag, gap
        else:
            est.high_min_ns, est.high_max_ns = min(est.high_min_ns, lag), max(est.high_max_ns, lag)
            est.high_gap |= gap
        if (now_s - est.high_since >= REBASE_S and not est.high_gap
                and est.high_max_ns - est.high_min_ns <= STEP_SPREAD_S * 1e9):
            est.base_ns, est.high_since = est.high_min_ns, None      # a clock step: the new offset is the base
            self.rebases += 1
            return max(0.0, (lag - est.base_ns) / 1e9)
        return excess / 1e9
