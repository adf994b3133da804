"""Queueing delay without synchronised clocks (cdf_fabric.lag) and the consumers that hold on it."""

from __future__ import annotations

import time

from cdf_fabric.lag import QueueingDelay
from cdf_fabric.messages import GloveJoints
from cdf_fabric.pubsub import Latest

OFFSET_NS = 37_000_000_000 + 123_456      # the publisher's clock is 37 s behind: it must not matter


def test_offset_cancels_and_a_queue_shows_as_its_wait():
    q = QueueingDelay()
    path_ns = 5_000_000
    for i in range(100):                                  # 1 s at 100 Hz, no queue
        pub = 1_000_000_000 + i * 10_000_000
        assert q.observe("p", pub, pub + OFFSET_NS + path_ns, i * 0.01) == 0.0
    for i in range(100, 200):                             # a queue grows by 60 ms per second
        pub = 1_000_000_000 + i * 10_000_000
        wait_ns = (i - 100) * 600_000
        got = q.observe("p", pub, pub + OFFSET_NS + path_ns + wait_ns, i * 0.01)
        assert abs(got - wait_ns / 1e9) < 1e-9


def test_a_standing_queue_stays_visible_for_the_window_and_a_new_producer_starts_afresh():
    q = QueueingDelay(window_s=60.0, bucket_s=10.0)
    assert q.observe("p", 1, 1 + OFFSET_NS, 0.0) == 0.0
    for t in range(1, 55):                                # 54 s of samples that all waited 6 s
        assert abs(q.observe("p", t, t + OFFSET_NS + 6_000_000_000, float(t)) - 6.0) < 1e-9
    assert q.observe("p", 100, 100 + OFFSET_NS + 6_000_000_000, 100.0) == 0.0, "the window forgot the fast sample"
    assert q.observe("other", 5, 5 + OFFSET_NS + 6_000_000_000, 101.0) == 0.0, "a new producer has no history"
    assert q.observe("p", 0, 999, 102.0) == 0.0, "no pub_ns: nothing to judge"


def _sample(pub_ns: int) -> GloveJoints:
    msg = GloveJoints(angles=[0.0] * 20, calib_hash="")
    msg.pid, msg.pub_ns, msg.src_ns = "zid-1", pub_ns, pub_ns
    return msg


def test_latest_treats_a_queued_sample_as_stale_and_counts_it():
    latest = Latest(max_queue_s=0.2)
    now = time.time_ns()
    latest(_sample(now - OFFSET_NS), "glove/left/joints", now)                      # fastest: the base
    assert latest.get(0.2) is not None
    latest(_sample(now - OFFSET_NS - 150_000_000), "glove/left/joints", now)        # waited 150 ms: still fresh
    assert latest.get(0.2) is not None and latest.late == 0
    latest(_sample(now - OFFSET_NS - 6_000_000_000), "glove/left/joints", now)      # waited 6 s: arrives now, stale
    assert latest.get(0.2) is None and latest.late == 1 and latest.queued_s > 5.9
    latest(_sample(now - OFFSET_NS), "glove/left/joints", now)                      # the queue drained
    assert latest.get(0.2) is not None and latest.late == 1
    plain = Latest()
    plain(_sample(now - OFFSET_NS - 6_000_000_000), "glove/left/joints", now)
    assert plain.get(0.2) is not None, "without max_queue_s only arrival age counts"


def test_hand_holds_on_glove_samples_that_arrive_steadily_but_late(procs, router, tmp_path, zsession):
    """A transport that buffers (QUIC on a lossy link) delivers a steady stream of old samples.

    Arrival-based staleness never fires on it; the hand must hold all the same. The producer here
    stamps its samples as a queue would leave them: published `delay` before they arrive.
    """
    import zenoh

    from cdf_fabric.pubsub import Publisher
    from cdf_fabric.streams import GLOVE_JOINTS, HAND_COMMAND, NODE_STATUS

    from .conftest import wait_for_line
    from .helpers.fabric import Collector
    from .helpers.hand import start_hand_emulator
    from .helpers.wait import wait_until

    _, link = start_hand_emulator(procs, tmp_path, "ry-h2")
    bridge = procs.cdf("hand", "ry-h2", "--side", "left", "--port", link, "--connect", router)
    wait_for_line(bridge, "running")
    session = zsession(router)
    status = Collector(session, "hand/left/status", NODE_STATUS)
    commands = Collector(session, "hand/left/command", HAND_COMMAND)
    producer = Publisher(session, GLOVE_JOINTS, "glove/left/joints")     # its id and liveliness token
    raw = session.declare_publisher("glove/left/joints", congestion_control=zenoh.CongestionControl.BLOCK)
    seq = [0]

    def put(delay_s: float) -> None:
        now = time.time_ns()
        msg = GloveJoints(angles=[0.3] * 20, calib_hash="", seq=seq[0], pid=producer.pid,
                          src_ns=now - int(delay_s * 1e9), pub_ns=now - int(delay_s * 1e9))
        seq[0] += 1
        raw.put(msg.encode(), attachment=producer.pid.encode())

    def counters():
        return status.items[-1][1].counters if status.items else {}

    try:
        wait_until(lambda: commands.items and not commands.items[-1][1].holding, 20, interval=0.01,
                   every=lambda: put(0.0), what="the hand following fresh samples")
        holds = counters().get("stale_holds", 0)
        wait_until(lambda: counters().get("late_glove_samples", 0) > 0 and counters().get("stale_holds", 0) > holds,
                   20, interval=0.01, every=lambda: put(1.0),
                   detail=lambda: f"counters {counters()}", what="a hold on samples that waited 1 s on the way")
        n = len(commands.items)
        wait_until(lambda: len(commands.items) > n + 10, 10, interval=0.01, every=lambda: put(1.0),
                   what="commands while the late samples keep coming")
        assert all(m.holding for _, m in commands.items[n:]), "a sample 1 s late reached the hand"
        wait_until(lambda: commands.items and not commands.items[-1][1].holding, 20, interval=0.01,
                   every=lambda: put(0.0), what="following again once the queue drained")
    finally:
        raw.undeclare()
        producer.close()


def test_haptics_releases_on_hand_currents_that_arrive_steadily_but_late(procs, router, zsession):
    """Force feedback computed from a current seconds old would pull on a finger for a contact long gone."""
    import zenoh

    from cdf_fabric.messages import HandCurrent
    from cdf_fabric.pubsub import Publisher
    from cdf_fabric.streams import HAND_CURRENT, HAPTICS_COMMAND, HAPTICS_RELEASE, NODE_STATUS

    from .conftest import wait_for_line
    from .helpers.fabric import Collector
    from .helpers.wait import wait_until

    haptics = procs.cdf("haptics", "--side", "left", "--connect", router)
    wait_for_line(haptics, "running")
    session = zsession(router)
    releases = Collector(session, "haptics/left/release", HAPTICS_RELEASE)
    commands = Collector(session, "haptics/left/command", HAPTICS_COMMAND)
    status = Collector(session, "haptics/*/status", NODE_STATUS)
    producer = Publisher(session, HAND_CURRENT, "hand/left/current")
    raw = session.declare_publisher("hand/left/current", congestion_control=zenoh.CongestionControl.BLOCK)
    seq = [0]

    def put(delay_s: float) -> None:
        now = time.time_ns()
        msg = HandCurrent(hand="ry-h2", current=[0.02] * 6, force=[0.3] * 6, seq=seq[0], pid=producer.pid,
                          src_ns=now - int(delay_s * 1e9), pub_ns=now - int(delay_s * 1e9))
        seq[0] += 1
        raw.put(msg.encode(), attachment=producer.pid.encode())
        time.sleep(0.01)                  # the producer's pace (100 Hz), not a synchronisation

    def counters():
        return status.items[-1][1].counters if status.items else {}

    try:
        wait_until(lambda: commands.items and not commands.items[-1][1].released, 20, interval=0.0,
                   every=lambda: put(0.0), what="haptics armed on fresh currents")
        n_releases = len(releases.items)
        wait_until(lambda: len(releases.items) > n_releases and counters().get("late_currents", 0) > 0, 20,
                   interval=0.0, every=lambda: put(2.0),
                   detail=lambda: f"counters {counters()}, releases {[r.reason for _, r in releases.items]}",
                   what="a release on currents that waited 2 s on the way")
        assert releases.items[-1][1].reason == "stale_hand", releases.items[-1][1]
        end = time.monotonic() + 1.0
        while time.monotonic() < end:     # one more second of late currents: still one release, still released
            put(2.0)
        assert len(releases.items) == n_releases + 1, [r.reason for _, r in releases.items]
        assert commands.items[-1][1].released
    finally:
        raw.undeclare()
        producer.close()
