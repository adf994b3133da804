"""A flood on one key is dropped before decoding and counted; another key keeps its own budget (safety issue 7)."""

from __future__ import annotations

import time

import pytest
import zenoh

from cdf_fabric.errors import ConfigError
from cdf_fabric.flood import MAX_TRACKED_KEYS, FloodGuard, FloodLimit
from cdf_fabric.messages import GloveJoints
from cdf_fabric.pubsub import Publisher, Subscription
from cdf_fabric.streams import GLOVE_JOINTS

from .helpers.fabric import routed
from .helpers.wait import wait_until


class Clock:
    """A clock the test advances by hand (the guard's only input besides the keys)."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_bucket_admits_the_burst_then_the_rate():
    clock = Clock()
    guard = FloodGuard(FloodLimit(rate_hz=128.0, burst=10), clock=clock)
    assert [guard.admit("k") for _ in range(12)] == [True] * 10 + [False] * 2
    clock.now += 0.0625                    # 8 tokens back (binary-exact times: no rounding in the count)
    assert sum(guard.admit("k") for _ in range(20)) == 8
    assert guard.admit("other"), "another key has its own bucket"
    clock.now += 3600.0                    # a long silence refills only up to the burst
    assert sum(guard.admit("k") for _ in range(50)) == 10


def test_a_backlog_after_a_link_cut_is_not_a_flood():
    """A 5 s cut of a 600 Hz stream arrives as one burst of 3000 samples when the link returns."""
    clock = Clock()
    guard = FloodGuard(clock=clock)            # the defaults every Subscription uses
    for _ in range(600):                       # 1 s of normal traffic
        clock.now += 1 / 600
        assert guard.admit("glove/left/joints")
    clock.now += 5.0                           # the cut
    assert all(guard.admit("glove/left/joints") for _ in range(3000)), "the backlog was counted as a flood"


def test_a_steady_stream_below_the_limit_is_never_dropped():
    clock = Clock()
    guard = FloodGuard(FloodLimit(rate_hz=5000.0, burst=1000), clock=clock)
    admitted = 0
    for _ in range(20000):                 # 20 s of a 1 kHz stream, the fastest of the contract
        clock.now += 0.001
        admitted += guard.admit("glove/left/joints")
    assert admitted == 20000


def test_tracked_keys_are_bounded():
    guard = FloodGuard(FloodLimit(rate_hz=1.0, burst=1))
    for i in range(MAX_TRACKED_KEYS * 3):
        guard.admit(f"k/{i}")
    assert len(guard._buckets) == MAX_TRACKED_KEYS


@pytest.mark.parametrize("bad", [dict(rate_hz=0), dict(rate_hz=float("nan")), dict(burst=0), dict(burst=1.5)])
def test_bad_limits_are_refused(bad):
    with pytest.raises(ConfigError):
        FloodLimit(**bad)


def test_flood_over_zenoh_is_dropped_undecoded_and_counted(fabric):
    sender, receiver = fabric(), fabric()
    limit = FloodLimit(rate_hz=200.0, burst=50)
    flooded, quiet = [], []
    sub = Subscription(receiver, "glove/left/joints", lambda m, k, t: flooded.append(m), spec=GLOVE_JOINTS,
                       flood=limit)
    other = Subscription(receiver, "glove/right/joints", lambda m, k, t: quiet.append(m), spec=GLOVE_JOINTS,
                         flood=limit)
    # block, not drop: every flood sample must reach the subscriber, so the count is exact
    raw = sender.declare_publisher("glove/left/joints", congestion_control=zenoh.CongestionControl.BLOCK)
    good = Publisher(sender, GLOVE_JOINTS, "glove/right/joints")
    payload = GloveJoints(angles=[0.0] * 20, calib_hash="", seq=1, src_ns=1, pub_ns=1).encode()
    sent = 5000
    try:
        routed(lambda: raw.put(payload), sub)
        base, started = sub.received, time.monotonic()
        for _ in range(sent):
            raw.put(payload)
        good.put(GloveJoints(angles=[0.2] * 20, calib_hash=""))
        # `received` counts a sample before its handler runs: wait until each is handled or dropped
        wait_until(lambda: sub.drops.by_reason["flood"] + len(flooded) >= base + sent and quiet, 20,
                   what="the flood and the other key's sample")
        elapsed = time.monotonic() - started
        floods = sub.drops.by_reason["flood"]
        assert sub.received == base + sent and floods + len(flooded) == base + sent
        assert floods > 0, "a 5000-sample burst must exceed a 50-sample bucket"
        # nothing beyond the budget was decoded, whatever the machine's speed
        assert len(flooded) - base <= limit.burst + limit.rate_hz * elapsed + 1
        assert sub.drops.snapshot()["drop_flood"] == floods
        assert [m.angles for m in quiet] == [[0.2] * 20] and other.drops.total == 0
    finally:
        raw.undeclare()
        good.close()
        sub.close()
        other.close()


def test_guard_off_delivers_everything(fabric):
    sender, receiver = fabric(), fabric()
    got = []
    sub = Subscription(receiver, "glove/left/joints", lambda m, k, t: got.append(m), spec=GLOVE_JOINTS, flood=None)
    raw = sender.declare_publisher("glove/left/joints", congestion_control=zenoh.CongestionControl.BLOCK)
    payload = GloveJoints(angles=[0.0] * 20, calib_hash="", seq=1, src_ns=1, pub_ns=1).encode()
    try:
        base = routed(lambda: raw.put(payload), sub)
        for _ in range(2000):
            raw.put(payload)
        # `received` counts a sample before its handler runs: wait for the handlers
        wait_until(lambda: len(got) >= base + 2000, 20, what="2000 samples handled")
        assert len(got) == sub.received == base + 2000 and sub.drops.total == 0
    finally:
        raw.undeclare()
        sub.close()
