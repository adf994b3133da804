"""Glove emulator -> glove bridge -> hand bridge -> hand emulator, as separate processes."""

from __future__ import annotations

import signal
import time

import numpy as np

from cdf_fabric.hands import hand_spec
from cdf_fabric.joints import GLOVE_JOINT_INDEX
from cdf_fabric.streams import HAND_COMMAND, HAND_CURRENT, HAND_STATE, NODE_STATUS
from glove_bridge.emulator.operator_hand import named_poses
from hand_bridges.models import RY_H2
from hand_bridges.retarget import load_retargeter

from .conftest import wait_for_line
from .helpers.fabric import Collector
from .helpers.glove import start_glove_emulator
from .helpers.glove_budget import closed_form
from .helpers.hand import Reports, rig, start_hand_emulator
from .helpers.wait import STOP_WAIT_S, wait_until


def test_emulated_hand_follows_static_operator_pose(procs, router, tmp_path):
    _, bridge, hand_emu = rig(procs, router, tmp_path, pose="grasp")
    reports = Reports(hand_emu)
    # what the glove bridge reads for the scripted grasp (its model's error included), retargeted
    expected = RY_H2.joints_to_motors(load_retargeter(RY_H2, "left")(closed_form(named_poses()["grasp"])), "left")
    wait_until(lambda: np.max(np.abs(reports.positions() - expected)) <= 15, 15, "hand at the retargeted grasp",
               interval=0.1, detail=lambda: (reports.positions(), expected))
    bridge.send_signal(signal.SIGTERM)
    assert bridge.wait(STOP_WAIT_S) == 0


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
    command.wait(800, timeout=30)          # a fixed amount of work (the loop's rate: bench/hand_loop.py)
    state.wait(800, timeout=30)
    commands = [m for _, m in list(command.items)[-600:]]
    targets = np.array([m.target for m in commands])
    assert np.ptp(targets[:, 2]) > np.radians(40), "index target did not move"
    # measured position tracks the commanded target within a few degrees (motor speed limit); a cycle
    # publishes its command and its state once each, so the two share a sequence number
    states = {m.seq: m for _, m in list(state.items)}
    pairs = [(c, states[c.seq]) for c in commands if c.seq in states]
    assert len(pairs) > 500, f"only {len(pairs)} command/state pairs"
    err = [np.abs(np.asarray(s.position) - np.asarray(c.target)) for c, s in pairs]
    assert np.degrees(np.median(np.max(err, axis=1))) < 5.0


def test_stale_glove_holds_position(procs, router, tmp_path, zsession):
    glove, bridge, hand_emu = rig(procs, router, tmp_path, pose="fist")
    session = zsession(router)
    command = Collector(session, "hand/left/command", HAND_COMMAND)
    status = Collector(session, "hand/left/status", NODE_STATUS)
    command.wait_for(lambda m: np.degrees(m.target[2]) > 60, timeout=15, what="a closed-hand command")
    glove.send_signal(signal.SIGTERM)
    assert glove.wait(STOP_WAIT_S) == 0
    t_stop = time.monotonic()
    status.wait_for(lambda m: m.counters.get("stale_holds", 0) >= 1, timeout=10, what="a stale hold counted")
    wait_until(lambda: len(command.since(t_stop + 0.3)) >= 50, 10, "commands while holding")
    held = [m.target for m in command.since(t_stop + 0.3)]
    assert all(h == held[0] for h in held), "targets must be constant while holding"
    assert np.degrees(held[0][2]) > 60, "held where the hand was (closed), not reset to open"


def test_faulted_motor_stops_being_driven_and_is_reported(procs, router, tmp_path, zsession):
    _, bridge, hand_emu = rig(procs, router, tmp_path, pose="fist", hand_extra=("--fault", "3:5@2.5"))
    reports = Reports(hand_emu)
    session = zsession(router)
    state = Collector(session, "hand/left/state", HAND_STATE)
    status = Collector(session, "hand/left/status", NODE_STATUS)
    state.wait_for(lambda m: m.status[2] == 5, timeout=15, what="motor 3 reported over-current")
    t_fault = time.monotonic()
    before = reports.latest(after=t_fault + 0.2)         # the bridge has seen the fault for a while

    def driven_on():
        r = reports.latest()
        return r if r["4"][3] - before["4"][3] > 50 else None

    after = wait_until(driven_on, 10, "healthy motors driven on", interval=0.05)
    assert after["3"][2] == 5
    assert after["3"][3] - before["3"][3] <= 2, "motor in fault must no longer get 0xAA commands"
    fault = status.wait_for(lambda m: m.counters.get("fault_over_current", 0) >= 1, timeout=5,
                            what="the fault counted in the status")
    assert fault.health == "degraded" and fault.counters["fault_over_current"] == 1
    bridge.send_signal(signal.SIGTERM)
    assert bridge.wait(STOP_WAIT_S) == 0


def test_silent_motor_reported_as_no_reply(procs, router, tmp_path, zsession):
    _, bridge, _ = rig(procs, router, tmp_path, pose="fist", hand_extra=("--silent-motor", "4"))
    session = zsession(router)
    state = Collector(session, "hand/left/state", HAND_STATE)
    status = Collector(session, "hand/left/status", NODE_STATUS)
    # a cycle late under load may miss motor 3 too; the claim is motor 4 silent while motor 3 answers
    silent = state.wait_for(lambda m: m.status[3] == 250 and m.status[2] == 0, timeout=15,
                            what="motor 4 reported as no reply, motor 3 answering")
    assert not silent.simulated, "a real (emulated) hand's state is measured"
    counted = status.wait_for(lambda m: m.counters.get("bus_reply_timeouts", 0) > 10, timeout=10,
                              what="reply timeouts counted")
    assert counted.health == "degraded"


def test_shadow_sim_targets(procs, router, tmp_path, zsession):
    _, glove_link = start_glove_emulator(procs, tmp_path, "--pose", "fist", "--noise", "0", "--drift", "0")
    glove = procs.cdf("glove", "--side", "left", "--port", glove_link, "--connect", router)
    sim = procs.cdf("hand", "shadow-sim", "--side", "left", "--connect", router)
    wait_for_line(glove, "running")
    wait_for_line(sim, "running")
    session = zsession(router)
    commands = Collector(session, "hand/left/command", HAND_COMMAND)
    assert Collector(session, "hand/left/state", HAND_STATE).latest().simulated, "shadow-sim measures nothing"
    last = commands.latest()
    assert last.hand == "shadow-sim" and len(last.target) == 24 and last.motor == []
    dip = closed_form(named_poses()["fist"])[GLOVE_JOINT_INDEX["index_dip"]]     # as the glove reads it
    # FFJ1 = DIP, once the smoother has converged on the glove's reading
    commands.wait_for(lambda m: abs(m.target[5] - dip) < np.radians(1.0), timeout=15, what="FFJ1 at the DIP")


def test_a_missed_reply_is_not_the_end_of_a_contact(procs, router, tmp_path, zsession):
    """10 % of the hand's replies lost: the index motor pressing an object keeps reporting its current
    (a lost reply used to be published as 0 A, which let the cable lock go for a cycle)."""
    _, bridge, _ = rig(procs, router, tmp_path, pose="fist", hand_extra=("--object", "index:0.4", "--drop-pct", "10"))
    index_motor = hand_spec("ry-h2").force_motors[1]
    session = zsession(router)
    currents = Collector(session, "hand/left/current", HAND_CURRENT)
    status = Collector(session, "hand/left/status", NODE_STATUS)
    currents.wait_for(lambda m: m.current[index_motor] > 0.1, timeout=15, what="the index pressing the object")
    t_contact = time.monotonic()
    wait_until(lambda: len(currents.since(t_contact)) >= 300, 15, "300 current samples in contact")
    pressing = [m.current[index_motor] for m in currents.since(t_contact)]
    assert min(pressing) > 0.1, f"{sum(c <= 0.1 for c in pressing)} of {len(pressing)} samples lost the contact"
    status.wait_for(lambda m: m.counters.get("held_readings", 0) >= 20, timeout=15, what="missed replies counted")


def test_replies_that_came_in_time_are_read_after_the_bridge_was_off_the_cpu(procs, router, tmp_path, zsession):
    """The bridge stopped (SIGSTOP) 40 times for 15 ms while its replies come in on time: past its
    deadline it still reads what arrived, so no reply is counted as a timeout (nor read as the next
    cycle's). Before, each stop in a reply wait cost the cycle's replies."""
    hand_emu, hand_link = start_hand_emulator(procs, tmp_path)
    bridge = procs.cdf("hand", "ry-h2", "--side", "left", "--port", hand_link, "--connect", router)
    wait_for_line(bridge, "running")
    status = Collector(zsession(router), "hand/left/status", NODE_STATUS)
    status.wait_for(lambda m: m.counters.get("bus_cycles", 0) > 50, timeout=10, what="the bus cycling")
    # what this machine's load costs without stops, over a window as long as the stops' one below
    t_base, base_start = status.items[-1][0], status.items[-1][1].counters
    wait_until(lambda: [m for t, m in list(status.items) if t > t_base + 2.6], 10, "a status after the baseline")
    before = status.items[-1][1].counters
    baseline = {c: before.get(c, 0) - base_start.get(c, 0) for c in ("bus_reply_timeouts", "bus_unexpected_frames")}
    for _ in range(40):
        bridge.send_signal(signal.SIGSTOP)
        time.sleep(0.015)                 # the fault's duration (off the CPU), not a synchronisation
        bridge.send_signal(signal.SIGCONT)
        time.sleep(0.02)
    t_done = time.monotonic()
    wait_until(lambda: [m for t, m in list(status.items) if t > t_done + 1.2], 10, "a status after the stops")
    last = status.items[-1][1]
    # about half the stops land in a reply wait (21 timeouts of 40 stops before the fix); a loaded
    # machine may delay the emulator itself now and then, which is a real timeout: the baseline's count
    for counter in ("bus_reply_timeouts", "bus_unexpected_frames"):
        during = last.counters.get(counter, 0) - before.get(counter, 0)
        assert during - baseline[counter] < 5, (counter, during, baseline, before, last.counters)
