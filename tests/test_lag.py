"""Queueing delay without synchronised clocks (cdf_fabric.lag) and the consumers that hold on it."""

from __future__ import annotations

import time

from cdf_fabric.lag import QueueingDelay
from cdf_fabric.messages import GloveJoints
from cdf_fabric.pubsub import Latest

OFFSET_NS = 37_000_000_000 + 123_456      # the publisher's clock is 37 s behind: it must not matter


class Stream:
    """One producer's samples at 100 Hz as a receiver sees them: its clock OFFSET_NS behind, 5 ms path."""

    def __init__(self, q: QueueingDelay, pid: str = "p"):
        self.q, self.pid, self.seq, self.t = q, pid, 0, 0.0

    def sample(self, wait_s: float = 0.0, skip: int = 0, offset_ns: int = OFFSET_NS) -> float:
        self.seq += 1 + skip
        self.t += 0.01 * (1 + skip)
        pub = 1_000_000_000 + int(self.t * 1e9)
        return self.q.observe(self.pid, self.seq, pub, pub + offset_ns + 5_000_000 + int(wait_s * 1e9), self.t)


def test_offset_cancels_and_a_queue_shows_as_its_wait():
    s = Stream(QueueingDelay())
    assert all(s.sample() == 0.0 for _ in range(100))
    for i in range(100):                                  # a queue grows by 6 ms per sample
        assert abs(s.sample(wait_s=0.006 * i) - 0.006 * i) < 2e-4     # the base ages by DRIFT (1 us per sample)


def test_a_standing_queue_stays_visible():
    """Ten minutes of samples that all waited 6 s (the link drops some: gaps) never become the base."""
    s = Stream(QueueingDelay())
    for _ in range(100):
        s.sample()
    got = [s.sample(wait_s=6.0, skip=1) for _ in range(30_000)]          # 600 s
    assert min(got) > 5.9, min(got)


def test_a_clock_step_is_followed_after_a_few_seconds_and_a_queue_is_not():
    q = QueueingDelay()
    s = Stream(q)
    for _ in range(100):
        s.sample()
    stepped = [s.sample(offset_ns=OFFSET_NS + 2_000_000_000) for _ in range(1000)]    # 10 s, no gap
    assert stepped[0] > 1.9 and stepped[-1] == 0.0 and q.rebases == 1
    late = sum(x > 0.3 for x in stepped)
    assert 450 <= late <= 550, f"held for {late / 100:.1f} s, REBASE_S is 5 s"


def test_one_forged_future_sample_does_not_lower_the_base():
    s = Stream(QueueingDelay())
    for _ in range(100):
        s.sample()
    s.sample(wait_s=-30.0)                                 # pub_ns 30 s in the future
    assert all(s.sample() < 0.001 for _ in range(100)), "real samples now read as queued"


def test_each_producer_keeps_its_own_estimate():
    q = QueueingDelay()
    a, b = Stream(q, "a"), Stream(q, "b")
    for _ in range(100):
        a.sample()
        b.sample(offset_ns=OFFSET_NS + 7_000_000_000)     # another machine, another clock
    assert a.sample(wait_s=1.0) > 0.99 and b.sample() == 0.0
    assert q.observe("c", 1, 0, 123, 1.0) == 0.0, "no pub_ns: nothing to judge"


_SEQ = [0]


def _sample(pub_ns: int) -> GloveJoints:
    msg = GloveJoints(angles=[0.0] * 20, calib_hash="")
    _SEQ[0] += 1
    msg.pid, msg.pub_ns, msg.src_ns, msg.seq = "zid-1", pub_ns, pub_ns, _SEQ[0]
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
    from cdf_fabric.streams import HAND_CURRENT

    from .helpers.haptics_watch import start_left_haptics
    from .helpers.wait import wait_until

    watch = start_left_haptics(procs, router, zsession)
    session, releases, commands, status = watch.session, watch.releases, watch.commands, watch.status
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
        wait_until(lambda: len(releases.items) > n_releases and counters().get("left_late_currents", 0) > 0, 20,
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
