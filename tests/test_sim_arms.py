"""The simulated hands ride the robot's arms (`cdf sim --arms`).

World-level tests run the composed MuJoCo model in this process and compare
the world's end effector with the robot file's own model, compiled alone
(MuJoCo forward kinematics of robot_models/agibot_like.xml, not the world's
composition).  The end-to-end test runs every hop as a process on a real
router: wrist poses -> `cdf arm --backend zenoh` (clutch, IK) <- `cdf sim --arms` (the world is the arm driver: arm/left/command in, arm/left/state out) -> the
hand in sim/both/world.
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time

import mujoco
import numpy as np
import pytest

pytest.importorskip("mink")

from cdf_fabric.messages import TrackerPose  # noqa: E402
from cdf_fabric.pubsub import Publisher  # noqa: E402
from cdf_fabric.robots import DEFAULT_ROBOT, load_robot  # noqa: E402
from cdf_fabric.streams import ARM_STATE, NODE_STATUS, SIM_WORLD, TRACKER_POSE  # noqa: E402
from workcell.build import HOME, ROBOT_BASE, arm_adapter, build, build_for_state, set_state  # noqa: E402
from workcell.scene_hands import SIM_HAND_MODELS  # noqa: E402
from workcell.world import World  # noqa: E402

from .conftest import REPO, wait_for_line  # noqa: E402
from .helpers.fabric import Collector  # noqa: E402
from .helpers.wait import wait_until  # noqa: E402

ROBOT = load_robot(DEFAULT_ROBOT)
OFF_HOME = np.array([0.25, 0.10, 0.15, 0.35, -0.2, 0.15, 0.1])


def robot_alone_ee(joints, lift: float) -> tuple[np.ndarray, np.ndarray]:
    """The left end-effector site's pose in the world from the robot's own model file, compiled on its own
    (its base stands at ROBOT_BASE in the workcell)."""
    model = mujoco.MjModel.from_xml_path(str(ROBOT.model_path))
    data = mujoco.MjData(model)
    for name, value in zip(ROBOT.arm("left").joints, joints, strict=True):
        data.qpos[model.joint(name).qposadr[0]] = value
    data.qpos[model.joint(ROBOT.lift.joint).qposadr[0]] = lift
    mujoco.mj_kinematics(model, data)
    site = model.site(ROBOT.arm("left").ee_site).id
    return data.site_xpos[site] + np.array(ROBOT_BASE), data.site_xmat[site].reshape(3, 3).copy()


def test_at_home_the_hands_are_at_the_home_mounts():
    world = World("cups", seed=1, robot=ROBOT)
    world.step(300)
    for side in ("left", "right"):
        hand = world.data.body(f"{side}_hand")
        assert np.allclose(hand.xpos, HOME[side][0], atol=2e-3), side
        assert abs(np.dot(hand.xquat, HOME[side][1])) > 0.9999, f"{side}: the palm faces as at the home mount"


@pytest.mark.parametrize("hand", SIM_HAND_MODELS)
def test_every_simulated_hand_rides_the_arms(hand):
    world = World("empty", hand=hand, robot=ROBOT)     # names of hand and robot bodies must not clash
    world.step(20)
    assert world.unstable() == ""


def test_the_home_posture_puts_the_flanges_at_the_home_mounts():
    model = build("cups", robot=ROBOT)
    for side in ("left", "right"):
        offset, _ = arm_adapter(model, ROBOT, side)
        assert np.linalg.norm(offset) < 1e-3, f"{side}: the hand sits on the flange face, not {offset} m off it"


def test_the_hand_follows_the_arm_the_driver_measured():
    world = World("cups", seed=1, robot=ROBOT)
    world.step(50)
    joints = np.array(ROBOT.arm("left").home) + OFF_HOME
    assert world.set_arm("left", joints) and world.set_lift(0.2)
    world.step(600)                                   # 1.2 s: the mount approaches at <= 1 m/s
    ee_pos, ee_rot = robot_alone_ee(joints, 0.2)
    site = world.arms["left"].site
    assert np.allclose(world.data.site_xpos[site], ee_pos, atol=1e-6), "the world's arm is the robot file's arm"
    assert np.allclose(world.data.site_xmat[site].reshape(3, 3), ee_rot, atol=1e-6)
    moved = np.linalg.norm(ee_pos - robot_alone_ee(ROBOT.arm("left").home, ROBOT.lift.home)[0])
    assert moved > 0.1, "the test pose is far from home"
    # the hand keeps its home offset from the flange (the adapter): the same in the flange frame as at home
    hand_in_flange = ee_rot.T @ (world.data.body("left_hand").xpos - ee_pos)
    home_pos, home_rot = robot_alone_ee(ROBOT.arm("left").home, ROBOT.lift.home)
    home_in_flange = home_rot.T @ (np.array(HOME["left"][0]) - home_pos)
    assert np.allclose(hand_in_flange, home_in_flange, atol=3e-3), (hand_in_flange, home_in_flange)
    hand_rot = np.zeros(9)
    mujoco.mju_quat2Mat(hand_rot, world.data.body("left_hand").xquat)
    home_rot = np.zeros(9)
    mujoco.mju_quat2Mat(home_rot, np.array(HOME["left"][1]))
    # the hand turns with the flange: its orientation in the flange frame is the one it has at home
    assert np.allclose(ee_rot.T @ hand_rot.reshape(3, 3), home_pos_rot(home_rot), atol=5e-3)
    raised = np.array(HOME["right"][0]) + [0.0, 0.0, 0.2 - ROBOT.lift.home]
    assert np.allclose(world.data.body("right_hand").xpos, raised, atol=2e-3), "the other arm held, the lift raised it"
    assert world.unstable() == "" and world.counters.resets == 0


def home_pos_rot(home_rot: np.ndarray) -> np.ndarray:
    """The hand's home orientation in the home flange frame (robot file alone)."""
    _, flange_rot = robot_alone_ee(ROBOT.arm("left").home, ROBOT.lift.home)
    return flange_rot.T @ home_rot.reshape(3, 3)


def test_a_reset_keeps_the_arm_and_puts_the_hand_on_its_flange():
    world = World("cups", seed=1, robot=ROBOT)
    joints = np.array(ROBOT.arm("left").home) + OFF_HOME
    world.set_arm("left", joints)
    world.step(600)
    on_arm = world.data.body("left_hand").xpos.copy()
    world.reset("test")
    assert np.allclose(world.data.body("left_hand").xpos, on_arm, atol=3e-3), "no trip back to the home mount"
    assert np.array_equal(world.arms["left"].joints, joints), "the arm stays where its driver holds it"
    world.step(100)
    assert np.allclose(world.data.body("left_hand").xpos, on_arm, atol=3e-3)
    assert world.unstable() == ""


def test_mount_targets_from_the_flange_stay_in_the_workspace_box():
    world = World("empty", robot=ROBOT)
    low = np.array(ROBOT.arm("left").home)
    low[3] = -0.3                      # the elbow nearly straight: the arm hangs, the flange 0.3 m below the table top
    world.set_arm("left", low)
    world.step(400)
    assert world.counters.clamped_poses >= 1
    assert world.data.mocap_pos[world.mocap["left"]][2] >= 0.70 - 1e-9


def test_malformed_arm_joints_are_refused_and_never_applied():
    world = World("cups", seed=1, robot=ROBOT)
    home = np.array(ROBOT.arm("left").home)
    for bad in ([float("nan")] * 7, [0.0] * 6, [0.0] * 8):
        assert not world.set_arm("left", bad)
    assert not world.set_lift(float("inf"))
    assert world.counters.refused_commands == 4
    assert np.array_equal(world.arms["left"].joints, home)
    assert world.set_arm("left", home + 100.0), "out of range: clipped to the model's joint ranges"
    assert np.array_equal(world.arms["left"].joints, np.array(ROBOT.arm("left").upper))


def test_a_world_state_renders_the_arms_where_they_were():
    world = World("cups", seed=1, robot=ROBOT)
    joints = np.array(ROBOT.arm("left").home) + OFF_HOME
    world.set_arm("left", joints)
    world.set_lift(0.3)
    world.step(200)
    poses, named = world.snapshot()
    assert named["lift"] == pytest.approx(0.3) and named["left_elbow"] == pytest.approx(joints[3])
    model = build_for_state("cups", named, ROBOT.name)    # as a renderer rebuilds it from a recording
    data = mujoco.MjData(model)
    set_state(model, data, world.free_bodies, poses, named)
    site = model.site(ROBOT.arm("left").ee_site).id
    assert np.allclose(data.site_xpos[site], world.data.site_xpos[site], atol=1e-9)
    hand = model.body("left_hand").id
    assert np.allclose(data.xpos[hand], world.data.body("left_hand").xpos, atol=1e-9)


class Wrist:
    """Wrist poses at 100 Hz (a tracker), until stopped."""

    def __init__(self, session, position, side: str = "left"):
        self.pub = Publisher(session, TRACKER_POSE, TRACKER_POSE.key(side))
        self.side = side
        self.position = np.array(position, float)
        self.running = True
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        quat = list(HOME[self.side][1][1:]) + [HOME[self.side][1][0]]       # xyzw
        while self.running:
            self.pub.put(TrackerPose(position=self.position.tolist(), quat=quat, lin_vel=[0.0] * 3,
                                     ang_vel=[0.0] * 3, frame="robot_base", valid=True, serial="TEST"))
            time.sleep(0.01)     # the tracker's own rate, not a synchronisation

    def stop(self):
        self.running = False
        self.thread.join(2)


def _hand_position(msg) -> np.ndarray:
    return np.array(msg.pose("left_hand")[:3])


@pytest.mark.timeout(120)
def test_the_wrist_moves_the_simulated_hand_through_the_arm(procs, router, zsession, tmp_path):
    sim = procs.cdf("sim", "--scene", "empty", "--arms", "--connect", router)
    wait_for_line(sim, "arms of agibot-like", timeout=60)
    # the test's wrist thread shares the pytest process: a 1 s pose timeout, so a loaded machine's
    # scheduling gap is not a stale-pose release (the release itself: tests/test_arm_e2e.py)
    arm = procs.cdf("arm", "--side", "left", "--backend", "zenoh", "--allow-uncalibrated", "--pose-timeout-ms",
                    "1000", "--connect", router)
    wait_for_line(arm, "running", timeout=60)
    session = zsession(router)
    worlds = Collector(session, SIM_WORLD.key("both"), SIM_WORLD)
    home = np.array(HOME["left"][0])
    worlds.wait_for(lambda w: np.linalg.norm(_hand_position(w) - home) < 3e-3, 30, "the hand at its home mount")
    # a tracker pose far away is not a mount target: only the arm moves the hand
    stray = Publisher(session, TRACKER_POSE, TRACKER_POSE.key("right"))
    stray.put(TrackerPose(position=[0.9, -0.5, 1.4], quat=[0.0, 0.0, 0.0, 1.0], lin_vel=[0.0] * 3, ang_vel=[0.0] * 3,
                          frame="robot_base", valid=True, serial="STRAY"))
    stray.close()
    wrist = Wrist(session, home)
    try:
        out = subprocess.run([sys.executable, "-m", "cdf_cli", "clutch", "left", "on", "--connect", router],
                             capture_output=True, text=True, timeout=30, cwd=REPO)
        assert out.returncode == 0 and "engaged" in out.stdout, out.stdout + out.stderr
        wrist.position = home + np.array([0.08, -0.05, -0.06])
        goal = wrist.position.copy()
        seen = worlds.wait_for(lambda w: np.linalg.norm(_hand_position(w) - goal) < 0.01, 30,
                               f"the simulated hand at the wrist's new position {goal}")
        assert seen.joints["left_elbow"] != pytest.approx(ROBOT.arm("left").home[3], abs=1e-3), "the arm moved"
        right = np.array(seen.pose("right_hand")[:3])
        assert np.linalg.norm(right - np.array(HOME["right"][0])) < 3e-3, "the stray tracker pose moved nothing"
    finally:
        wrist.stop()
    # the world is the left arm's driver: its state is the world's own arm, in robot_base
    states = Collector(session, ARM_STATE.key("left"), ARM_STATE)
    state = states.wait_for(lambda st: max(map(abs, st.velocity)) < 1e-9, 15, "the released arm at rest")
    later = time.monotonic()
    world = wait_until(lambda: worlds.since(later), 5, "a world state with the arm at rest")[-1]
    assert state.robot == ROBOT.name
    assert state.joints == pytest.approx([world.joints[j] for j in ROBOT.arm("left").joints], abs=1e-9)
    assert np.allclose(np.array(state.ee_pos) + ROBOT_BASE, _hand_position(world), atol=3e-3), \
        "ee_pos is the flange in robot_base: the hand sits on it"
    # an arm teleop driving another robot: its commands are counted and never applied
    toml = DEFAULT_ROBOT.read_text().replace('name = "agibot-like"', 'name = "lab-copy"')
    toml = toml.replace('model = "agibot_like.xml"', f'model = "{DEFAULT_ROBOT.parent / "agibot_like.xml"}"')
    (tmp_path / "lab.toml").write_text(toml)
    other = procs.cdf("arm", "--side", "right", "--robot", str(tmp_path / "lab.toml"), "--backend", "zenoh",
                      "--allow-uncalibrated", "--pose-timeout-ms", "1000", "--connect", router)
    wait_for_line(other, "running", timeout=60)
    right_wrist = Wrist(session, HOME["right"][0], side="right")
    try:
        out = subprocess.run([sys.executable, "-m", "cdf_cli", "clutch", "right", "on", "--connect", router],
                             capture_output=True, text=True, timeout=30, cwd=REPO)
        assert out.returncode == 0 and "engaged" in out.stdout, out.stdout + out.stderr
        right_wrist.position = np.array(HOME["right"][0]) + [0.10, 0.05, -0.05]     # it commands a real motion
        status = Collector(session, NODE_STATUS.key("both", device="sim"), NODE_STATUS)
        status.wait_for(lambda st: st.counters.get("command_wrong_robot", 0) >= 50, 15,
                        "the other robot's commands counted")
        later = time.monotonic()
        after = wait_until(lambda: worlds.since(later), 5, "a world state after the count")
        right = np.array(after[-1].pose("right_hand")[:3])
        assert np.linalg.norm(right - np.array(HOME["right"][0])) < 3e-3, "another robot's command moved the arm"
    finally:
        right_wrist.stop()
