"""The monitor proves it is alive while it logs, not only between batches.

It runs niced; on a saturated machine one batch can take many seconds of wall
time. A beat only between batches made a starved monitor look hung, and the
supervisor killed it mid-episode (CI: "monitor: heartbeat stopped 15.1 s ago").
"""

from __future__ import annotations

import threading
import time
from types import SimpleNamespace

from cdf_fabric import messages as m
from cdf_fabric.counters import Counters
from cdf_fabric.heartbeat import Heartbeat, read_beat_ns
from cdf_fabric.pubsub import DropCounter
from rig_monitor.node import log_batch

ITEM_S = 0.02          # one slow item: longer than the heartbeat's 10 ms rate limit


class SlowLogger:
    """Stands in for rerun logging on a starved CPU; notes the heartbeat each item saw."""

    def __init__(self, path):
        self.path, self.beats_seen = path, []

    def handle(self, key, msg, recv_ns):
        self.beats_seen.append(read_beat_ns(self.path))
        time.sleep(ITEM_S)


def test_a_long_batch_keeps_the_heartbeat_fresh(tmp_path):
    path = tmp_path / "monitor.beat"
    heartbeat = Heartbeat(path)
    node = SimpleNamespace(beat=heartbeat.beat, drops=DropCounter(), counters=Counters())
    payload = m.GloveJoints(angles=[0.01 * i for i in range(20)], calib_hash="abcd").encode()
    batch = [("glove/left/joints", payload, time.time_ns())] * 25
    batch.insert(10, ("glove/left/joints", b"\xc1", time.time_ns()))     # a malformed one is dropped, the beat goes on
    logger = SlowLogger(path)
    try:
        log_batch(batch, logger, node, "")
    finally:
        heartbeat.close()
    assert len(logger.beats_seen) == 25
    assert sum(node.drops.snapshot().values()) >= 1
    # each item is logged after a beat of its own: the beat advances through the batch
    assert len(set(logger.beats_seen)) == 25, logger.beats_seen


class StoppingLogger:
    """Logs normally and asks for a stop after `stop_after` items, as a signal arriving mid-batch would."""

    def __init__(self, stop, stop_after):
        self.stop, self.stop_after, self.handled = stop, stop_after, 0

    def handle(self, key, msg, recv_ns):
        self.handled += 1
        if self.handled == self.stop_after:
            self.stop.set()


def test_a_stop_mid_batch_leaves_the_rest_unlogged_when_asked():
    """A stopping web monitor must not spend a starved CPU's seconds on a backlog its viewer loses anyway."""
    payload = m.GloveJoints(angles=[0.0] * 20, calib_hash="abcd").encode()
    batch = [("glove/left/joints", payload, time.time_ns())] * 40
    node = SimpleNamespace(beat=lambda: None, drops=DropCounter(), counters=Counters())

    stop = threading.Event()
    logger = StoppingLogger(stop, stop_after=5)
    assert log_batch(batch, logger, node, "", stop_early=stop) == 35
    assert logger.handled == 5

    stop = threading.Event()      # a file or a local viewer (no stop_early): every queued row is logged
    logger = StoppingLogger(stop, stop_after=5)
    assert log_batch(batch, logger, node, "") == 0
    assert logger.handled == 40
