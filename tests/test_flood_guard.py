"""A flood is dropped before decoding and counted; another key, and another source on the same key, keep their own budgets (safety issue 7)."""

from __future__ import annotations

import time

import pytest
import zenoh

from cdf_fabric.errors import ConfigError
from cdf_fabric.flood import (
    MAX_TRACKED_KEYS,
    NEW_SOURCE_CREDIT,
    SOURCE_IDLE_S,
    SOURCES_PER_KEY,
    FloodGuard,
    FloodLimit,
)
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


def test_a_flooding_source_does_not_use_up_the_producers_budget():
    clock = Clock()
    guard = FloodGuard(FloodLimit(rate_hz=1000.0, burst=100), clock=clock)
    producer_admitted = flood_admitted = 0
    for _ in range(2000):                     # 2 s: the producer at 500 Hz, a flooder at 50 kHz
        clock.now += 0.002
        flood_admitted += sum(guard.admit("glove/left/joints", b"") for _ in range(100))
        producer_admitted += guard.admit("glove/left/joints", b"zid-1")
    assert producer_admitted == 2000, "the producer lost samples to a flood from another source"
    assert flood_admitted <= 100 + 1000 * 4.0 + 1, flood_admitted      # its own burst + its rate, no more


def test_changing_ids_buys_no_fresh_budget():
    """A flooder with a new id per sample fills the free places, then shares one overflow bucket."""
    clock = Clock()
    guard = FloodGuard(FloodLimit(rate_hz=1000.0, burst=5000), clock=clock)
    assert guard.admit("k", b"producer")
    admitted = 0
    for i in range(20000):                    # 1 s of 20 kHz, each sample from a new id
        clock.now += 0.00005
        admitted += guard.admit("k", f"fake-{i}".encode())
    # places for SOURCES_PER_KEY - 1 fakes with a new source's credit, then the overflow's credit and its rate
    assert admitted <= SOURCES_PER_KEY * NEW_SOURCE_CREDIT + 1000 * 1.0 + 1, admitted
    assert guard.admit("k", b"producer"), "the producer kept its place"
    clock.now += SOURCE_IDLE_S + 0.1          # the fakes went quiet: their places are free again
    assert guard.admit("k", b"producer") and guard.admit("k", b"restarted-producer")


def test_a_live_producer_takes_a_place_held_by_sources_without_a_token():
    """Four ids that keep their places with a sample a second cannot push a restarted producer into the overflow."""
    clock = Clock()
    live = {b"producer-2"}
    guard = FloodGuard(FloodLimit(rate_hz=1000.0, burst=100), clock=clock, trusted=lambda s: s in live)
    for i in range(SOURCES_PER_KEY):
        assert guard.admit("k", f"squatter-{i}".encode())
    for _ in range(200):                       # the overflow is flooded meanwhile
        guard.admit("k", b"")
    admitted = 0
    for _ in range(500):                       # 1 s: the producer at 500 Hz, squatters keep their places
        clock.now += 0.002
        for i in range(SOURCES_PER_KEY):
            guard.admit("k", f"squatter-{i}".encode())
        guard.admit("k", b"")
        admitted += guard.admit("k", b"producer-2")
    assert admitted == 500, admitted
    untrusted = FloodGuard(FloodLimit(rate_hz=1000.0, burst=100), clock=clock)
    for i in range(SOURCES_PER_KEY):
        untrusted.admit("k", f"squatter-{i}".encode())
    for _ in range(300):
        untrusted.admit("k", b"")
    assert not untrusted.admit("k", b"producer-2"), "without token knowledge it shares the flooded overflow"


def test_an_oversized_attachment_is_the_overflow_source():
    clock = Clock()
    guard = FloodGuard(FloodLimit(rate_hz=1.0, burst=1), clock=clock)
    assert guard.admit("k", b"x" * 1000) and not guard.admit("k", b"y" * 1000), "both are the one overflow source"
    assert guard.admit("k", b"producer")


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


def test_the_producer_is_delivered_through_a_flood_from_another_client(fabric):
    """Over Zenoh: our Publisher attaches its id; a foreign flood on its key is dropped, it is not."""
    producer_side, flooder_side, receiver = fabric(), fabric(), fabric()
    limit = FloodLimit(rate_hz=200.0, burst=50)
    got: list[GloveJoints] = []
    sub = Subscription(receiver, "glove/left/joints", lambda m, k, t: got.append(m), spec=GLOVE_JOINTS, flood=limit)
    raw = flooder_side.declare_publisher("glove/left/joints", congestion_control=zenoh.CongestionControl.BLOCK)
    producer = Publisher(producer_side, GLOVE_JOINTS, "glove/left/joints")
    flood = GloveJoints(angles=[0.0] * 20, calib_hash="", seq=1, src_ns=1, pub_ns=1).encode()
    try:
        routed(lambda: producer.put(GloveJoints(angles=[0.1] * 20, calib_hash="")), sub)
        first_seq = producer.sent
        sent = 0
        base = sub.received
        for n in range(100):                    # the producer at its pace, 100 flood samples between each
            for _ in range(100):
                raw.put(flood)
            producer.put(GloveJoints(angles=[0.1] * 20, calib_hash=""))
            sent += 1
            # each round reaches the subscription before the next: the guard is what is tested, not the
            # transport (on a starved machine a flood faster than the receiver reads fills the one TCP
            # link, and Zenoh then drops the producer's drop-on-congestion samples before any guard)
            wait_until(lambda n=n: sub.received >= base + 101 * (n + 1), 20, what=f"flood round {n} received")
        wait_until(lambda: sum(m.seq >= first_seq for m in got) >= sent, 20, interval=0.05,
                   detail=lambda: f"{sum(m.seq >= first_seq for m in got)} of {sent} producer samples, "
                                  f"drops {dict(sub.drops.by_reason)}",
                   what="every producer sample delivered")
        assert sub.drops.by_reason["flood"] > 0, "10000 flood samples must exceed a 50-sample bucket"
    finally:
        raw.undeclare()
        producer.close()
        sub.close()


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
