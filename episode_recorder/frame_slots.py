"""Which camera frame goes with which parquet row: frames placed in row slots by their capture time.

Row k of an episode is the slot at t0 + k / fps.  A frame captured at c
belongs to slot round((c - t0) * fps - phase), where `phase` is where in its
slot this camera's frames fall (learnt from the first frame, then tracked
slowly, so capture-time jitter of up to half a period never moves a frame to
a neighbouring slot, and a camera clock drifting against the host's moves the
phase, not the frames).  A frame whose slot is taken goes to the free
neighbour on the side it leans to (one outlier capture time).  A camera at
the recording rate therefore fills every slot exactly once, whatever its
phase.

Frames arrive late (a loaded machine, a camera driver's buffer, the network),
so the video lags the rows by `lag` slots: slot k is closed, and its frame
handed to the encoder, when row k + lag is sampled, and the episode's last
slots when it ends (after waiting up to the lag for their frames).  Counts:
`lost` (gaps in the camera's frame counter: lost before the recorder),
`late` (arrived after its slot was closed: not in the video), `skipped`
(a second frame for a slot: a camera faster than the recording rate).
"""

from __future__ import annotations

import threading


class FrameSlots:
    """Subscription handler of one camera's color frames; the open slots of the running episode."""

    PHASE_GAIN = 0.05          # how fast the phase follows the camera clock (per frame)

    def __init__(self, fps: int, lag: int):
        self.period_ns = 1e9 / fps
        self.lag = lag
        self.lock = threading.Lock()
        self.arrived = threading.Condition(self.lock)
        self.t0_ns: int | None = None       # episode start (wall clock); None: not recording
        self.pending: dict[int, object] = {}
        self.closed = 0                     # slots below this are closed
        self.newest_slot = -1
        self.before: object | None = None   # newest frame captured before the episode's first slot
        self.phase: float | None = None
        self.last_index: int | None = None
        self.size: tuple[int, int] | None = None
        self.received = self.lost = self.late = self.skipped = 0
        self.latency_ms: list[float] = []

    def __call__(self, msg, key: str, recv_ns: int) -> None:
        with self.lock:
            if self.last_index is not None and msg.frame_index > self.last_index + 1:
                self.lost += msg.frame_index - self.last_index - 1
            self.last_index = msg.frame_index
            self.size = (msg.width, msg.height)
            if self.t0_ns is None:
                self.before = msg
                return
            self.received += 1
            if len(self.latency_ms) < 100_000:
                self.latency_ms.append((recv_ns - msg.src_ns) / 1e6)
            x = (msg.src_ns - self.t0_ns) / self.period_ns
            if self.phase is None:
                self.phase = x - round(x)
            slot = round(x - self.phase)
            residual = x - self.phase - slot
            self.phase += self.PHASE_GAIN * residual
            if slot in self.pending:     # an outlier capture time: the neighbour on its side, if still free
                side = slot + (1 if residual > 0 else -1)
                if side >= self.closed and side not in self.pending:
                    slot = side
            if slot < 0:
                self.before = msg
            elif slot < self.closed:
                self.late += 1
            elif slot in self.pending:
                self.skipped += 1
            else:
                self.pending[slot] = msg
                self.newest_slot = max(self.newest_slot, slot)
                self.arrived.notify_all()

    def begin(self, t0_ns: int) -> None:
        """A new episode whose slot 0 is at wall time t0_ns: zero the counts."""
        with self.lock:
            self.t0_ns = t0_ns
            self.pending, self.closed, self.newest_slot, self.phase = {}, 0, -1, None
            self.received = self.lost = self.late = self.skipped = 0
            self.latency_ms = []

    def close_slot(self, slot: int) -> object | None:
        """Close `slot` (and any before it): its frame, or None when it has none."""
        with self.lock:
            self.closed = max(self.closed, slot + 1)
            for old in [s for s in self.pending if s < slot]:
                del self.pending[old]
                self.late += 1
            return self.pending.pop(slot, None)

    def wait_for(self, slot: int, timeout_s: float) -> None:
        """Wait until a frame of `slot` or later arrived (or the timeout): the episode's last slots."""
        with self.lock:
            self.arrived.wait_for(lambda: self.newest_slot >= slot, timeout=timeout_s)

    def end(self) -> None:
        """No episode: frames are only remembered as `before`."""
        with self.lock:
            self.t0_ns = None
            self.pending = {}
