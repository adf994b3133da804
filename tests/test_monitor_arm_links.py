"""The monitor draws each arm as its links, from the robot registry's model and the measured joints."""

from __future__ import annotations

import numpy as np
import rerun as rr
from rerun.chunk import RrdReader

from arm_teleop.emulator.kinematic import ForwardKinematics
from cdf_fabric import messages as m
from cdf_fabric.robots import DEFAULT_ROBOT, load_robot
from rig_monitor.arm_links import ArmLinks
from rig_monitor.rerun_log import RigLogger

ROBOT = load_robot(DEFAULT_ROBOT)


def _random_joints(rng, side):
    arm = ROBOT.arm(side)
    return [float(rng.uniform(lo, hi)) for lo, hi in zip(arm.lower, arm.upper, strict=True)]


def test_links_are_rigid_start_at_the_base_and_end_at_the_reported_end_effector():
    rng = np.random.default_rng(3)
    links = ArmLinks()
    for side in ("left", "right"):
        arm = ROBOT.arm(side)
        fk = ForwardKinematics(str(ROBOT.model_path), arm.joints, arm.ee_site, {ROBOT.lift.joint: ROBOT.lift.home})
        home = links.links(ROBOT.name, side, list(arm.home), ROBOT.lift.home)
        assert home is not None and len(home) >= len(arm.joints) // 2 + 2
        lengths = np.linalg.norm(np.diff(home, axis=0), axis=1)
        assert lengths.sum() > 0.5, "an arm of the paper's class reaches more than half a metre"
        for _ in range(20):
            q = _random_joints(rng, side)
            pts = links.links(ROBOT.name, side, q, ROBOT.lift.home)
            np.testing.assert_allclose(pts[0], home[0], atol=1e-9)          # the base does not move
            np.testing.assert_allclose(np.linalg.norm(np.diff(pts, axis=0), axis=1), lengths, atol=1e-9)
            np.testing.assert_allclose(pts[-1], fk.ee(q)[0], atol=1e-9)     # ends where the arm says its hand is
        raised = links.links(ROBOT.name, side, list(arm.home), ROBOT.lift.home + 0.05)
        np.testing.assert_allclose(raised[1:] - home[1:], [[0, 0, 0.05]] * (len(home) - 1), atol=1e-9)


def test_an_arm_that_cannot_be_drawn_says_why():
    links = ArmLinks()
    assert links.links("no-such-robot", "left", [0.0] * 7) is None
    assert "no-such-robot" in links.problem("no-such-robot")
    assert links.links(ROBOT.name, "left", [0.0] * 3) is None, "3 joints do not fit a 7-joint arm"


def test_a_robot_file_given_to_the_monitor_is_found(tmp_path):
    toml = DEFAULT_ROBOT.read_text().replace('name = "agibot-like"', 'name = "lab-copy"')
    toml = toml.replace('model = "agibot_like.xml"', f'model = "{DEFAULT_ROBOT.parent / "agibot_like.xml"}"')
    (tmp_path / "lab.toml").write_text(toml)
    assert ArmLinks().links("lab-copy", "left", [0.0] * 7) is None
    assert ArmLinks((tmp_path / "lab.toml",)).links("lab-copy", "left", [0.0] * 7) is not None


def test_the_rrd_holds_the_arm_links_and_one_alert_for_an_unknown_robot(tmp_path):
    rrd = tmp_path / "arm.rrd"
    rr.init("arm_links_test", spawn=False)
    rr.save(str(rrd))
    logger = RigLogger()
    arm = ROBOT.arm("left")
    for i in range(5):
        now = 1_000_000_000 * (i + 1)
        state = m.ArmState(robot=ROBOT.name, joints=list(arm.home), velocity=[0.0] * 7, ee_pos=[0.4, 0.2, 0.9],
                           ee_quat=[0.0, 0.0, 0.0, 1.0], fault="", src_ns=now)
        logger.handle("arm/left/state", state, now)
        odd = m.ArmState(robot="mystery", joints=[0.0] * 7, velocity=[0.0] * 7, ee_pos=[0.4, 0.2, 0.9],
                         ee_quat=[0.0, 0.0, 0.0, 1.0], fault="", src_ns=now)
        logger.handle("arm/right/state", odd, now)
    rr.disconnect()
    rows: dict[str, int] = {}
    for chunk in RrdReader(rrd).stream().collect().stream():
        rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    assert rows.get("/world/left/arm/links", 0) == 5, sorted(rows)
    assert "/world/right/arm/links" not in rows
    assert rows.get("/log/alerts", 0) == 1, "one alert for the robot that cannot be drawn, not one per sample"
