"""hand emulator (object) -> hand bridge -> haptics -> glove bridge -> glove emulator, as processes."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

from cdf_fabric.messages import NodeStatus
from cdf_fabric.pubsub import Publisher
from cdf_fabric.streams import GLOVE_SERVO, HAPTICS_COMMAND, HAPTICS_RELEASE, NODE_STATUS
from glove_bridge.registers import LRA_OFF, Reg

from .conftest import wait_for_line
from .helpers.fabric import Collector, LineLog
from .helpers.glove import start_glove_emulator
from .helpers.hand import start_hand_emulator


def full_rig(procs, router, tmp_path, haptics_args=(), objects=("index:0.4",)):
    glove_emu, glove_link = start_glove_emulator(procs, tmp_path, "--pose-sequence", "flat,fist,flat",
                                                 "--noise", "0", "--drift", "0", "--trace-writes")
    writes = LineLog(glove_emu)
    extra = [a for o in objects for a in ("--object", o)]
    _, hand_link = start_hand_emulator(procs, tmp_path, "ry-h2", *extra)
    glove = procs.cdf("glove", "--side", "left", "--port", glove_link, "--connect", router)
    hand = procs.cdf("hand", "ry-h2", "--side", "left", "--port", hand_link, "--connect", router)
    haptics = procs.cdf("haptics", "--side", "left", "--connect", router, *haptics_args)
    for proc, ready in ((glove, "running"), (hand, "running"), (haptics, "running")):
        wait_for_line(proc, ready)
    return glove_emu, writes, glove, hand, haptics


def test_contact_drives_lra_then_servo_lock_then_releases(procs, router, tmp_path, zsession):
    glove_emu, writes, glove, hand, haptics = full_rig(procs, router, tmp_path)
    session = zsession(router)
    commands = Collector(session, "haptics/left/command", HAPTICS_COMMAND)
    servo = Collector(session, "glove/left/servo", GLOVE_SERVO)
    time.sleep(1.5)
    assert all(m.level == [0] * 5 and not m.released for _, m in commands.items[-10:]), "flat hand: no feedback"
    t_fist = time.monotonic()
    glove_emu.send_signal(signal.SIGUSR1)            # operator closes the hand onto the object
    time.sleep(2.0)
    levels = [m.level[1] for t, m in commands.items if t > t_fist]
    assert 3 in levels, f"index never reached cable force feedback: {sorted(set(levels))}"
    lra_index = [v[1] for t, v in writes.writes(Reg.LRA, since=t_fist)]
    assert any(w != LRA_OFF for w in lra_index), "the glove never received an LRA waveform for the index"
    assert all(v[0] == LRA_OFF for _, v in writes.writes(Reg.LRA, since=t_fist)), "thumb touched nothing"
    locked = [m for t, m in servo.items if t > t_fist and m.mode[1] == 2]
    assert locked, "index servo never locked"
    # while locked, the index target written to the board stays put (cable length at contact, minus tension)
    t_lock = next(t for t, m in servo.items if t > t_fist and m.mode[1] == 2)
    index_targets = [v[1] for t, v in writes.writes(Reg.SERVO_TARGETS, since=t_lock + 0.3)]
    assert index_targets and max(index_targets) - min(index_targets) <= 2 * 40, index_targets[:5]
    t_open = time.monotonic()
    glove_emu.send_signal(signal.SIGUSR1)            # operator opens the hand: contact ends
    time.sleep(1.5)
    after = [m for t, m in commands.items if t > t_open + 1.0]
    assert after and all(m.level == [0] * 5 and m.ff_mode == [1] * 5 for m in after)
    assert writes.writes(Reg.LRA, since=t_open)[-1][1] == [LRA_OFF] * 6
    assert servo.items[-1][1].mode[1] == 1, "back to transparent following"
    for proc in (haptics, hand, glove):
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(5) == 0


def _release_events(session):
    return Collector(session, "haptics/left/release", HAPTICS_RELEASE)


def test_manual_release_and_resume(procs, router, tmp_path, zsession):
    full_rig(procs, router, tmp_path)
    session = zsession(router)
    commands = Collector(session, "haptics/left/command", HAPTICS_COMMAND)
    events = _release_events(session)
    time.sleep(1.0)
    out = subprocess.run([sys.executable, "-m", "cdf_cli", "haptics", "release", "--side", "left",
                          "--connect", router], capture_output=True, text=True, timeout=20)
    assert out.returncode == 0 and "left: manual" in out.stdout, out.stdout + out.stderr
    time.sleep(0.3)
    assert events.items and events.items[-1][1].reason == "manual"
    assert commands.items[-1][1].released and commands.items[-1][1].reason == "manual"
    time.sleep(0.5)
    assert commands.items[-1][1].released, "manual release must latch"
    out = subprocess.run([sys.executable, "-m", "cdf_cli", "haptics", "resume", "--side", "left",
                          "--connect", router], capture_output=True, text=True, timeout=20)
    assert out.returncode == 0 and "left: active" in out.stdout
    time.sleep(0.3)
    assert not commands.items[-1][1].released


def test_release_on_stale_hand_data(procs, router, tmp_path, zsession):
    _, writes, _, hand, _ = full_rig(procs, router, tmp_path)
    session = zsession(router)
    commands = Collector(session, "haptics/left/command", HAPTICS_COMMAND)
    events = _release_events(session)
    time.sleep(1.0)
    assert not commands.items[-1][1].released
    t_kill = time.monotonic()
    hand.send_signal(signal.SIGKILL)
    time.sleep(1.0)
    stale = [t for t, m in events.items if m.reason == "stale_hand" and t > t_kill]
    assert stale and stale[0] - t_kill < 0.5
    assert commands.items[-1][1].released and commands.items[-1][1].reason == "stale_hand"
    torque = writes.writes(Reg.TORQUE, since=stale[0])
    assert torque and torque[-1][1][0::2] == [0] * 5, "glove torque must be off after the release"


def test_release_on_glove_degraded(procs, router, tmp_path, zsession):
    full_rig(procs, router, tmp_path)
    session = zsession(router)
    events = _release_events(session)
    time.sleep(1.0)
    # a second publisher on the glove's status key standing for a glove bridge in trouble
    fake = Publisher(session, NODE_STATUS, "glove/left/status")
    fake.put(NodeStatus(node="glove/left", health="degraded", counters={}, stats={}, config_hash="", uptime_s=1.0))
    time.sleep(0.5)
    assert any(m.reason == "glove_degraded" for _, m in events.items)
    fake.close()


def test_release_on_force_cap(procs, router, tmp_path, zsession):
    glove_emu, _, _, _, _ = full_rig(procs, router, tmp_path, haptics_args=("--force-cap", "0.8"))
    session = zsession(router)
    events = _release_events(session)
    time.sleep(1.0)
    glove_emu.send_signal(signal.SIGUSR1)
    time.sleep(2.0)
    assert any(m.reason == "force_cap" for _, m in events.items), [m.reason for _, m in events.items]
