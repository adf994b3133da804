"""The RY-H1 in the simulated world: differential pairs as tendons, a left hand that swaps m1 and m2.

World-level checks run MuJoCo in this process; the end-to-end test runs the
real bus: glove emulator -> glove bridge -> `cdf hand ry-h1` -> Ruiyan bytes on
a PTY -> `cdf emulate hand ry-h1 --sim` -> `cdf sim --hand ry-h1` and back.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

from cdf_fabric.streams import HAND_COMMAND, HAND_STATE  # noqa: E402
from hand_bridges.models import RY_H1  # noqa: E402
from workcell.world import World  # noqa: E402

from .conftest import wait_for_line  # noqa: E402
from .helpers.fabric import Collector  # noqa: E402
from .helpers.glove import start_bridge, start_glove_emulator  # noqa: E402

INDEX_SWING, INDEX_PROX, INDEX_DISTAL = 3, 4, 5


def _toward_thumb(world: World, side: str) -> float:
    """How far the index tip moved sideways towards the thumb, in the hand's own frame (m)."""
    hand = world.data.body(f"{side}_hand")
    r = hand.xmat.reshape(3, 3)
    tip = r.T @ (world.data.geom(f"{side}_index_tip").xpos - hand.xpos)
    base = r.T @ (world.data.body(f"{side}_index_prox").xpos - hand.xpos)
    thumb = r.T @ (world.data.body(f"{side}_thumb_prox").xpos - hand.xpos)
    return float(np.sign(thumb[1]) * (tip[1] - base[1]))


def test_both_hands_swing_the_same_way_for_the_same_joint_target():
    """The bridge's pair map (left hands swap m1 and m2) against the world's left model: one anatomy."""
    world = World("empty", hand="ry-h1")
    q = np.zeros(15)
    q[INDEX_SWING], q[INDEX_PROX], q[INDEX_DISTAL] = np.radians(10), np.radians(45), np.radians(30)
    for side in ("left", "right"):
        words = RY_H1.joints_to_motors(q, side)
        assert world.command_hand(side, (words / 4095).tolist(), [3.0] * 15, [1.0] * 15, [True] * 15)
    world.step(1500)
    for side in ("left", "right"):
        assert _toward_thumb(world, side) > 0.005, f"{side}: +10 deg swing moves the index towards the thumb"
        measured = RY_H1.motors_to_joints(np.asarray(world.hand_state(side)["position"]) * 4095, side)
        np.testing.assert_allclose(np.degrees(measured[3:6]), [10.0, 45.0, 30.0], atol=0.5)


def test_glove_drives_the_simulated_ry_h1_over_its_bus(procs, router, tmp_path, zsession):
    sim = procs.cdf("sim", "--scene", "empty", "--hand", "ry-h1", "--connect", router)
    wait_for_line(sim, "running scene empty")
    hand_link = str(tmp_path / "hand")
    hand_emu = procs.cdf("emulate", "hand", "ry-h1", "--link", hand_link, "--sim", "--side", "left",
                         "--connect", router)
    wait_for_line(hand_emu, "ready")
    _, glove_link = start_glove_emulator(procs, tmp_path, "--pose", "fist", "--noise", "0", "--drift", "0")
    start_bridge(procs, router, glove_link)
    wait_for_line(procs.cdf("hand", "ry-h1", "--side", "left", "--port", hand_link, "--connect", router), "running")
    s = zsession(router)
    states = Collector(s, HAND_STATE.key("left"), HAND_STATE)
    commands = Collector(s, HAND_COMMAND.key("left"), HAND_COMMAND)

    def reached(state) -> bool:                 # the fist's index proximal joint, as the world measured it
        target = commands.items[-1][1].target if commands.items else None
        return (target is not None and target[INDEX_PROX] > 0.6
                and abs(state.position[INDEX_PROX] - target[INDEX_PROX]) < 0.05
                and abs(state.position[INDEX_DISTAL] - target[INDEX_DISTAL]) < 0.05)

    state = states.wait_for(reached, timeout=40, what="the simulated RY-H1 index at the fist's target")
    assert state.hand == "ry-h1" and not state.simulated and all(code == 0 for code in state.status)
