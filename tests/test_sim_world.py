"""The simulated workcell: a hand grasps and lifts a cup by physics; bad commands never destabilise it.

In-process tests drive the World class itself (the physics and its guard);
the process test runs `cdf sim` on a real router and feeds it a wrist pose
through the real tracker stream.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("mujoco")

from cdf_fabric.messages import TrackerPose  # noqa: E402
from cdf_fabric.pubsub import Publisher  # noqa: E402
from cdf_fabric.streams import SIM_EVENT, SIM_WORLD, TRACKER_POSE  # noqa: E402
from workcell.world import World  # noqa: E402

from .conftest import wait_for_line  # noqa: E402
from .helpers.fabric import Collector  # noqa: E402

SIDE_GRASP = (0.7071068, 0.0, 0.0, 0.7071068)     # x y z w: palm facing +y, fingers forward (right hand)
CLOSE = [0.9, 0.6, 0.8, 0.8, 0.8, 0.8]


def _go(world: World, pos, steps: int) -> None:
    world.set_wrist("right", pos, SIDE_GRASP)
    world.step(steps)


def test_hand_grasps_and_lifts_a_cup_with_contact_current():
    w = World("cups", seed=3)
    cup = w.data.body("cup_a").xpos.copy()
    grasp = (cup[0] - 0.068, cup[1] - 0.053, 0.80)
    _go(w, (grasp[0], grasp[1], 0.95), 300)
    _go(w, grasp, 400)
    free = w.hand_state("right")["current"]
    w.command_hand("right", CLOSE, [1.0] * 6, [1.0] * 6, [True] * 6)
    w.step(700)
    held = w.hand_state("right")
    _go(w, (grasp[0], grasp[1], 0.95), 800)
    assert max(abs(c) for c in free) < 0.0065, f"free hand reads contact current: {free}"
    assert max(held["current"][2:]) > 0.065, f"no finger presses the cup by 1 N: {held}"
    assert max(held["contact"]) > 1.0, held
    assert w.success()["cup_lifted"], w.data.body("cup_a").xpos
    assert w.counters.resets == 0


def test_non_finite_state_resets_the_world_with_a_logged_event(caplog):
    w = World("cups", seed=1)
    w.step(50)
    w.data.qvel[0] = math.nan                       # what a blown-up solve leaves behind
    w.step(1)
    assert w.counters.resets == 1 and "non-finite" in w.events[-1][1]
    assert "world reset" in caplog.text
    w.step(50)
    assert np.all(np.isfinite(w.data.qpos)) and w.counters.resets == 1
    w.data.qvel[w.model.jnt_dofadr[w.model.joint("cup_b").id]] = 1e4     # an explosion, still finite
    w.step(1)
    assert w.counters.resets == 2 and "cup_b moves" in w.events[-1][1]


def test_bad_and_unreachable_commands_leave_the_world_stable():
    w = World("cups", seed=2)
    assert not w.command_hand("right", [math.nan] * 6, [1.0] * 6, [1.0] * 6, [True] * 6)
    assert not w.command_hand("right", [0.5] * 5, [1.0] * 5, [1.0] * 5, [True] * 5)
    assert not w.set_wrist("right", (math.nan, 0.0, 1.0), SIDE_GRASP)
    assert not w.set_wrist("right", (0.5, 0.0, 1.0), (0.0, 0.0, 0.0, 0.0))
    assert w.counters.refused_commands == 4
    # far out of reach, then deep inside the table: clamped to the workspace, pressed onto the table top
    assert w.set_wrist("right", (5.0, -3.0, 9.0), SIDE_GRASP)
    w.step(500)
    assert np.allclose(w.data.body("right_hand").xpos, (1.0, -0.6, 1.5), atol=0.01)
    assert w.set_wrist("right", (0.6, -0.2, -2.0), SIDE_GRASP)
    w.command_hand("right", [1.0] * 6, [10.0] * 6, [20.0] * 6, [True] * 6)
    w.step(1500)
    hand = w.data.body("right_hand").xpos
    assert w.counters.clamped_poses == 2
    assert np.all(np.isfinite(w.data.qpos)) and w.counters.resets == 0
    assert hand[2] > 0.72, f"hand went through the table: {hand}"
    assert float(np.max(np.abs(w.data.qvel))) < 5.0, "the pressed hand does not come to rest"


def test_cdf_sim_follows_the_tracker_and_reports_real_time(procs, router, zsession):
    sim = procs.cdf("sim", "--scene", "empty", "--connect", router)
    s = zsession(router)
    events = Collector(s, SIM_EVENT.key("both"), SIM_EVENT)
    world = Collector(s, SIM_WORLD.key("both"), SIM_WORLD)
    wait_for_line(sim, "running scene empty")
    pub = Publisher(s, TRACKER_POSE, TRACKER_POSE.key("right"))
    target = [0.55, -0.20, 1.05]

    def near(msg) -> bool:
        pub.put(TrackerPose(position=target, quat=[0.0, 0.0, 0.0, 1.0], lin_vel=[0.0] * 3, ang_vel=[0.0] * 3,
                            frame="robot_base", valid=True, serial="T"))
        return np.linalg.norm(np.array(msg.pose("right_hand")[:3]) - target) < 0.005

    msg = world.wait_for(near, timeout=20, what="the right hand at the tracker's pose")
    assert msg.resets == 0 and msg.scene == "empty" and msg.rtf > 0
    assert events.wait_for(lambda e: e.event == "start").reason.startswith("scene empty")
