"""Counters read by the status thread while other threads write them; the demo's bounded latency record."""

from __future__ import annotations

import threading

import numpy as np

from cdf_cli.launch.demo import LatencySamples
from cdf_fabric.counters import Counters
from cdf_fabric.node import Node, NodeIdentity
from cdf_fabric.session import ZenohConfig
from glove_bridge.board import BoardConfig, GloveBoard
from hand_bridges.driver import HandDriver

MAX_READS = 300


def _race(counters, read) -> tuple[list[Exception], int]:
    """One thread inserts new keys and bumps a shared one while this thread reads as the status thread does.

    At most MAX_READS reads: each copies every key so far, and on a busy machine an unbounded reader
    copied the growing dict for a minute (one CI run). An unlocked dict fails within a few reads."""
    done = threading.Event()
    errors: list[Exception] = []

    def writer() -> None:
        for i in range(50_000):
            counters[f"k{i}"] += 1
        done.set()

    t = threading.Thread(target=writer)
    t.start()
    reads = 0
    while not done.is_set() and reads + len(errors) < MAX_READS:
        try:
            read()
            reads += 1
        except RuntimeError as exc:        # "dictionary changed size during iteration"
            errors.append(exc)
    t.join()
    return errors, reads


def test_bridge_counters_can_be_read_while_the_loop_adds_keys() -> None:
    board = GloveBoard(BoardConfig(port="loop://"))
    driver = HandDriver((1, 2), transport=None)
    for counters in (board.counters, driver.counters):
        # the bridges' own status lambdas: {f"board_{k}": v for k, v in board.counters.items()}
        errors, reads = _race(counters, lambda c=counters: {f"x_{k}": v for k, v in c.items()})
        assert not errors and reads > 0


def test_node_status_reads_counters_under_the_lock() -> None:
    node = Node(NodeIdentity("t", "both"), ZenohConfig(mode="peer"), handle_signals=False)
    errors, _ = _race(node.counters, node.status_message)
    assert not errors
    assert node.status_message().counters["k49999"] == 1


def test_incr_is_atomic_across_threads() -> None:
    c = Counters()
    threads = [threading.Thread(target=lambda: [c.incr("n") for _ in range(20_000)]) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert c["n"] == 80_000 and c["missing"] == 0 and "missing" not in c


def test_demo_latency_record_is_bounded_and_uniform() -> None:
    lat = LatencySamples(recent=200, reservoir=2000)
    values = np.arange(50_000, dtype=float)
    for v in values:
        lat.add(v)
    assert lat.count == 50_000 and len(lat.recent) == 200 and len(lat.reservoir) == 2000
    assert list(lat.recent) == list(values[-200:])
    # a uniform sample of the whole run, not the first or last values
    assert abs(np.median(lat.reservoir) - np.median(values)) < 0.05 * len(values)
