"""Glove emulator -> glove bridge -> hand bridge -> hand emulator, as separate processes."""

from __future__ import annotations

import json
import signal
import threading
import time

import numpy as np
import pytest

from cdf_fabric.streams import HAND_COMMAND, HAND_STATE, NODE_STATUS
from glove_bridge.emulator.operator_hand import named_poses
from hand_bridges.models import RY_H2
from hand_bridges.retarget import load_retargeter

from .conftest import wait_for_line
from .glove_fixtures import start_glove_emulator
from .test_glove_bridge_e2e import Collector


def start_hand_emulator(procs, tmp_path, hand="ry-h2", *extra):
    link = str(tmp_path / f"hand-{hand}")
    proc = procs.cdf("emulate", "hand", hand, "--link", link, "--report-s", "0.1", *extra)
    wait_for_line(proc, "ready", timeout=15)
    return proc, link


class Reports:
    """Motor snapshots the hand emulator prints (--report-s)."""

    def __init__(self, proc):
        self.items: list[dict] = []
        threading.Thread(target=self._read, args=(proc,), daemon=True).start()

    def _read(self, proc):
        for line in proc.stdout:
            if line.startswith("{"):
                self.items.append(json.loads(line)["motors"])

    def positions(self) -> np.ndarray:
        last = self.items[-1]
        return np.array([last[str(m)][0] for m in sorted(map(int, last))])


def rig(procs, router, tmp_path, pose="grasp", hand="ry-h2", hand_extra=(), bridge_extra=()):
    _, glove_link = start_glove_emulator(procs, tmp_path, "--pose", pose, "--noise", "0", "--drift", "0")
    hand_emu, hand_link = start_hand_emulator(procs, tmp_path, hand, *hand_extra)
    glove = procs.cdf("glove", "--side", "left", "--port", glove_link, "--connect", router)
    wait_for_line(glove, "running")
    bridge = procs.cdf("hand", hand, "--side", "left", "--port", hand_link, "--connect", router, *bridge_extra)
    wait_for_line(bridge, "running")
    return glove, bridge, hand_emu


def test_emulated_hand_follows_static_operator_pose(procs, router, tmp_path):
    _, bridge, hand_emu = rig(procs, router, tmp_path, pose="grasp")
    reports = Reports(hand_emu)
    time.sleep(3.0)
    expected = RY_H2.joints_to_motors(load_retargeter(RY_H2, "left")(named_poses()["grasp"]), "left")
    got = reports.positions()
    assert np.max(np.abs(got - expected)) <= 15, f"hand {got} vs expected {expected} (counts)"
    bridge.send_signal(signal.SIGTERM)
    assert bridge.wait(5) == 0


def test_hand_tracks_moving_operator(procs, router, tmp_path, zsession):
    _, glove_link = start_glove_emulator(procs, tmp_path)          # cycling open/fist/pinch/grasp
    _, hand_link = start_hand_emulator(procs, tmp_path)
    glove = procs.cdf("glove", "--side", "left", "--port", glove_link, "--connect", router)
    bridge = procs.cdf("hand", "ry-h2", "--side", "left", "--port", hand_link, "--connect", router)
    wait_for_line(glove, "running")
    wait_for_line(bridge, "running")
    session = zsession(router)
    command = Collector(session, "hand/left/command", HAND_COMMAND)
    state = Collector(session, "hand/left/state", HAND_STATE)
    time.sleep(6.0)
    targets = np.array([m.target for _, m in command.items[-600:]])
    assert np.ptp(targets[:, 2]) > np.radians(40), "index target did not move"
    # measured position tracks the commanded target within a few degrees (motor speed limit)
    pairs = list(zip(command.items[-600:], state.items[-600:], strict=False))
    err = [np.abs(np.asarray(s.position) - np.asarray(c.target)) for (_, c), (_, s) in pairs]
    assert np.degrees(np.median(np.max(err, axis=1))) < 5.0
    rate = len(command.items) / 6.0
    assert rate > 100, f"hand loop at {rate:.0f} Hz"


def test_stale_glove_holds_position(procs, router, tmp_path, zsession):
    glove, bridge, hand_emu = rig(procs, router, tmp_path, pose="fist")
    session = zsession(router)
    command = Collector(session, "hand/left/command", HAND_COMMAND)
    status = Collector(session, "hand/left/status", NODE_STATUS)
    time.sleep(1.5)
    glove.send_signal(signal.SIGTERM)
    assert glove.wait(5) == 0
    t_stop = time.monotonic()
    time.sleep(1.5)
    held = [m.target for t, m in command.items if t > t_stop + 0.3]
    assert held and all(h == held[0] for h in held), "targets must be constant while holding"
    assert np.degrees(held[0][2]) > 60, "held where the hand was (closed), not reset to open"
    assert status.items[-1][1].counters.get("stale_holds", 0) >= 1


def test_faulted_motor_stops_being_driven_and_is_reported(procs, router, tmp_path, zsession):
    _, bridge, hand_emu = rig(procs, router, tmp_path, pose="fist", hand_extra=("--fault", "3:5@2.5"))
    reports = Reports(hand_emu)
    session = zsession(router)
    state = Collector(session, "hand/left/state", HAND_STATE)
    status = Collector(session, "hand/left/status", NODE_STATUS)
    time.sleep(3.5)
    before = reports.items[-1]
    time.sleep(1.0)
    after = reports.items[-1]
    assert after["3"][2] == 5
    assert after["3"][3] - before["3"][3] <= 2, "motor in fault must no longer get 0xAA commands"
    assert after["4"][3] - before["4"][3] > 50, "healthy motors keep being driven"
    assert state.items[-1][1].status[2] == 5
    assert status.items[-1][1].health == "degraded"
    assert status.items[-1][1].counters.get("fault_over_current", 0) == 1
    bridge.send_signal(signal.SIGTERM)
    assert bridge.wait(5) == 0


def test_silent_motor_reported_as_no_reply(procs, router, tmp_path, zsession):
    _, bridge, _ = rig(procs, router, tmp_path, pose="fist", hand_extra=("--silent-motor", "4"))
    session = zsession(router)
    state = Collector(session, "hand/left/state", HAND_STATE)
    status = Collector(session, "hand/left/status", NODE_STATUS)
    time.sleep(2.0)
    assert state.items[-1][1].status[3] == 250 and state.items[-1][1].status[2] == 0
    assert status.items[-1][1].counters.get("bus_reply_timeouts", 0) > 10
    assert status.items[-1][1].health == "degraded"


def test_shadow_sim_targets(procs, router, tmp_path, zsession):
    _, glove_link = start_glove_emulator(procs, tmp_path, "--pose", "fist", "--noise", "0", "--drift", "0")
    glove = procs.cdf("glove", "--side", "left", "--port", glove_link, "--connect", router)
    sim = procs.cdf("hand", "shadow-sim", "--side", "left", "--connect", router)
    wait_for_line(glove, "running")
    wait_for_line(sim, "running")
    commands = Collector(zsession(router), "hand/left/command", HAND_COMMAND)
    commands.wait(50)
    # the smoother bounds acceleration: wait (deadline) for the target to settle, whatever the cycle rate
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and abs(np.degrees(commands.items[-1][1].target[5]) - 70.0) > 1.0:
        time.sleep(0.02)
    last = commands.items[-1][1]
    assert last.hand == "shadow-sim" and len(last.target) == 24 and last.motor == []
    assert np.degrees(last.target[5]) == pytest.approx(70.0, abs=1.0)    # FFJ1 = DIP
