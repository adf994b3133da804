"""Arm IK (mink), clutch mapping and robot files: accuracy, no jump, limits, singularities."""

from __future__ import annotations

import numpy as np
import pytest

from arm_teleop.clutch import Clutch, MappingConfig, clamp_to_box
from arm_teleop.emulator.kinematic import ForwardKinematics, KinematicJoints
from arm_teleop.ik import ArmIK, rotation_error
from cdf_fabric.errors import ConfigError
from cdf_fabric.robots import DEFAULT_ROBOT, load_robot
from cdf_fabric.transforms import matrix_to_quat, quat_to_matrix

DT = 0.01


@pytest.fixture(scope="module")
def robot():
    return load_robot()


@pytest.fixture(scope="module")
def ik(robot):
    return ArmIK(robot, "left")


def independent_fk(robot, side="left"):
    arm = robot.arm(side)
    return ForwardKinematics(str(robot.model_path), arm.joints, arm.ee_site, {robot.lift.joint: robot.lift.home})


def converge(ik, q, target_pos, target_rot, steps=800):
    v = np.zeros_like(q)
    for _ in range(steps):
        q, v = ik.step(q, v, target_pos, target_rot, DT)
    return q


def test_ik_reaches_reachable_targets_within_1mm_1deg(robot, ik):
    fk = independent_fk(robot)
    rng = np.random.default_rng(7)
    home = np.array(robot.arm("left").home)
    for _ in range(6):
        q_goal = np.clip(home + rng.uniform(-0.6, 0.6, home.size), ik.lower + 0.05, ik.upper - 0.05)
        p_goal, r_goal = fk.ee(q_goal)
        q = converge(ik, home.copy(), p_goal, r_goal)
        p, r = fk.ee(q)          # measured by the emulator's own kinematics, not the IK's
        assert np.linalg.norm(p - p_goal) <= 1e-3
        assert np.degrees(rotation_error(r, r_goal)) <= 1.0


def test_engage_never_jumps(robot, ik):
    rng = np.random.default_rng(3)
    home = np.array(robot.arm("left").home)
    q = np.clip(home + rng.uniform(-0.8, 0.8, home.size), ik.lower, ik.upper)
    ee_pos, ee_rot = ik.forward(q)
    clutch = Clutch(MappingConfig(position_scale=1.5, rotation_scale=0.7))
    wrist_pos, wrist_rot = np.array([0.4, 0.3, 1.0]), quat_to_matrix([0.3, -0.2, 0.1, 0.93])
    clutch.engage(wrist_pos, wrist_rot, ee_pos, ee_rot)
    t_pos, t_rot = clutch.target(wrist_pos, wrist_rot)
    assert np.allclose(t_pos, ee_pos) and rotation_error(t_rot, ee_rot) < 1e-9
    q_next, _ = ik.step(q, np.zeros_like(q), t_pos, t_rot, DT)
    assert np.max(np.abs(q_next - q)) <= np.max(ik.amax) * DT * DT + 1e-9


def test_relative_motion_is_scaled(robot, ik):
    clutch = Clutch(MappingConfig(position_scale=0.5))
    clutch.engage([0, 0, 0], np.eye(3), [0.4, 0.2, 0.9], np.eye(3))
    pos, rot = clutch.target([0.2, 0.0, -0.1], np.eye(3))
    assert np.allclose(pos, [0.5, 0.2, 0.85]) and np.allclose(rot, np.eye(3))
    assert clutch.release("stale_pose") and not clutch.engaged and clutch.reason == "stale_pose"
    with pytest.raises(RuntimeError):
        clutch.target([0, 0, 0], np.eye(3))


def test_workspace_box_clamps(robot):
    arm = robot.arm("left")
    pos, clamped = clamp_to_box(np.array([2.0, 0.1, 0.2]), arm.workspace_min, arm.workspace_max)
    assert clamped and pos[0] == arm.workspace_max[0] and pos[2] == arm.workspace_min[2] and pos[1] == 0.1


def test_through_singularity_velocity_and_acceleration_bounded(robot, ik):
    # a target far beyond reach along the straightened arm, then back: the
    # fully stretched arm is singular; every step must respect the limits
    home = np.array(robot.arm("left").home)
    q, v = home.copy(), np.zeros(home.size)
    p0, r0 = ik.forward(q)
    far = p0 + np.array([1.5, 0.0, 0.0])
    path = [far] * 150 + [p0] * 300       # 3 s back: the stretched arm is far from the folded home
    for target in path:
        q_next, v_next = ik.step(q, v, target, r0, DT)
        assert np.all(np.abs(v_next) <= ik.vmax + 1e-9)
        assert np.all(np.abs(v_next - v) <= ik.amax * DT + 1e-6)
        assert np.all(q_next >= ik.lower - 1e-12) and np.all(q_next <= ik.upper + 1e-12)
        assert np.all(np.isfinite(q_next))
        q, v = q_next, v_next
    p, _ = ik.forward(q)
    assert np.linalg.norm(p - p0) < 0.02


def test_quaternion_round_trip():
    q = np.array([0.1, -0.4, 0.3, 0.86])
    q /= np.linalg.norm(q)
    assert np.allclose(matrix_to_quat(quat_to_matrix(q)), q, atol=1e-9)


def test_kinematic_arm_respects_limits(robot):
    arm = robot.arm("right")
    joints = KinematicJoints(arm.home, arm.lower, arm.upper, arm.max_velocity, arm.max_acceleration)
    joints.set_target(np.array(arm.upper) + 1.0)          # beyond the range: clipped
    prev_v = joints.v.copy()
    for _ in range(500):
        joints.step(DT)
        assert np.all(np.abs(joints.v) <= np.array(arm.max_velocity) + 1e-9)
        assert np.all(np.abs(joints.v - prev_v) <= np.array(arm.max_acceleration) * DT + 1e-9)
        prev_v = joints.v.copy()
    assert np.allclose(joints.q, arm.upper, atol=1e-3)


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace('model = "agibot_like.xml"', 'model = "missing.xml"'), "missing.xml"),
    (lambda t: t.replace('ee_site = "left_ee"', 'ee_site = "nowhere"'), "ee_site"),
    (lambda t: t.replace("home = [0.25, 0.139,", "home = [9.0, 0.139,", 1), "outside its range"),
    (lambda t: t.replace("max_velocity = [2.0, 2.0, 2.5, 2.5, 3.0, 3.0, 3.0]", "max_velocity = [2.0]", 1),
     "max_velocity"),
    (lambda t: t.replace('commanded_by = "left"', 'commanded_by = "middle"'), "commanded_by"),
    (lambda t: t + "\n[[[broken", "robot file"),
])
def test_bad_robot_files_get_one_clear_error(tmp_path, edit, message):
    text = DEFAULT_ROBOT.read_text()
    (tmp_path / "agibot_like.xml").write_text((DEFAULT_ROBOT.parent / "agibot_like.xml").read_text())
    bad = tmp_path / "robot.toml"
    bad.write_text(edit(text))
    with pytest.raises(ConfigError, match=message):
        load_robot(bad)
