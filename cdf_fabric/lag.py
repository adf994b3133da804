"""Queueing delay of a stream without synchronised clocks: how much later than its fastest recent sample one arrived.

A sample's lag is `recv_ns - pub_ns` (receiver's wall clock minus the
publisher's): the clock offset between the two machines plus the path's
delay plus whatever time the sample spent queued.  The offset and the fixed
path delay are the same for every sample, so the smallest lag of the recent
past is their sum, and `lag - min_lag` is the time this sample waited in a
queue on the way.  Arrival time alone cannot see such a wait: a link whose
transport buffers seconds of data (QUIC over a lossy link, measured 6-9 s in
docs/deploy.md section 8) delivers a steady stream of samples that are all
seconds old, and a consumer that judges freshness by arrival would follow
them.

The minimum is kept over `window_s` (10 minutes, in 10 s buckets), so a
standing queue stays visible for that long and a clock drift of 50 ppm moves
the base by 30 ms at most.  A clock step of the publisher backwards shows as
queueing (the safe side: the consumer holds) until the window has passed;
a new producer (its `pid`) starts a new estimate.
"""

from __future__ import annotations

from collections import deque

WINDOW_S = 600.0
BUCKET_S = 10.0
# A sample that waited longer than this in a queue is stale for the consumers that drive a
# device (hand, glove, haptics, arm clutch). Above TCP's 200 ms minimum retransmission timeout,
# so one retransmission on an ordinary lossy link is not a hold; far below the seconds a
# buffering transport builds up.
MAX_QUEUE_S = 0.3


class QueueingDelay:
    """Windowed-minimum estimate of one stream's queueing delay (seconds) per sample."""

    def __init__(self, window_s: float = WINDOW_S, bucket_s: float = BUCKET_S):
        self.window_s, self.bucket_s = window_s, bucket_s
        self._buckets: deque[list] = deque()    # [start (monotonic s), min lag (ns)]
        self._source = None

    def observe(self, source, pub_ns: int, recv_ns: int, now_s: float) -> float:
        """This sample's queueing delay (s, >= 0); 0 for the first sample of a source or one without pub_ns."""
        if not pub_ns:
            return 0.0
        if source != self._source:
            self._buckets.clear()
            self._source = source
        lag = recv_ns - pub_ns
        if not self._buckets or now_s - self._buckets[-1][0] >= self.bucket_s:
            self._buckets.append([now_s, lag])
        elif lag < self._buckets[-1][1]:
            self._buckets[-1][1] = lag
        while now_s - self._buckets[0][0] > self.window_s:
            self._buckets.popleft()
        return max(0.0, (lag - min(b[1] for b in self._buckets)) / 1e9)
