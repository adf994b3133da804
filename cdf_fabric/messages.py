"""Every message that crosses the fabric, as typed schemas.

Units are SI (rad, m, N, A, s); keyexprs.md documents each field and a test
keeps that document and these classes in step.
"""

from __future__ import annotations

import math

from .errors import MessageError
from .joints import GLOVE_JOINTS, HAND_JOINT_COUNTS, HAND_TYPES, LRA_CHANNELS, SERVOS
from .schema import Message, message, wire

TWO_PI = 2 * math.pi
HEALTH_STATES = ("starting", "ok", "degraded", "error", "stopping")
# Table I levels, one per finger: 0 nothing, 1 LRA waveform 1, 2 LRA waveform 2, 3 cable force.
HAPTIC_LEVELS = ("none", "wave1", "wave2", "force")
# Force-feedback servo modes: 0 off (torque off, cable relaxed), 1 follow
# (transparent cable following), 2 lock (hold cable length at contact, add tension).
FF_MODES = ("off", "follow", "lock")
RELEASE_REASONS = ("manual", "force_cap", "force_rate", "stale_hand", "glove_degraded", "shutdown", "stale_command")


@message("glove.raw", 1)
class GloveRaw(Message):
    """The 21 position words of the glove board, exactly as read (0x0001)."""

    words: list[int] = wire("int[]", "count", "board words: 5 servo + 16 potentiometer, board order",
                            length=21, lo=0, hi=65535)


@message("glove.joints", 1)
class GloveJoints(Message):
    """20 operator finger joint angles from the kinematic model."""

    angles: list[float] = wire("float[]", "rad", "joint angles in GLOVE_JOINTS order", length=len(GLOVE_JOINTS),
                               lo=-math.pi, hi=math.pi)
    calib_hash: str = wire("str", "", "content hash of the calibration in use ('' = uncalibrated)")


@message("glove.servo", 1)
class GloveServo(Message):
    """The five force-feedback servos: measured angle, commanded target, mode."""

    position: list[float] = wire("float[]", "rad", "servo angle relative to its zero", length=len(SERVOS),
                                 lo=-TWO_PI * 8, hi=TWO_PI * 8)
    target: list[float] = wire("float[]", "rad", "commanded servo angle relative to its zero",
                               length=len(SERVOS), lo=-TWO_PI * 8, hi=TWO_PI * 8)
    mode: list[int] = wire("int[]", "", "0 off, 1 follow, 2 lock (FF_MODES)", length=len(SERVOS),
                           lo=0, hi=len(FF_MODES) - 1)
    torque: list[int] = wire("int[]", "pwm", "PWM torque word written (0 = torque off)", length=len(SERVOS),
                             lo=0, hi=1000)


@message("haptics.command", 1)
class HapticsCommand(Message):
    """What the glove should do per finger: LRA pattern and cable feedback."""

    level: list[int] = wire("int[]", "", "Table I level per finger: 0 none, 1 wave1, 2 wave2, 3 force",
                            length=len(SERVOS), lo=0, hi=len(HAPTIC_LEVELS) - 1)
    lra_mode: list[int] = wire("int[]", "", "LRA driver mode byte per channel (0xFF = off)",
                               length=len(LRA_CHANNELS), lo=0, hi=255)
    lra_gain: list[int] = wire("int[]", "", "LRA driver gain byte per channel", length=len(LRA_CHANNELS),
                               lo=0, hi=255)
    ff_mode: list[int] = wire("int[]", "", "servo mode per finger: 0 off, 1 follow, 2 lock",
                              length=len(SERVOS), lo=0, hi=len(FF_MODES) - 1)
    ff_tension: list[float] = wire("float[]", "N", "extra cable tension requested in lock mode",
                                   length=len(SERVOS), lo=0.0, hi=20.0)
    force: list[float] = wire("float[]", "N", "estimated fingertip force behind this command",
                              length=len(SERVOS), lo=0.0, hi=100.0)
    released: bool = wire("bool", "", "true while a safety release holds (LRAs off, torque off)")
    reason: str = wire("str", "", "release reason, '' when not released", choices=("", *RELEASE_REASONS))


@message("haptics.release", 1)
class HapticsRelease(Message):
    """A safety release event (published once per release, and logged)."""

    reason: str = wire("str", "", "why the release happened", choices=RELEASE_REASONS)
    detail: str = wire("str", "", "human-readable detail (finger, value, threshold)")


def _check_hand_count(n: int, hand: str) -> None:
    if n not in HAND_JOINT_COUNTS[hand]:
        raise MessageError("length", f"{hand} has {HAND_JOINT_COUNTS[hand]} joints, message has {n}")


@message("hand.command", 1)
class HandCommand(Message):
    """Joint targets the hand bridge sent (the recorded action)."""

    hand: str = wire("str", "", "hand type", choices=HAND_TYPES)
    target: list[float] = wire("float[]", "rad", "joint targets in the hand's joint order",
                               length=(6, 15, 16, 24), lo=-math.pi, hi=math.pi)
    motor: list[int] = wire("int[]", "count", "motor position words sent (0..4095); empty for shadow-sim",
                            length=(0, 6, 15, 16), lo=0, hi=4095)

    def check(self) -> None:
        _check_hand_count(len(self.target), self.hand)
        if self.motor and len(self.motor) != len(self.target):
            raise MessageError("length", f"motor has {len(self.motor)} items, target has {len(self.target)}")


@message("hand.state", 1)
class HandState(Message):
    """Measured hand joints, velocities, per-motor status codes and fingertip pressure."""

    hand: str = wire("str", "", "hand type", choices=HAND_TYPES)
    position: list[float] = wire("float[]", "rad", "measured joint positions", length=(6, 15, 16, 24),
                                 lo=-math.pi, hi=math.pi)
    velocity: list[float] = wire("float[]", "rad/s", "measured joint velocities", same_length_as="position",
                                 lo=-100.0, hi=100.0)
    status: list[int] = wire("int[]", "", "Ruiyan status code per motor (0 ok, 250 no reply)",
                             same_length_as="position", lo=0, hi=255)
    pressure: list[int] = wire("int[]", "count", "fingertip pressure ADC per motor (0..4095)",
                               same_length_as="position", lo=0, hi=4095)

    def check(self) -> None:
        _check_hand_count(len(self.position), self.hand)


@message("hand.current", 1)
class HandCurrent(Message):
    """Per-motor current and the fingertip force estimated from it."""

    hand: str = wire("str", "", "hand type", choices=HAND_TYPES)
    current: list[float] = wire("float[]", "A", "signed motor current", length=(6, 15, 16, 24), lo=-20.0, hi=20.0)
    force: list[float] = wire("float[]", "N", "estimated contact force (default 1 N = 65 mA)",
                              same_length_as="current", lo=-500.0, hi=500.0)

    def check(self) -> None:
        _check_hand_count(len(self.current), self.hand)


@message("tracker.pose", 1)
class TrackerPose(Message):
    """A wrist pose from a VIVE tracker, in the frame it names."""

    position: list[float] = wire("float[]", "m", "position x, y, z", length=3, lo=-100.0, hi=100.0)
    quat: list[float] = wire("float[]", "", "unit quaternion x, y, z, w", length=4, lo=-1.0, hi=1.0)
    lin_vel: list[float] = wire("float[]", "m/s", "linear velocity", length=3, lo=-50.0, hi=50.0)
    ang_vel: list[float] = wire("float[]", "rad/s", "angular velocity", length=3, lo=-100.0, hi=100.0)
    frame: str = wire("str", "", "frame the pose is expressed in (e.g. tracker_world, robot_base)")
    valid: bool = wire("bool", "", "false while tracking is lost (the last good pose is repeated)")
    serial: str = wire("str", "", "tracker serial number")

    def check(self) -> None:
        norm = math.sqrt(sum(q * q for q in self.quat))
        if abs(norm - 1.0) > 1e-3:
            raise MessageError("range", f"quat norm is {norm:.6f}, expected 1 within 1e-3")


@message("node.status", 1)
class NodeStatus(Message):
    """Health and counters of one node, published at 1 Hz."""

    node: str = wire("str", "", "node name, <device>/<side>")
    health: str = wire("str", "", "node health", choices=HEALTH_STATES)
    counters: dict[str, int] = wire("map[str,int]", "", "monotonic counters (drops per reason, CRC errors, ...)",
                                    lo=0)
    stats: dict[str, float] = wire("map[str,float]", "", "gauges (loop rate Hz, jitter us, ...)")
    config_hash: str = wire("str", "", "hash of the node's effective configuration / calibration")
    uptime_s: float = wire("float", "s", "time since the node started", lo=0.0)


# ---- arms (arm teleop node <-> arm driver), clutch, lift ------------------
CLUTCH_REASONS = ("start", "operator", "stale_pose", "invalid_pose", "uncalibrated", "no_arm_state",
                  "shutdown", "arm_fault")
ARM_LENGTHS = tuple(range(1, 17))


def _same_length(msg: Message, a: str, b: str) -> None:
    if len(getattr(msg, a)) != len(getattr(msg, b)):
        raise MessageError("length", f"{b} has {len(getattr(msg, b))} values, {a} has {len(getattr(msg, a))}")


@message("arm.command", 1)
class ArmCommand(Message):
    """Joint targets for one arm, in the robot file's joint order, from the arm teleop node."""

    robot: str = wire("str", "", "robot file name the joint order comes from")
    joints: list[float] = wire("float[]", "rad", "joint targets", length=ARM_LENGTHS, lo=-TWO_PI, hi=TWO_PI)
    velocity: list[float] = wire("float[]", "rad/s", "joint velocity of this step", length=ARM_LENGTHS,
                                 lo=-50.0, hi=50.0)
    engaged: bool = wire("bool", "", "clutch engaged (false: the arm holds these targets)")
    target_pos: list[float] = wire("float[]", "m", "end-effector target position, robot_base", length=3,
                                   lo=-10.0, hi=10.0)
    target_quat: list[float] = wire("float[]", "", "end-effector target orientation x, y, z, w", length=4,
                                    lo=-1.0, hi=1.0)
    clamped: bool = wire("bool", "", "the target was clamped into the workspace box")

    def check(self) -> None:
        _same_length(self, "joints", "velocity")


@message("arm.state", 1)
class ArmState(Message):
    """Measured state of one arm, from whatever drives it (arm driver or emulator)."""

    robot: str = wire("str", "", "robot file name the joint order comes from")
    joints: list[float] = wire("float[]", "rad", "measured joint angles", length=ARM_LENGTHS, lo=-TWO_PI, hi=TWO_PI)
    velocity: list[float] = wire("float[]", "rad/s", "measured joint velocities", length=ARM_LENGTHS,
                                 lo=-50.0, hi=50.0)
    ee_pos: list[float] = wire("float[]", "m", "end-effector position, robot_base", length=3, lo=-10.0, hi=10.0)
    ee_quat: list[float] = wire("float[]", "", "end-effector orientation x, y, z, w", length=4, lo=-1.0, hi=1.0)
    fault: str = wire("str", "", "driver fault ('' = none); a fault releases the clutch")

    def check(self) -> None:
        _same_length(self, "joints", "velocity")


@message("teleop.clutch", 1)
class ClutchState(Message):
    """The clutch of one arm (one writer: the arm teleop node of that side)."""

    engaged: bool = wire("bool", "", "true while wrist motion drives the arm")
    reason: str = wire("str", "", "why the clutch is in this state", choices=CLUTCH_REASONS)
    changed_ns: int = wire("int", "ns", "wall-clock time of the last change", lo=0)


@message("lift.command", 1)
class LiftCommand(Message):
    """Vertical lift target (one joint shared by both arms, commanded by one node)."""

    position: float = wire("float", "m", "lift target", lo=-2.0, hi=2.0)


@message("lift.state", 1)
class LiftState(Message):
    """Measured vertical lift position."""

    position: float = wire("float", "m", "measured lift position", lo=-2.0, hi=2.0)
    velocity: float = wire("float", "m/s", "measured lift velocity", lo=-5.0, hi=5.0)
