"""One valid instance of every wire schema (shared by the schema and contract tests)."""

from __future__ import annotations

from cdf_fabric import messages as m


def sample_messages() -> list[m.Message]:
    """One valid instance of every schema in the registry."""
    return [
        m.GloveRaw(words=list(range(500, 521))),
        m.GloveJoints(angles=[0.01 * i for i in range(20)], calib_hash="abcd"),
        m.GloveServo(position=[0.1] * 5, target=[0.2] * 5, mode=[1, 1, 2, 0, 1], torque=[0, 0, 500, 0, 0]),
        m.HapticsCommand(level=[0, 1, 2, 3, 0], lra_mode=[255, 1, 1, 255, 255, 255], lra_gain=[255, 54, 90, 255, 255, 255],
                         ff_mode=[1, 1, 1, 2, 1], ff_tension=[0, 0, 0, 0.5, 0], force=[0, 0.2, 0.7, 1.5, 0],
                         released=False, reason=""),
        m.HapticsRelease(reason="manual", detail="operator"),
        m.HandCommand(hand="ry-h2", target=[0.1] * 6, motor=[100] * 6),
        m.HandCommand(hand="shadow-sim", target=[0.0] * 24, motor=[]),
        m.HandState(hand="ry-h1", position=[0.2] * 15, velocity=[0.0] * 15, status=[0] * 15, pressure=[0] * 15),
        m.HandCurrent(hand="ry-h1", current=[0.065] * 16, force=[1.0] * 16),
        m.TrackerPose(position=[0.1, 0.2, 0.3], quat=[0, 0, 0, 1], lin_vel=[0, 0, 0], ang_vel=[0, 0, 0],
                      frame="robot_base", valid=True, serial="LHR-1234"),
        m.RecorderEvent(event="saved", episode=3, frames=900, partial=False, late_slots=2, reason="", path=""),
        m.NodeStatus(node="glove/left", health="ok", counters={"crc_errors": 2}, stats={"loop_hz": 200.0},
                     config_hash="ff", uptime_s=1.5),
        m.CameraImage(frame_index=12, device_ns=400_000_000, width=640, height=480, encoding="jpeg",
                      data=b"\xff\xd8\xff\xe0 jpeg body"),
        m.CameraInfo(name="head", source="realsense", model="Intel RealSense D455", serial="123", width=640,
                     height=480, fps=30.0, fx=380.0, fy=380.0, cx=320.0, cy=240.0, distortion="brown_conrady",
                     coeffs=[0.0] * 5, depth=True, depth_scale=0.001, jpeg_quality=85),
        m.ArmCommand(robot="agibot-like", joints=[0.1] * 7, velocity=[0.0] * 7, engaged=True,
                     target_pos=[0.4, 0.2, 0.9], target_quat=[0, 0, 0, 1], clamped=False),
        m.ArmState(robot="agibot-like", joints=[0.1] * 7, velocity=[0.0] * 7, ee_pos=[0.4, 0.2, 0.9],
                   ee_quat=[0, 0, 0, 1], fault=""),
        m.ClutchState(engaged=False, reason="stale_pose", changed_ns=1_700_000_000_000_000_000),
        m.LiftCommand(position=0.1),
        m.LiftState(position=0.1, velocity=0.0),
        m.SimHandCommand(hand="ry-h2", target=[0.5] * 6, speed=[3.0] * 6, current_limit=[1.0] * 6, enabled=[True] * 6),
        m.SimHandState(hand="ry-h2", position=[0.4] * 6, velocity=[0.0] * 6, current=[0.065] * 6,
                       contact=[1.0] * 6, resets=0),
        m.SimWorld(scene="cups", sim_time=1.5, bodies=["cup_a"], poses=[0.5, 0.1, 0.8, 1.0, 0.0, 0.0, 0.0],
                   joints={"right_index_mcp": 0.3}, rtf=1.0, resets=0, success={"cup_lifted": False}),
        m.SimEvent(event="reset", reason="non-finite state", sim_time=2.0),
    ]
