"""A finger closing on a cup in the world raises that motor's current through the real hand bridge.

glove emulator -> glove bridge -> hand bridge -> Ruiyan bytes on a PTY -> hand emulator --sim
-> sim/left/hand/command -> cdf sim (physics) -> sim/left/hand/state -> the emulator's bus replies
-> hand bridge -> hand/left/current -> haptics -> glove bridge -> LRA write on the glove emulator.
Every hop is a process on a real router; the tracker pose that puts the hand at the cup is published
on tracker/left/pose like the tracker node's.
"""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest

pytest.importorskip("mujoco")

from cdf_fabric.messages import TrackerPose  # noqa: E402
from cdf_fabric.pubsub import Publisher  # noqa: E402
from cdf_fabric.streams import HAND_CURRENT, HAPTICS_COMMAND, SIM_WORLD, TRACKER_POSE  # noqa: E402
from glove_bridge.registers import LRA_OFF, Reg  # noqa: E402

from .conftest import wait_for_line  # noqa: E402
from .helpers.fabric import Collector, LineLog  # noqa: E402
from .helpers.glove import start_glove_emulator  # noqa: E402
from .helpers.wait import wait_until  # noqa: E402

LEFT_SIDE_GRASP = [-0.7071068, 0.0, 0.0, 0.7071068]     # x y z w: palm facing -y, fingers forward


def test_contact_in_the_world_reaches_the_bridge_current_and_the_glove(procs, router, tmp_path, zsession):
    sim = procs.cdf("sim", "--scene", "cups", "--seed", "3", "--connect", router)
    glove_emu, glove_link = start_glove_emulator(procs, tmp_path, "--pose-sequence", "flat,fist", "--noise", "0",
                                                 "--drift", "0", "--trace-writes")
    writes = LineLog(glove_emu)
    hand_link = str(tmp_path / "hand")
    hand_emu = procs.cdf("emulate", "hand", "ry-h2", "--link", hand_link, "--sim", "--side", "left",
                         "--connect", router)
    wait_for_line(sim, "running scene cups")
    wait_for_line(hand_emu, "ready")
    s = zsession(router)
    world = Collector(s, SIM_WORLD.key("both"), SIM_WORLD)
    cup = np.array(world.latest(timeout=20).pose("cup_b")[:3])
    mount = [cup[0] - 0.068, cup[1] + 0.053, 0.80]
    pub = Publisher(s, TRACKER_POSE, TRACKER_POSE.key("left"))

    def at_cup(msg) -> bool:
        pub.put(TrackerPose(position=mount, quat=LEFT_SIDE_GRASP, lin_vel=[0.0] * 3, ang_vel=[0.0] * 3,
                            frame="robot_base", valid=True, serial="T"))
        return np.linalg.norm(np.array(msg.pose("left_hand")[:3]) - mount) < 0.005

    world.wait_for(at_cup, timeout=20, what="the left hand beside the cup")
    glove = procs.cdf("glove", "--side", "left", "--port", glove_link, "--connect", router)
    hand = procs.cdf("hand", "ry-h2", "--side", "left", "--port", hand_link, "--connect", router)
    haptics = procs.cdf("haptics", "--side", "left", "--connect", router)
    for proc in (glove, hand, haptics):
        wait_for_line(proc, "running")
    current = Collector(s, HAND_CURRENT.key("left"), HAND_CURRENT)
    commands = Collector(s, HAPTICS_COMMAND.key("left"), HAPTICS_COMMAND)
    flat = current.wait(20, timeout=20)[-10:]
    assert max(abs(m.current[2]) for m in flat) < 0.0065, "an open index touches nothing"
    assert commands.wait(5)[-1].level == [0] * 5
    t_fist = time.monotonic()
    glove_emu.send_signal(signal.SIGUSR1)               # the operator closes the hand around the cup
    pressed = current.wait_for(lambda m: m.current[2] > 0.065, timeout=20, what="index current above 65 mA (1 N)")
    assert pressed.force[2] > 1.0
    commands.wait_for(lambda m: m.level[1] >= 1 and not m.released, timeout=10, what="a haptic level for the index")

    wait_until(lambda: any(v[1] != LRA_OFF for _, v in writes.writes(Reg.LRA, since=t_fist)), 10,
               "an LRA waveform for the index written to the glove")
    state = world.latest()
    assert state.resets == 0
    for proc in (haptics, hand, glove, hand_emu, sim):
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(10) == 0
