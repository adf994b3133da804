"""Haptics never stalls on a slow link, never mistakes unusable data for fresh data (processes)."""

from __future__ import annotations

import signal
import threading
import time

import pytest

from cdf_fabric.messages import HandCurrent
from cdf_fabric.pubsub import Publisher
from cdf_fabric.streams import HAND_CURRENT, HAPTICS_COMMAND

from .conftest import wait_for_line
from .helpers.fabric import Collector
from .helpers.haptics_watch import start_left_haptics
from .helpers.wait import wait_until


class HandCurrentTalker:
    """Publishes hand/left/current at about 200 Hz from the test; `set()` changes what it says."""

    def __init__(self, session):
        self.pub = Publisher(session, HAND_CURRENT, "hand/left/current")
        self.hand, self.current = "ry-h2", [0.0] * 6
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run)
        self.thread.start()

    def set(self, hand: str, current: list[float]) -> None:
        self.hand, self.current = hand, current

    def _run(self) -> None:
        while not self.stop.wait(0.005):          # the stream's pace, not synchronisation
            hand, current = self.hand, self.current
            self.pub.put(HandCurrent(hand=hand, current=current, force=[c / 0.065 for c in current]))

    def close(self) -> None:
        self.stop.set()
        self.thread.join()
        self.pub.close()


@pytest.fixture
def talker(router, zsession):
    t = HandCurrentTalker(zsession(router))
    yield t
    t.close()


def _newest(collector):
    return collector.items[-1][1] if collector.items else None


def test_congested_release_link_cannot_stall_commands(procs, router, zsession, talker):
    """A release event stuck on a blocking link must not hold up the commands (the safety path)."""
    haptics = procs.helper("congested_release", "haptics", "--side", "left", "--force-cap", "0.8",
                           "--connect", router)
    wait_for_line(haptics, "running")
    commands = Collector(zsession(router), "haptics/left/command", HAPTICS_COMMAND)
    wait_until(lambda: (c := _newest(commands)) and not c.released, what="an active command")
    talker.set("ry-h2", [0.0, 0.0, 0.2, 0.0, 0.0, 0.0])          # index at ~3 N: over the 0.8 N cap
    wait_until(lambda: (c := _newest(commands)) and c.released and c.reason == "force_cap",
               what="the force-cap release on the command stream")
    n = len(commands.items)
    wait_until(lambda: len(commands.items) >= n + 25, what="keepalives while the release event is stuck")
    talker.set("ry-h2", [0.0] * 6)
    wait_until(lambda: (c := _newest(commands)) and not c.released, what="re-arm after the quiet period")
    haptics.send_signal(signal.SIGTERM)
    assert haptics.wait(10) == 0, "a stuck release event must not hang the shutdown either"
    assert commands.items[-1][1].released and commands.items[-1][1].reason == "shutdown"


def test_unusable_hand_data_is_stale_data(procs, router, zsession, talker):
    """Messages that yield no force (a hand the policy has no finger map for) must not keep haptics armed."""
    watch = start_left_haptics(procs, router, zsession)
    commands, events, status = watch.commands, watch.releases, watch.status
    wait_until(lambda: (c := _newest(commands)) and not c.released, what="an active command")
    talker.set("shadow-sim", [0.0] * 24)                           # valid on the wire, no force from it
    wait_until(lambda: (c := _newest(commands)) and c.released and c.reason == "stale_hand",
               what="a stale_hand release")
    wait_until(lambda: any(e.reason == "stale_hand" for _, e in events.items), what="the release event")
    wait_until(lambda: (s := _newest(status)) and s.counters.get("left_unsupported_hand", 0) > 10,
               what="unsupported messages counted")
    talker.set("ry-h2", [0.0] * 6)
    wait_until(lambda: (c := _newest(commands)) and not c.released, what="active again on usable data")


def test_stale_gap_does_not_lift_a_force_cap_latch(procs, router, zsession, talker):
    """force cap, then the hand data stops, then comes back quiet: still force_cap until 0.5 s of quiet."""
    haptics = procs.cdf("haptics", "--side", "left", "--force-cap", "0.8", "--connect", router)
    wait_for_line(haptics, "running")
    commands = Collector(zsession(router), "haptics/left/command", HAPTICS_COMMAND)
    wait_until(lambda: (c := _newest(commands)) and not c.released, what="an active command")
    talker.set("ry-h2", [0.0, 0.0, 0.2, 0.0, 0.0, 0.0])
    wait_until(lambda: (c := _newest(commands)) and c.reason == "force_cap", what="force_cap")
    talker.stop.set()
    talker.thread.join()
    wait_until(lambda: len(commands.items) > 10 and all(m.reason == "force_cap" for _, m in commands.items[-5:])
               and (time.monotonic() - commands.items[-1][0]) < 0.1, what="keepalives during the gap")
    time.sleep(0.3)                      # a gap longer than the 100 ms staleness limit (the scenario, not sync)
    assert commands.items[-1][1].reason == "force_cap", "the latched reason stays while the data is stale"
    t_back = time.monotonic()
    talker.stop.clear()
    talker.set("ry-h2", [0.0] * 6)
    talker.thread = threading.Thread(target=talker._run)
    talker.thread.start()
    wait_until(lambda: (c := _newest(commands)) and not c.released, what="re-arm")
    first_active = next(t for t, m in commands.items if t > t_back and not m.released)
    assert first_active - t_back >= 0.5, "fresh quiet data for the whole re-arm period first"
    assert all(m.reason == "force_cap" for t, m in commands.items if t_back < t < first_active)
