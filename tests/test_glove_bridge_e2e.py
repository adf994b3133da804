"""Glove emulator -> glove bridge -> Zenoh, as separate processes."""

from __future__ import annotations

import json
import math
import signal
import threading
import time

import numpy as np
import pytest

from cdf_fabric.joints import GLOVE_JOINT_INDEX
from cdf_fabric.pubsub import Publisher
from cdf_fabric.streams import GLOVE_JOINTS, GLOVE_SERVO, HAPTICS_COMMAND, NODE_STATUS
from glove_bridge.emulator.operator_hand import UNCOUPLED_POSES, named_poses
from glove_bridge.registers import LRA_OFF, Reg

from .helpers.fabric import Collector, LineLog
from .helpers.glove import index_command, start_bridge, start_glove_emulator
from .helpers.glove_budget import BUDGET_FLEXION_DEG, closed_form
from .helpers.wait import STOP_WAIT_S, wait_until


@pytest.mark.parametrize("pose", ["fist", "hook"])
def test_scripted_pose_round_trip_within_error_budget(procs, router, tmp_path, zsession, pose):
    """Over the real PTY, against the emulator's own geometry: the error test_glove_physics predicts."""
    _, link = start_glove_emulator(procs, tmp_path, "--pose", pose, "--noise", "0", "--drift", "0")
    start_bridge(procs, router, link)
    joints = Collector(zsession(router), "glove/left/joints", GLOVE_JOINTS)
    msg = joints.wait(20)[19]
    truth = named_poses()[pose]
    expected = closed_form(truth)          # the model's own error against the geometry, in-process
    err = np.degrees(np.abs(np.asarray(msg.angles) - truth))
    assert np.max(np.abs(np.asarray(msg.angles) - expected)) < math.radians(0.2), "PTY path adds no error"
    if pose in UNCOUPLED_POSES:
        assert err[GLOVE_JOINT_INDEX["index_dip"]] > 10, "a broken coupling must show as DIP error"
    else:
        assert np.max(err) <= BUDGET_FLEXION_DEG, f"max joint error {np.max(err):.2f} deg"
    assert msg.src_ns > 0 and msg.calib_hash == ""


def test_moving_hand_tracks_script(procs, router, tmp_path, zsession):
    """Default emulator cycles motions: the bridge sees a moving hand within a sane range."""
    _, link = start_glove_emulator(procs, tmp_path)
    start_bridge(procs, router, link)
    joints = Collector(zsession(router), "glove/left/joints", GLOVE_JOINTS)

    def index_mcp_span() -> float:
        mcp = np.array([m.angles[5] for _, m in list(joints.items)])
        return float(mcp.max() - mcp.min()) if len(mcp) else 0.0

    # the loop runs at the line's pace: wait for the motion itself, not for a number of samples
    wait_until(lambda: index_mcp_span() > math.radians(20), 15, "the index MCP moving 20 deg")
    seqs = [m.seq for _, m in list(joints.items)]
    assert seqs == sorted(seqs)



def test_haptics_applied_then_stale_command_releases(procs, router, tmp_path, zsession):
    emu, link = start_glove_emulator(procs, tmp_path, "--pose", "grasp", "--trace-writes")
    log = LineLog(emu)
    bridge = start_bridge(procs, router, link)
    session = zsession(router)
    servo = Collector(session, "glove/left/servo", GLOVE_SERVO)
    pub = Publisher(session, HAPTICS_COMMAND, "haptics/left/command")
    t_start = time.monotonic()

    last_put_ns = [0]

    def keepalive_until(condition, what):          # 50 Hz keepalive: follow on every finger, index LRA on
        def step():
            pub.put(index_command([1, 1, 1, 1, 1], True))
            last_put_ns[0] = time.time_ns()
            return condition()
        return wait_until(step, 10, what, interval=0.02)

    keepalive_until(lambda: len(log.writes(Reg.SERVO_TARGETS, since=t_start)) > 50,
                    "servo targets following the finger every cycle")
    t_last = time.monotonic()
    lra = log.writes(Reg.LRA, since=t_start)
    assert any(v[1] == 0x0136 and v[0] == LRA_OFF for _, v in lra), lra[-3:]
    assert any(m.mode == [1, 1, 1, 1, 1] for _, m in servo.items)

    def released():                                 # the command goes stale (> 200 ms)
        lra_off = [(t, t_ns) for t, t_ns, v in log.stamped_writes(Reg.LRA, since=t_last) if v == [LRA_OFF] * 6]
        torque_off = [(t, t_ns) for t, t_ns, v in log.stamped_writes(Reg.TORQUE, since=t_last)
                      if v[0::2] == [0] * 5]
        return (lra_off[0], torque_off[0]) if lra_off and torque_off else None

    (t_lra_off, lra_off_ns), (t_torque_off, torque_off_ns) = wait_until(
        released, 10, "stale command: LRAs off and torque off")
    # on the device's clock, from the last command sent: a 200 ms staleness limit, then one bridge cycle
    # (this process's lag in reading the trace is not the bridge's)
    release_ms = (max(lra_off_ns, torque_off_ns) - last_put_ns[0]) / 1e6
    assert release_ms < 1000, f"released {release_ms:.0f} ms after the last command"
    t_released = max(t_lra_off, t_torque_off)
    wait_until(lambda: servo.since(t_released + 0.05), 5, "servo state after the release")
    assert not log.writes(Reg.SERVO_TARGETS, since=t_released + 0.05)
    after = servo.since(t_released + 0.05)[-1]
    assert after.mode == [0] * 5 and after.torque == [0] * 5
    pub.close()
    bridge.send_signal(signal.SIGTERM)
    assert bridge.wait(STOP_WAIT_S) == 0


def test_lock_mode_holds_cable_length_minus_tension(procs, router, tmp_path, zsession):
    emu, link = start_glove_emulator(procs, tmp_path, "--pose", "grasp", "--noise", "0", "--drift", "0",
                                     "--trace-writes")
    log = LineLog(emu)
    start_bridge(procs, router, link)
    session = zsession(router)
    pub = Publisher(session, HAPTICS_COMMAND, "haptics/left/command")

    def publish_until(command, condition, what):    # 50 Hz keepalive until the board shows the effect
        return wait_until(lambda: (pub.put(command), condition())[1], 10, what, interval=0.02)

    follow = publish_until(index_command([1, 1, 1, 1, 1], False), lambda: log.writes(Reg.SERVO_TARGETS),
                           "servo targets in follow mode")[-1][1]
    t_lock = time.monotonic()
    # a still hand gets a new 0x0002 only when a target changes: here, once, when the index locks
    locked = publish_until(index_command([1, 2, 1, 1, 1], True, tension=1.0),   # index locked, 1 N of tension
                           lambda: [w for w in log.writes(Reg.SERVO_TARGETS, since=t_lock) if w[1][1] != follow[1]],
                           "servo targets in lock mode")
    assert locked[-1][1][1] == follow[1] - 40, (follow, locked)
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
            pub.put(index_command([1, 1, 1, 1, 1], True))
            time.sleep(0.02)

    t = threading.Thread(target=keepalive)
    t.start()
    try:
        wait_until(lambda: log.writes(Reg.SERVO_TARGETS), 10, "servo targets while the keepalive runs")
        t_term = time.monotonic()
        bridge.send_signal(signal.SIGTERM)
        assert bridge.wait(STOP_WAIT_S) == 0
    finally:
        stop.set()
        t.join()
        pub.close()

    def shutdown_writes():
        return [(t, json.loads(line)) for t, line in list(log.lines) if t >= t_term and line.startswith("{")]

    after = wait_until(lambda: (w := shutdown_writes()) and {Reg.LRA, Reg.TORQUE} <= {d["write"] for _, d in w}
                       and w, 5, "LRA and torque writes on shutdown", detail=shutdown_writes)
    last_lra = [d["values"] for _, d in after if d["write"] == Reg.LRA][-1]
    last_torque = [d["values"] for _, d in after if d["write"] == Reg.TORQUE][-1]
    assert last_lra == [LRA_OFF] * 6 and last_torque[0::2] == [0] * 5
    assert after[-1][1]["write"] in (Reg.LRA, Reg.TORQUE)


@pytest.mark.timeout(300)        # its 7000 samples may take up to 120 s on a loaded machine, then the stop
def test_faults_5pct_drop_1pct_corrupt_for_30s(procs, router, tmp_path, zsession):
    emu, link = start_glove_emulator(procs, tmp_path, "--drop-pct", "5", "--corrupt-pct", "1", "--seed", "11")
    bridge = start_bridge(procs, router, link)
    session = zsession(router)
    joints = Collector(session, "glove/left/joints", GLOVE_JOINTS)
    status = Collector(session, "glove/left/status", NODE_STATUS)
    joints.wait(7000, timeout=120)         # a fixed amount of work, not of time (its rate: bench/glove_loop.py)
    assert bridge.poll() is None, "bridge died under faults"
    bridge.send_signal(signal.SIGTERM)
    assert bridge.wait(STOP_WAIT_S) == 0
    emu.send_signal(signal.SIGTERM)
    emu.wait(5)
    summary = json.loads(emu.stderr.read().split("stopped ", 1)[1])
    # the bridge's own last status, sent as it stops (the newest 1 Hz one may be a second older)
    final = status.wait_for(lambda m: m.health == "stopping", timeout=10, what="the bridge's final status")
    c = final.counters
    assert summary["dropped"] > 100 and summary["corrupted"] > 20
    tolerance = max(3, int(0.03 * summary["dropped"]))
    assert abs(c.get("board_timeouts", 0) - summary["dropped"]) <= tolerance, (c, summary)
    bad_replies = c.get("board_crc_errors", 0) + c.get("board_frame_errors", 0)
    assert abs(bad_replies - summary["corrupted"]) <= max(2, int(0.05 * summary["corrupted"])), (c, summary)
    assert c.get("board_retries", 0) >= summary["dropped"] + summary["corrupted"] - tolerance - 5


def test_unplugged_port_is_reopened(procs, router, tmp_path, zsession):
    # unplugged (SIGUSR2) once joints flow to the test, for 1.5 s: a timed unplug could come before a
    # slow machine has the bridge running and the test subscribed
    emulator, link = start_glove_emulator(procs, tmp_path, "--reconnect-after", "1.5")
    bridge = start_bridge(procs, router, link)
    session = zsession(router)
    joints = Collector(session, "glove/left/joints", GLOVE_JOINTS)
    status = Collector(session, "glove/left/status", NODE_STATUS)
    joints.wait_for(lambda m: True, timeout=15, what="joints before the unplug")
    t_unplug = time.monotonic()
    emulator.send_signal(signal.SIGUSR2)
    t_degraded = wait_until(lambda: next((t for t, m in list(status.items) if t > t_unplug and m.health == "degraded"),
                                         None), 15, "a degraded status after the unplug")
    recovered = wait_until(lambda: next((m for t, m in list(status.items) if t > t_degraded and m.health == "ok"
                                         and m.counters.get("board_reopens", 0) >= 1), None),
                           15, "an ok status after the replug, with a reopen counted")
    assert recovered.counters["board_reopens"] >= 1
    wait_until(lambda: joints.since(t_degraded), 5, "joints resuming after the replug")
    assert bridge.poll() is None
    times = [t for t, _ in list(joints.items)]
    gaps = [b - a for a, b in zip(times, times[1:], strict=False)]
    assert max(gaps) > 1.0, "expected a gap while unplugged"


@pytest.mark.parametrize("flag", ["--port"])
def test_missing_port_exits_with_clear_error(procs, router, tmp_path, flag):
    proc = procs.cdf("glove", "--side", "left", flag, str(tmp_path / "nope"), "--open-wait", "0.2",
                     "--connect", router)
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == 2
    assert "nope" in err and "plugged" in err
