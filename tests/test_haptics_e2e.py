"""hand emulator (object) -> hand bridge -> haptics -> glove bridge -> glove emulator, as processes."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

from cdf_fabric.caps import CAPS
from cdf_fabric.messages import NodeStatus
from cdf_fabric.pubsub import Publisher
from cdf_fabric.streams import GLOVE_SERVO, HAPTICS_COMMAND, HAPTICS_RELEASE, NODE_STATUS
from glove_bridge.registers import LRA_OFF, Reg

from .conftest import wait_for_line
from .helpers.fabric import Collector, LineLog
from .helpers.glove import start_glove_emulator
from .helpers.hand import start_hand_emulator
from .helpers.wait import STOP_WAIT_S, wait_until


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
    servo.wait(1)
    flat = commands.wait(10)
    assert all(m.level == [0] * 5 and not m.released for m in flat[-10:]), "flat hand: no feedback"
    t_fist = time.monotonic()
    glove_emu.send_signal(signal.SIGUSR1)            # operator closes the hand onto the object
    commands.wait_for(lambda m: m.level[1] == 3, timeout=15, what="index cable force feedback (level 3)")
    wait_until(lambda: any(v[1] != LRA_OFF for _, v in writes.writes(Reg.LRA, since=t_fist)), 10,
               "an LRA waveform for the index on the glove")
    assert all(v[0] == LRA_OFF for _, v in writes.writes(Reg.LRA, since=t_fist)), "thumb touched nothing"
    wait_until(lambda: [m for m in servo.since(t_fist) if m.mode[1] == 2], 10, "the index servo locked")
    # while locked, the index target written to the board stays put (cable length at contact, minus tension)
    t_lock = next(t for t, m in list(servo.items) if t > t_fist and m.mode[1] == 2)
    # targets are written when they change and refreshed every second: watch 1.5 s of the locked servo
    wait_until(lambda: [t for t, _ in list(servo.items) if t > t_lock + 1.5], 10, "1.5 s of servo state after the lock")
    unlocked = next((t for t, m in list(servo.items) if t > t_lock and m.mode[1] != 2), float("inf"))
    index_targets = [v[1] for t, v in writes.writes(Reg.SERVO_TARGETS, since=t_lock + 0.3) if t < unlocked]
    assert index_targets, (f"the locked target was written to the board; unlocked at +{unlocked - t_lock:.3f} s; "
                           f"writes {[(round(t - t_lock, 3), v) for t, v in writes.writes(Reg.SERVO_TARGETS, since=t_lock - 0.5)]}; "
                           f"modes {[(round(t - t_lock, 3), m.mode) for t, m in list(servo.items) if t > t_lock - 0.2][:60]}; "
                           f"commands {[(round(t - t_lock, 3), m.level, m.ff_mode, m.released, m.reason) for t, m in list(commands.items) if abs(t - unlocked) < 0.06]}")
    # tension (0 .. the cap) pulls the locked target back by at most the cap, 40 ticks per newton; a few
    # ticks of read noise on the contact length
    assert max(index_targets) - min(index_targets) <= CAPS.tension_n * 40 + 8, index_targets[:5]
    t_open = time.monotonic()
    glove_emu.send_signal(signal.SIGUSR1)            # operator opens the hand: contact ends
    wait_until(lambda: len(commands.since(t_open + 1.0)) >= 10 and servo.since(t_open + 1.0), 15,
               "commands and servo state a second after opening")
    after = commands.since(t_open + 1.0)
    assert all(m.level == [0] * 5 and m.ff_mode == [1] * 5 for m in after)
    assert writes.writes(Reg.LRA, since=t_open)[-1][1] == [LRA_OFF] * 6
    assert servo.since(t_open + 1.0)[-1].mode[1] == 1, "back to transparent following"
    for proc in (haptics, hand, glove):
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(STOP_WAIT_S) == 0


def _release_events(session):
    return Collector(session, "haptics/left/release", HAPTICS_RELEASE)


def test_manual_release_and_resume(procs, router, tmp_path, zsession):
    full_rig(procs, router, tmp_path)
    session = zsession(router)
    commands = Collector(session, "haptics/left/command", HAPTICS_COMMAND)
    events = _release_events(session)
    commands.wait(5)
    out = subprocess.run([sys.executable, "-m", "cdf_cli", "haptics", "release", "--side", "left",
                          "--connect", router], capture_output=True, text=True, timeout=20)
    assert out.returncode == 0 and "left: manual" in out.stdout, out.stdout + out.stderr
    events.wait_for(lambda m: m.reason == "manual", timeout=5, what="a manual release event")
    t_released = time.monotonic()
    commands.wait_for(lambda m: m.released and m.reason == "manual", timeout=5, what="a released command")
    wait_until(lambda: len(commands.since(t_released)) >= 20, 10, "commands after the release")
    assert all(m.released for m in commands.since(t_released)), "manual release must latch"
    out = subprocess.run([sys.executable, "-m", "cdf_cli", "haptics", "resume", "--side", "left",
                          "--connect", router], capture_output=True, text=True, timeout=20)
    assert out.returncode == 0 and "left: active" in out.stdout
    t_resumed = time.monotonic()
    wait_until(lambda: commands.since(t_resumed) and not commands.since(t_resumed)[-1].released, 5,
               "an active command after the resume")


def test_release_on_stale_hand_data(procs, router, tmp_path, zsession):
    _, writes, _, hand, _ = full_rig(procs, router, tmp_path)
    session = zsession(router)
    commands = Collector(session, "haptics/left/command", HAPTICS_COMMAND)
    events = _release_events(session)
    commands.wait(5)
    wait_until(lambda: not commands.latest().released, 10, "an active command before the kill")
    t_kill, t_kill_ns = time.monotonic(), time.time_ns()
    hand.send_signal(signal.SIGKILL)
    t_stale, stale = wait_until(lambda: next(((t, m) for t, m in list(events.items)
                                              if m.reason == "stale_hand" and t > t_kill), None),
                                10, "a stale_hand release event")
    # when haptics published it (its own stamp), not when this process got to read it
    release_ms = (stale.pub_ns - t_kill_ns) / 1e6
    assert release_ms < 500, f"released {release_ms:.0f} ms after the hand stopped"
    commands.wait_for(lambda m: m.released and m.reason == "stale_hand", timeout=5, what="a stale_hand release")
    torque = wait_until(lambda: writes.writes(Reg.TORQUE, since=t_stale), 5, "a torque write after the release")
    assert torque[-1][1][0::2] == [0] * 5, "glove torque must be off after the release"


def test_release_on_glove_degraded(procs, router, tmp_path, zsession):
    full_rig(procs, router, tmp_path)
    session = zsession(router)
    events = _release_events(session)
    Collector(session, "haptics/left/command", HAPTICS_COMMAND).wait(5)
    # a second publisher on the glove's status key standing for a glove bridge in trouble
    fake = Publisher(session, NODE_STATUS, "glove/left/status")
    degraded = NodeStatus(node="glove/left", health="degraded", counters={}, stats={}, config_hash="", uptime_s=1.0)
    wait_until(lambda: (fake.put(degraded), any(m.reason == "glove_degraded" for _, m in list(events.items)))[1],
               10, "a glove_degraded release", interval=0.1)
    fake.close()


def test_release_on_force_cap(procs, router, tmp_path, zsession):
    glove_emu, _, _, _, _ = full_rig(procs, router, tmp_path, haptics_args=("--force-cap", "0.8"))
    session = zsession(router)
    events = _release_events(session)
    Collector(session, "haptics/left/command", HAPTICS_COMMAND).wait(5)
    glove_emu.send_signal(signal.SIGUSR1)
    events.wait_for(lambda m: m.reason == "force_cap", timeout=15, what="a force_cap release")


def test_spoofed_released_false_cannot_lift_an_operator_release(procs, router, tmp_path, zsession):
    """`cdf haptics release`, then a second producer sends released=false with every finger locked: the glove
    board gets no torque and no LRA from then on, and only `resume` lifts the release."""
    _, writes, glove, _, _ = full_rig(procs, router, tmp_path)
    session = zsession(router)
    status = Collector(session, "glove/left/status", NODE_STATUS)
    commands = Collector(session, "haptics/left/command", HAPTICS_COMMAND)
    commands.wait(5)
    out = subprocess.run([sys.executable, "-m", "cdf_cli", "haptics", "release", "--side", "left",
                          "--connect", router], capture_output=True, text=True, timeout=20)
    assert out.returncode == 0 and "left: manual" in out.stdout, out.stdout + out.stderr
    service = commands.wait_for(lambda m: m.released and m.reason == "manual", timeout=5,
                                what="a released command").pid
    t_released = time.monotonic()
    spoofer = procs.helper("spoofer", "haptics", "--connect", router, "--hz", "100")
    wait_for_line(spoofer, "spoofer ready", timeout=15)

    def refused() -> int:
        counts = [m.counters.get("drop_foreign_producer", 0) for _, m in status.items]
        return max(counts, default=0)

    wait_until(lambda: len([m for m in commands.since(t_released) if m.pid != service]) >= 100, 20,
               "100 spoofed released=false commands on the fabric")
    status_seen = len(status.items)
    wait_until(lambda: len(status.items) > status_seen + 1, 5, "a fresh glove status")
    torque = [v for _, v in writes.writes(Reg.TORQUE, since=t_released)]
    lra = [v for _, v in writes.writes(Reg.LRA, since=t_released)]
    assert all(w == 0 for v in torque for w in v), f"torque written after the release: {torque[:5]}"
    assert all(w == LRA_OFF for v in lra for w in v), f"an LRA played after the release: {lra[:5]}"
    assert refused() >= 50, f"the glove bridge counted {refused()} refused commands"
    spoofed = [m for m in commands.since(t_released) if m.pid != service]
    assert spoofed and not any(m.released for m in spoofed), "the spoofer did not send released=false"
    assert all(m.released for m in commands.since(t_released) if m.pid == service), \
        "a newer released=false lifted the operator's release in the haptics service"
    spoofer.send_signal(signal.SIGTERM)
    assert spoofer.wait(10) == 0
    assert glove.poll() is None
