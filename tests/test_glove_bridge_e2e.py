"""Glove emulator -> glove bridge -> Zenoh, as separate processes."""

from __future__ import annotations

import json
import math
import signal
import threading
import time

import numpy as np
import pytest

from cdf_fabric.messages import HapticsCommand
from cdf_fabric.pubsub import Publisher, Subscription
from cdf_fabric.streams import GLOVE_JOINTS, GLOVE_SERVO, HAPTICS_COMMAND, NODE_STATUS
from glove_bridge.emulator.operator_hand import named_poses
from glove_bridge.registers import LRA_OFF, Reg

from .conftest import wait_for_line
from .glove_fixtures import start_glove_emulator


class Collector:
    """Keeps every valid message of one key, with arrival time."""

    def __init__(self, session, key, spec):
        self.items: list[tuple[float, object]] = []
        self.sub = Subscription(session, key, lambda m, k, t: self.items.append((time.monotonic(), m)), spec=spec)

    def wait(self, n: int, timeout: float = 10.0):
        deadline = time.monotonic() + timeout
        while len(self.items) < n and time.monotonic() < deadline:
            time.sleep(0.02)
        assert len(self.items) >= n, f"only {len(self.items)} of {n} on {self.sub.key_expr}"
        return [m for _, m in self.items]


class LineLog:
    """Collects a process's stdout lines with arrival times (for --trace-writes)."""

    def __init__(self, proc):
        self.lines: list[tuple[float, str]] = []
        self.thread = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self.thread.start()

    def _read(self, proc):
        for line in proc.stdout:
            self.lines.append((time.monotonic(), line))

    def writes(self, address: int, since: float = 0.0) -> list[tuple[float, list[int]]]:
        out = []
        for t, line in list(self.lines):
            if t >= since and line.startswith("{"):
                d = json.loads(line)
                if d.get("write") == address:
                    out.append((t, d["values"]))
        return out


def start_bridge(procs, router, link, *extra):
    bridge = procs.cdf("glove", "--side", "left", "--port", link, "--connect", router, *extra)
    wait_for_line(bridge, "running", timeout=15)
    return bridge


def test_scripted_pose_round_trip_within_half_degree(procs, router, tmp_path, zsession):
    _, link = start_glove_emulator(procs, tmp_path, "--pose", "fist", "--noise", "0", "--drift", "0")
    start_bridge(procs, router, link)
    joints = Collector(zsession(router), "glove/left/joints", GLOVE_JOINTS)
    msgs = joints.wait(20)
    truth = named_poses()["fist"]
    err = np.max(np.abs(np.asarray(msgs[-1].angles) - truth))
    assert math.degrees(err) < 0.5, f"max joint error {math.degrees(err):.3f} deg"
    assert msgs[-1].src_ns > 0 and msgs[-1].calib_hash == ""


def test_moving_hand_tracks_script(procs, router, tmp_path, zsession):
    """Default emulator cycles motions: the bridge sees a moving hand within a sane range."""
    _, link = start_glove_emulator(procs, tmp_path)
    start_bridge(procs, router, link)
    joints = Collector(zsession(router), "glove/left/joints", GLOVE_JOINTS)
    msgs = joints.wait(400, timeout=15)
    mcp = np.array([m.angles[5] for m in msgs])   # index_mcp
    assert mcp.max() - mcp.min() > math.radians(20), "hand did not move"
    seqs = [m.seq for m in msgs]
    assert seqs == sorted(seqs)


def _command(ff_mode: list[int], lra_index_on: bool, tension: float = 0.0) -> HapticsCommand:
    lra_mode = [0xFF] * 6
    lra_gain = [0xFF] * 6
    if lra_index_on:
        lra_mode[1], lra_gain[1] = 0x01, 0x36
    return HapticsCommand(level=[0, 1, 0, 0, 0], lra_mode=lra_mode, lra_gain=lra_gain, ff_mode=ff_mode,
                          ff_tension=[0.0, tension, 0.0, 0.0, 0.0], force=[0.0, 0.3, 0.0, 0.0, 0.0],
                          released=False, reason="")


def test_haptics_applied_then_stale_command_releases(procs, router, tmp_path, zsession):
    emu, link = start_glove_emulator(procs, tmp_path, "--pose", "grasp", "--trace-writes")
    log = LineLog(emu)
    bridge = start_bridge(procs, router, link)
    session = zsession(router)
    servo = Collector(session, "glove/left/servo", GLOVE_SERVO)
    pub = Publisher(session, HAPTICS_COMMAND, "haptics/left/command")
    time.sleep(0.5)
    t_start = time.monotonic()
    for _ in range(50):                       # 1 s of 50 Hz keepalive: follow on every finger, index LRA on
        pub.put(_command([1, 1, 1, 1, 1], True))
        time.sleep(0.02)
    t_last = time.monotonic()
    lra = log.writes(Reg.LRA, since=t_start)
    assert any(v[1] == 0x0136 and v[0] == LRA_OFF for _, v in lra), lra[-3:]
    targets = log.writes(Reg.SERVO_TARGETS, since=t_start)
    assert len(targets) > 50, "servo targets must follow the finger every cycle"
    assert any(m.mode == [1, 1, 1, 1, 1] for _, m in servo.items)
    time.sleep(1.0)                             # command goes stale (> 200 ms)
    lra_off = [t for t, v in log.writes(Reg.LRA, since=t_last) if v == [LRA_OFF] * 6]
    torque_off = [t for t, v in log.writes(Reg.TORQUE, since=t_last) if v[0::2] == [0] * 5]
    assert lra_off and torque_off, "stale command must set LRAs off and torque off"
    assert lra_off[0] - t_last < 1.0 and torque_off[0] - t_last < 1.0
    assert not log.writes(Reg.SERVO_TARGETS, since=max(lra_off[0], torque_off[0]) + 0.05)
    assert servo.items[-1][1].mode == [0] * 5 and servo.items[-1][1].torque == [0] * 5
    pub.close()
    bridge.send_signal(signal.SIGTERM)
    assert bridge.wait(5) == 0


def test_lock_mode_holds_cable_length_minus_tension(procs, router, tmp_path, zsession):
    emu, link = start_glove_emulator(procs, tmp_path, "--pose", "grasp", "--noise", "0", "--drift", "0",
                                     "--trace-writes")
    log = LineLog(emu)
    start_bridge(procs, router, link)
    session = zsession(router)
    pub = Publisher(session, HAPTICS_COMMAND, "haptics/left/command")
    time.sleep(0.5)
    for _ in range(25):
        pub.put(_command([1, 1, 1, 1, 1], False))
        time.sleep(0.02)
    follow = log.writes(Reg.SERVO_TARGETS)[-1][1]
    t_lock = time.monotonic()
    for _ in range(25):
        pub.put(_command([1, 2, 1, 1, 1], True, tension=1.0))   # index locked, 1 N of tension
        time.sleep(0.02)
    # a still hand gets a new 0x0002 only when a target changes: here, once, when the index locks
    locked = log.writes(Reg.SERVO_TARGETS, since=t_lock)
    assert locked and locked[-1][1][1] == follow[1] - 40, (follow, locked)
    assert all(abs(v[2] - follow[2]) <= 2 for _, v in locked)
    pub.close()


def test_shutdown_leaves_torque_and_lras_off(procs, router, tmp_path, zsession):
    emu, link = start_glove_emulator(procs, tmp_path, "--pose", "flat", "--trace-writes")
    log = LineLog(emu)
    bridge = start_bridge(procs, router, link)
    session = zsession(router)
    pub = Publisher(session, HAPTICS_COMMAND, "haptics/left/command")
    stop = threading.Event()

    def keepalive():
        while not stop.is_set():
            pub.put(_command([1, 1, 1, 1, 1], True))
            time.sleep(0.02)

    t = threading.Thread(target=keepalive)
    t.start()
    try:
        time.sleep(1.0)
        t_term = time.monotonic()
        bridge.send_signal(signal.SIGTERM)
        assert bridge.wait(5) == 0
    finally:
        stop.set()
        t.join()
        pub.close()
    time.sleep(0.2)
    after = [(t, json.loads(line)) for t, line in log.lines if t >= t_term and line.startswith("{")]
    assert after, "bridge wrote nothing on shutdown"
    last_lra = [d["values"] for _, d in after if d["write"] == Reg.LRA][-1]
    last_torque = [d["values"] for _, d in after if d["write"] == Reg.TORQUE][-1]
    assert last_lra == [LRA_OFF] * 6 and last_torque[0::2] == [0] * 5
    assert after[-1][1]["write"] in (Reg.LRA, Reg.TORQUE)


def test_faults_5pct_drop_1pct_corrupt_for_30s(procs, router, tmp_path, zsession):
    emu, link = start_glove_emulator(procs, tmp_path, "--drop-pct", "5", "--corrupt-pct", "1", "--seed", "11")
    bridge = start_bridge(procs, router, link)
    session = zsession(router)
    joints = Collector(session, "glove/left/joints", GLOVE_JOINTS)
    status = Collector(session, "glove/left/status", NODE_STATUS)
    time.sleep(30)
    assert bridge.poll() is None, "bridge died under faults"
    bridge.send_signal(signal.SIGTERM)
    assert bridge.wait(5) == 0
    emu.send_signal(signal.SIGTERM)
    emu.wait(5)
    summary = json.loads(emu.stderr.read().split("stopped ", 1)[1])
    final = status.wait(1)[-1]
    c = final.counters
    rate = len(joints.items) / 30.0
    assert rate > 100, f"rate fell to {rate:.0f} Hz"
    assert summary["dropped"] > 100 and summary["corrupted"] > 20
    tolerance = max(3, int(0.03 * summary["dropped"]))
    assert abs(c.get("board_timeouts", 0) - summary["dropped"]) <= tolerance, (c, summary)
    bad_replies = c.get("board_crc_errors", 0) + c.get("board_frame_errors", 0)
    assert abs(bad_replies - summary["corrupted"]) <= max(2, int(0.05 * summary["corrupted"])), (c, summary)
    assert c.get("board_retries", 0) >= summary["dropped"] + summary["corrupted"] - tolerance - 5


def test_unplugged_port_is_reopened(procs, router, tmp_path, zsession):
    # unplugged 5 s after the emulator starts (the bridge is running well before), for 1.5 s
    _, link = start_glove_emulator(procs, tmp_path, "--disconnect-after", "5", "--reconnect-after", "1.5")
    bridge = start_bridge(procs, router, link)
    session = zsession(router)
    joints = Collector(session, "glove/left/joints", GLOVE_JOINTS)
    status = Collector(session, "glove/left/status", NODE_STATUS)
    joints.wait(1, timeout=10)

    def resumed_after_gap() -> bool:
        times = [t for t, _ in joints.items]
        return any(b - a > 1.0 for a, b in zip(times, times[1:], strict=False)) and \
            times[-1] > time.monotonic() - 0.5 and bool(status.items) and status.items[-1][1].health == "ok"

    deadline = time.monotonic() + 20
    while not resumed_after_gap() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert bridge.poll() is None
    assert resumed_after_gap(), "expected a gap > 1 s while unplugged, then joints and health ok again"
    healths = [m.health for _, m in status.items]
    assert "degraded" in healths, healths
    assert status.items[-1][1].counters.get("board_reopens", 0) >= 1


@pytest.mark.parametrize("flag", ["--port"])
def test_missing_port_exits_with_clear_error(procs, router, tmp_path, flag):
    proc = procs.cdf("glove", "--side", "left", flag, str(tmp_path / "nope"), "--open-wait", "0.2",
                     "--connect", router)
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == 2
    assert "nope" in err and "plugged" in err
