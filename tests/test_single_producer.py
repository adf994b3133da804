"""One producer per command stream: bind, refuse and count others, rebind, hold on interleaving.

Core tests use real Zenoh sessions in this process; the end-to-end tests run
the real bridges with a spoofing client in its own process.
"""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest

from cdf_fabric.messages import GloveJoints
from cdf_fabric.pubsub import Publisher, Subscription
from cdf_fabric.streams import GLOVE_JOINTS, GLOVE_SERVO, HAND_COMMAND, HAPTICS_COMMAND, NODE_STATUS
from glove_bridge.registers import LRA_OFF, Reg

from .conftest import wait_for_line
from .helpers.fabric import Collector, LineLog
from .helpers.glove import index_command, start_bridge, start_glove_emulator
from .helpers.hand import start_hand_emulator
from .helpers.wait import wait_until

KEY = "glove/left/joints"


def joints(value: float = 0.0, **header) -> GloveJoints:
    return GloveJoints(angles=[value] * 20, calib_hash="", **header)


def test_binds_refuses_others_and_rebinds_when_the_token_goes(fabric):
    a_s, b_s, raw_s, sub_s = fabric(), fabric(), fabric(), fabric()
    got: list[GloveJoints] = []
    sub = Subscription(sub_s, KEY, lambda m, k, t: got.append(m), spec=GLOVE_JOINTS, single_producer=True)
    a = Publisher(a_s, GLOVE_JOINTS, KEY)
    try:
        wait_until(lambda: got, every=lambda: a.put(joints(0.1)), what="first sample of A")
        assert sub.gate.bound == a.pid and all(m.pid == a.pid for m in got)
        b = Publisher(b_s, GLOVE_JOINTS, KEY)          # a second live producer: refused, counted
        wait_until(lambda: sub.drops.by_reason["foreign_producer"] >= 20, every=lambda: b.put(joints(1.4)),
                   what="refusals of B")
        raw = raw_s.declare_publisher(KEY)             # no token at all: refused, counted
        wait_until(lambda: sub.drops.by_reason["unknown_producer"] >= 5,
                   every=lambda: raw.put(joints(1.4, pid="forged", seq=1, src_ns=1, pub_ns=1).encode()),
                   what="refusals of a producer without token")
        assert all(m.angles[0] == 0.1 for m in got), "only A's samples were delivered"
        a.close()                                      # A's token goes: B is bound by its next sample
        n = len(got)
        wait_until(lambda: len(got) > n, every=lambda: b.put(joints(1.4)), what="rebinding to B")
        assert sub.gate.bound == b.pid and got[-1].angles[0] == 1.4 and sub.gate.binds == 2
        raw.undeclare()
        b.close()
    finally:
        sub.close()


def test_takeover_producer_replaces_the_bound_one_while_it_lives(fabric):
    """`cdf replay --force`: its takeover publisher is bound in place of the live producer, which is
    refused meanwhile and bound again once the takeover ends."""
    live_s, replay_s, sub_s = fabric(), fabric(), fabric()
    got: list[GloveJoints] = []
    sub = Subscription(sub_s, KEY, lambda m, k, t: got.append(m), spec=GLOVE_JOINTS, single_producer=True)
    live = Publisher(live_s, GLOVE_JOINTS, KEY)
    try:
        wait_until(lambda: got, every=lambda: live.put(joints(0.1)), what="first sample of the live producer")
        replay = Publisher(replay_s, GLOVE_JOINTS, KEY, takeover=True)
        wait_until(lambda: sub.gate.bound == replay.pid, every=lambda: live.put(joints(0.1)),
                   what="the takeover token binding the gate")
        n = len(got)
        wait_until(lambda: sub.drops.by_reason["foreign_producer"] >= 20 and len(got) > n + 20,
                   every=lambda: (live.put(joints(0.1)), replay.put(joints(0.7))), what="replay delivered")
        assert all(m.pid == replay.pid for m in got[n:]), "the live producer was delivered during the takeover"
        replay.close()                                  # the takeover ends: the live producer is bound again
        # the replay's last samples may still be in flight when its token goes: wait for a live one
        wait_until(lambda: got[-1].pid == live.pid, every=lambda: live.put(joints(0.1)),
                   what="the live producer delivered again")
        assert sub.gate.bound == live.pid and got[-1].angles[0] == 0.1
    finally:
        live.close()
        sub.close()


def test_takeover_mark_is_refused_on_a_stream_that_commands_a_glove(fabric):
    """haptics/{side}/command torques the glove: a takeover-marked producer is one more foreign producer."""
    from cdf_fabric.messages import HapticsCommand

    real_s, spoof_s, sub_s = fabric(), fabric(), fabric()
    got: list[HapticsCommand] = []
    key = "haptics/left/command"
    sub = Subscription(sub_s, key, lambda m, k, t: got.append(m), spec=HAPTICS_COMMAND, single_producer=True)
    real = Publisher(real_s, HAPTICS_COMMAND, key)
    spoof = Publisher(spoof_s, HAPTICS_COMMAND, key, takeover=True)
    idle = HapticsCommand(level=[0] * 5, lra_mode=[0xFF] * 6, lra_gain=[0xFF] * 6, ff_mode=[0] * 5,
                          ff_tension=[0.0] * 5, force=[0.0] * 5, released=True, reason="manual")
    lock = HapticsCommand(level=[3] * 5, lra_mode=[1] * 6, lra_gain=[0x7F] * 6, ff_mode=[2] * 5,
                          ff_tension=[3.0] * 5, force=[5.0] * 5, released=False, reason="")
    try:
        wait_until(lambda: got, every=lambda: real.put(idle), what="the real haptics producer bound")
        wait_until(lambda: sub.drops.by_reason["foreign_producer"] >= 20,
                   every=lambda: (spoof.put(lock), real.put(idle)), what="the takeover-marked spoofer refused")
        assert sub.gate.bound == real.pid and all(m.pid == real.pid for m in got)
    finally:
        spoof.close()
        real.close()
        sub.close()


def test_interleaved_sequence_streams_hold_until_quiet(fabric):
    """A copied producer id (a second sequence stream under the bound pid) stops delivery for a while."""
    a_s, forger_s, sub_s = fabric(), fabric(), fabric()
    got: list[GloveJoints] = []
    # the hold outlasts a loaded machine's gap between the detection and the real producer's put below
    sub = Subscription(sub_s, KEY, lambda m, k, t: got.append(m), spec=GLOVE_JOINTS, single_producer=True,
                       conflict_hold_s=5.0)
    a = Publisher(a_s, GLOVE_JOINTS, KEY)
    forger = forger_s.declare_publisher(KEY)
    try:
        wait_until(lambda: len(got) >= 5, every=lambda: a.put(joints(0.1)), what="samples of A")
        forged = joints(1.4, pid=a.pid, seq=0, src_ns=1, pub_ns=1).encode()
        wait_until(lambda: sub.drops.by_reason["interleaved"] >= 1, every=lambda: forger.put(forged),
                   what="interleaving detected")
        assert sub.gate.conflicts == 1
        n = len(got)
        a.put(joints(0.1))                             # the real producer, inside the hold: not delivered
        wait_until(lambda: sub.drops.by_reason["interleaved"] >= 2, what="hold of the real producer")
        assert len(got) == n
        wait_until(lambda: len(got) > n, timeout=15, every=lambda: a.put(joints(0.1)),
                   what="delivery after the quiet period")
        assert all(m.angles[0] == 0.1 for m in got), "no forged sample was delivered"
        a.close()
        forger.undeclare()
    finally:
        sub.close()


def test_single_producer_needs_a_concrete_key(fabric):
    with pytest.raises(ValueError, match="concrete key"):
        Subscription(fabric(), "glove/*/joints", lambda m, k, t: None, spec=GLOVE_JOINTS, single_producer=True)


def _counter(status: Collector, name: str) -> int:
    return status.items[-1][1].counters.get(name, 0) if status.items else 0


def test_glove_bridge_refuses_a_spoofed_haptics_producer(procs, router, tmp_path, zsession):
    emu, link = start_glove_emulator(procs, tmp_path, "--pose", "grasp", "--trace-writes")
    log = LineLog(emu)
    start_bridge(procs, router, link)
    session = zsession(router)
    status = Collector(session, "glove/left/status", NODE_STATUS)
    servo = Collector(session, "glove/left/servo", GLOVE_SERVO)
    pub = Publisher(session, HAPTICS_COMMAND, "haptics/left/command")
    follow = index_command([1, 1, 1, 1, 1], False)
    wait_until(lambda: any(m.mode == [1] * 5 for _, m in servo.items), timeout=15, every=lambda: pub.put(follow),
               what="the bridge following the real producer")
    spoofer = procs.helper("spoofer", "haptics", "--connect", router, "--hz", "100")
    wait_for_line(spoofer, "spoofer ready", timeout=15)
    t_spoof = time.monotonic()
    wait_until(lambda: _counter(status, "drop_foreign_producer") >= 50, timeout=20, every=lambda: pub.put(follow),
               what="refused spoofed commands in the bridge's status")
    pub.put(follow)
    assert all(w == LRA_OFF for _, v in log.writes(Reg.LRA, since=t_spoof) for w in v), "spoofed LRA reached the board"
    modes = [m.mode for t, m in servo.items if t >= t_spoof]
    assert modes and all(2 not in mode for mode in modes), f"spoofed lock reached the servos: {modes}"
    spoofer.send_signal(signal.SIGTERM)
    assert spoofer.wait(10) == 0
    pub.close()


def test_hand_bridge_follows_one_glove_and_accepts_its_restart(procs, router, tmp_path, zsession):
    _, hand_link = start_hand_emulator(procs, tmp_path, "ry-h2")
    bridge = procs.cdf("hand", "ry-h2", "--side", "left", "--port", hand_link, "--connect", router)
    wait_for_line(bridge, "running", timeout=15)
    session = zsession(router)
    commands = Collector(session, "hand/left/command", HAND_COMMAND)
    status = Collector(session, "hand/left/status", NODE_STATUS)

    def targets_since(t0: float) -> np.ndarray:
        return np.array([m.target for t, m in commands.items if t >= t0])

    glove = procs.helper("talker", "--connect", router, "--value", "0.0")
    wait_for_line(glove, "talker ready", timeout=15)
    t_flat = time.monotonic()
    wait_until(lambda: len(targets_since(t_flat)) >= 30, timeout=15, what="hand commands from the glove")
    flat = targets_since(t_flat)[-1]
    spoofer = procs.helper("spoofer", "glove", "--connect", router, "--value", "1.4")
    wait_for_line(spoofer, "spoofer ready", timeout=15)
    t_spoof = time.monotonic()
    wait_until(lambda: _counter(status, "drop_foreign_producer") >= 50, timeout=20,
               what="refused spoofed joints in the bridge's status")
    assert np.abs(targets_since(t_spoof) - flat).max() < 1e-3, "the spoofed fist reached the hand"
    spoofer.send_signal(signal.SIGTERM)
    assert spoofer.wait(10) == 0
    glove.send_signal(signal.SIGKILL)                  # the real producer crashes ...
    glove.wait(10)
    restarted = procs.helper("talker", "--connect", router, "--value", "1.0")   # ... and is started again
    wait_for_line(restarted, "talker ready", timeout=15)
    t_restart = time.monotonic()
    wait_until(lambda: any(np.abs(np.array(m.target) - flat).max() > 0.1
                           for t, m in commands.items if t >= t_restart), timeout=20,
               what="hand following the restarted glove producer")
    restarted.send_signal(signal.SIGTERM)
    assert restarted.wait(10) == 0
