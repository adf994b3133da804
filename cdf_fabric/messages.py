"""Every message that crosses the fabric, as typed msgspec schemas.

Version 2 of every schema added the producer id (`pid`) to the header.
Units are SI (rad, m, N, A, s); keyexprs.md is generated from these classes
(`python -m cdf_fabric.contract`) and a test checks the document against
their behaviour.  Declare a new message as
`class X(Message, kw_only=True, tag=VERSION)` with a `SCHEMA` name and fields
`name: Annotated[<bounded type>, wire(doc, unit)]` (see cdf_fabric.schema).
"""

import math
from typing import Annotated, ClassVar

from .errors import MessageError
from .hands import hand_spec, hand_types
from .joints import GLOVE_JOINTS, LRA_CHANNELS, SERVOS
from .schema import (
    FLOAT_MAX,
    INT64_MAX,
    MAX_PAYLOAD,
    Array,
    Bool,
    Bytes,
    Choice,
    Float,
    Int,
    Map,
    Message,
    Str,
    wire,
)

TWO_PI = 2 * math.pi
HEALTH_STATES = ("starting", "ok", "degraded", "error", "stopping")
# Table I levels, one per finger: 0 nothing, 1 LRA waveform 1, 2 LRA waveform 2, 3 cable force.
HAPTIC_LEVELS = ("none", "wave1", "wave2", "force")
# Force-feedback servo modes: 0 off (torque off, cable relaxed), 1 follow
# (transparent cable following), 2 lock (hold cable length at contact, add tension).
FF_MODES = ("off", "follow", "lock")
RELEASE_REASONS = ("manual", "force_cap", "force_rate", "stale_hand", "glove_degraded", "shutdown", "stale_command")

# Hand types and array lengths come from the hand registry as it stands at import (cdf_fabric.hands).
HAND_TYPES = hand_types()
HAND_LENGTHS = tuple(sorted({n for h in HAND_TYPES for n in hand_spec(h).joint_counts}))
MOTOR_LENGTHS = (0, *sorted({n for h in HAND_TYPES if hand_spec(h).motor_ids for n in hand_spec(h).joint_counts}))
Angle = Float(-math.pi, math.pi)
ServoAngle = Float(-TWO_PI * 8, TWO_PI * 8)
Byte = Int(0, 255)


class GloveRaw(Message, kw_only=True, tag=2):
    """The 21 position words of the glove board, exactly as read (0x0001)."""

    SCHEMA: ClassVar[str] = "glove.raw"
    words: Annotated[Array(Int(0, 65535), 21),
                     wire("board words: 5 servo + 16 potentiometer, board order", "count")]


REPLAY_DOC = "true when published by `cdf replay` from a recording, not measured now"


class GloveJoints(Message, kw_only=True, tag=2):
    """20 operator finger joint angles from the kinematic model."""

    SCHEMA: ClassVar[str] = "glove.joints"
    angles: Annotated[Array(Angle, len(GLOVE_JOINTS)), wire("joint angles in GLOVE_JOINTS order", "rad")]
    calib_hash: Annotated[Str, wire("content hash of the calibration in use ('' = uncalibrated)")]
    replay: Annotated[Bool, wire(REPLAY_DOC)] = False


class GloveServo(Message, kw_only=True, tag=2):
    """The five force-feedback servos: measured angle, commanded target, mode."""

    SCHEMA: ClassVar[str] = "glove.servo"
    position: Annotated[Array(ServoAngle, len(SERVOS)), wire("servo angle relative to its zero", "rad")]
    target: Annotated[Array(ServoAngle, len(SERVOS)), wire("commanded servo angle relative to its zero", "rad")]
    mode: Annotated[Array(Int(0, len(FF_MODES) - 1), len(SERVOS)), wire("0 off, 1 follow, 2 lock (FF_MODES)")]
    torque: Annotated[Array(Int(0, 1000), len(SERVOS)), wire("PWM torque word written (0 = torque off)", "pwm")]


class HapticsCommand(Message, kw_only=True, tag=2):
    """What the glove should do per finger: LRA pattern and cable feedback."""

    SCHEMA: ClassVar[str] = "haptics.command"
    level: Annotated[Array(Int(0, len(HAPTIC_LEVELS) - 1), len(SERVOS)),
                     wire("Table I level per finger: 0 none, 1 wave1, 2 wave2, 3 force")]
    lra_mode: Annotated[Array(Byte, len(LRA_CHANNELS)), wire("LRA driver mode byte per channel (0xFF = off)")]
    lra_gain: Annotated[Array(Byte, len(LRA_CHANNELS)), wire("LRA driver gain byte per channel")]
    ff_mode: Annotated[Array(Int(0, len(FF_MODES) - 1), len(SERVOS)),
                       wire("servo mode per finger: 0 off, 1 follow, 2 lock")]
    ff_tension: Annotated[Array(Float(0.0, 20.0), len(SERVOS)), wire("extra cable tension requested in lock mode", "N")]
    force: Annotated[Array(Float(0.0, 100.0), len(SERVOS)),
                     wire("estimated fingertip force behind this command", "N")]
    released: Annotated[Bool, wire("true while a safety release holds (LRAs off, torque off)")]
    reason: Annotated[Choice("", *RELEASE_REASONS), wire("release reason, '' when not released")]


class HapticsRelease(Message, kw_only=True, tag=2):
    """A safety release event (published once per release, and logged)."""

    SCHEMA: ClassVar[str] = "haptics.release"
    reason: Annotated[Choice(*RELEASE_REASONS), wire("why the release happened")]
    detail: Annotated[Str, wire("human-readable detail (finger, value, threshold)")]


def _check_hand_count(n: int, hand: str) -> None:
    counts = hand_spec(hand).joint_counts
    if n not in counts:
        raise MessageError("length", f"{hand} has {counts} joints, message has {n}")


class HandCommand(Message, kw_only=True, tag=2):
    """Joint targets the hand bridge sent (the recorded action)."""

    SCHEMA: ClassVar[str] = "hand.command"
    hand: Annotated[Choice(*HAND_TYPES), wire("hand type")]
    target: Annotated[Array(Angle, HAND_LENGTHS), wire("joint targets in the hand's joint order", "rad")]
    motor: Annotated[Array(Int(0, 4095), MOTOR_LENGTHS),
                     wire("motor position words sent (0..4095); empty for hands without a bus (shadow, shadow-sim)", "count")]
    holding: Annotated[Bool, wire("true while the bridge holds (glove data stale): the target derives from no "
                                  "glove sample and src_ns is the time the command was made, not a latency "
                                  "source")] = False

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_hand_count(len(self.target), self.hand)
        if len(self.motor) and len(self.motor) != len(self.target):
            raise MessageError("length", f"motor has {len(self.motor)} items, target has {len(self.target)}")


class HandState(Message, kw_only=True, tag=3):
    """Measured hand joints, velocities, per-motor status codes and fingertip pressure.

    v3 adds `simulated`: the state is not a measurement (shadow-sim echoes its
    target until a simulated hand exists); recorders mark such streams.
    """

    SCHEMA: ClassVar[str] = "hand.state"
    hand: Annotated[Choice(*HAND_TYPES), wire("hand type")]
    position: Annotated[Array(Angle, HAND_LENGTHS), wire("measured joint positions", "rad")]
    velocity: Annotated[Array(Float(-100.0, 100.0), same_length_as="position"),
                        wire("measured joint velocities", "rad/s")]
    status: Annotated[Array(Byte, same_length_as="position"),
                      wire("Ruiyan status code per motor (0 ok, 250 no reply)")]
    pressure: Annotated[Array(Int(0, 4095), same_length_as="position"),
                        wire("fingertip pressure ADC per motor (0..4095)", "count")]
    simulated: Annotated[Bool, wire("true when position is not measured (shadow-sim: its own target)")] = False

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_hand_count(len(self.position), self.hand)


class HandCurrent(Message, kw_only=True, tag=2):
    """Per-motor current and the fingertip force estimated from it.

    A motor that missed its reply this cycle carries its last reading for at most 100 ms (then 0);
    hand/{side}/state marks it NO_REPLY (250) either way."""

    SCHEMA: ClassVar[str] = "hand.current"
    hand: Annotated[Choice(*HAND_TYPES), wire("hand type")]
    current: Annotated[Array(Float(-20.0, 20.0), HAND_LENGTHS), wire("signed motor current", "A")]
    force: Annotated[Array(Float(-500.0, 500.0), same_length_as="current"),
                     wire("estimated contact force (default 1 N = 65 mA)", "N")]

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_hand_count(len(self.current), self.hand)


class TrackerPose(Message, kw_only=True, tag=2):
    """A wrist pose from a VIVE tracker, in the frame it names."""

    SCHEMA: ClassVar[str] = "tracker.pose"
    position: Annotated[Array(Float(-100.0, 100.0), 3), wire("position x, y, z", "m")]
    quat: Annotated[Array(Float(-1.0, 1.0), 4), wire("unit quaternion x, y, z, w")]
    lin_vel: Annotated[Array(Float(-50.0, 50.0), 3), wire("linear velocity", "m/s")]
    ang_vel: Annotated[Array(Float(-100.0, 100.0), 3), wire("angular velocity", "rad/s")]
    frame: Annotated[Str, wire("frame the pose is expressed in (e.g. tracker_world, robot_base)")]
    valid: Annotated[Bool, wire("false while tracking is lost (the last good pose is repeated)")]
    serial: Annotated[Str, wire("tracker serial number")]
    replay: Annotated[Bool, wire(REPLAY_DOC)] = False

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_unit_quat(self.quat, "quat")


def _check_unit_quat(quat: list[float], name: str) -> None:
    norm = math.sqrt(sum(q * q for q in quat))
    if abs(norm - 1.0) > 1e-3:
        raise MessageError("range", f"{name} norm is {norm:.6f}, expected 1 within 1e-3")


class NodeStatus(Message, kw_only=True, tag=2):
    """Health and counters of one node, published at 1 Hz."""

    SCHEMA: ClassVar[str] = "node.status"
    node: Annotated[Str, wire("node name, <device>/<side>")]
    health: Annotated[Choice(*HEALTH_STATES), wire("node health")]
    counters: Annotated[Map(Int(0)), wire("monotonic counters (drops per reason, CRC errors, ...)")]
    stats: Annotated[Map(Float()), wire("gauges (loop rate Hz, jitter us, ...)")]
    config_hash: Annotated[Str, wire("hash of the node's effective configuration / calibration")]
    uptime_s: Annotated[Float(0.0, FLOAT_MAX), wire("time since the node started", "s")]


# Cameras ---------------------------------------------------------------------------------
IMAGE_ENCODINGS = ("jpeg", "png16")          # color: baseline JPEG 4:2:0; depth: 16-bit grayscale PNG
MAX_IMAGE_BYTES = 4 * 1024 * 1024            # one encoded image (a 1280x720 depth PNG is about 1 MB)
MAX_IMAGE_SIDE = 4096
_MAGIC = {"jpeg": b"\xff\xd8", "png16": b"\x89PNG\r\n\x1a\n"}


class CameraImage(Message, kw_only=True, tag=1):
    """One encoded camera frame (color or depth); `src_ns` is the host capture time."""

    SCHEMA: ClassVar[str] = "camera.image"
    MAX_PAYLOAD_BYTES: ClassVar[int] = MAX_IMAGE_BYTES + MAX_PAYLOAD
    frame_index: Annotated[Int(0), wire("the camera's frame counter (gaps = frames lost before the host)")]
    device_ns: Annotated[Int(0, INT64_MAX), wire("device timestamp (0 when the device has none)", "ns")]
    width: Annotated[Int(1, MAX_IMAGE_SIDE), wire("image width", "px")]
    height: Annotated[Int(1, MAX_IMAGE_SIDE), wire("image height", "px")]
    encoding: Annotated[Choice(*IMAGE_ENCODINGS), wire("jpeg (color, RGB) or png16 (depth, device units)")]
    data: Annotated[Bytes(MAX_IMAGE_BYTES), wire("the encoded image")]

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.data.startswith(_MAGIC[self.encoding]):
            raise MessageError("bad_image", f"data is not {self.encoding}")


class CameraInfo(Message, kw_only=True, tag=1):
    """What a camera is and how to read its images (served by the camera/{name}/info queryable)."""

    SCHEMA: ClassVar[str] = "camera.info"
    name: Annotated[Str, wire("camera name, as in the keys")]
    source: Annotated[Choice("realsense", "uvc", "emulated", "sim"), wire("the bridge's source")]
    model: Annotated[Str, wire("device model (e.g. Intel RealSense D455)")]
    serial: Annotated[Str, wire("device serial number (uvc: the device path)")]
    width: Annotated[Int(1, MAX_IMAGE_SIDE), wire("image width", "px")]
    height: Annotated[Int(1, MAX_IMAGE_SIDE), wire("image height", "px")]
    fps: Annotated[Float(0.0, 1000.0), wire("frame rate", "Hz")]
    fx: Annotated[Float(0.0, 1e6), wire("focal length x of the color image (0 = unknown)", "px")]
    fy: Annotated[Float(0.0, 1e6), wire("focal length y", "px")]
    cx: Annotated[Float(-1e6, 1e6), wire("principal point x", "px")]
    cy: Annotated[Float(-1e6, 1e6), wire("principal point y", "px")]
    distortion: Annotated[Str, wire("distortion model of coeffs (brown_conrady, none, ...)")]
    coeffs: Annotated[Array(Float(-1e6, 1e6), (0, 4, 5, 8, 12, 14)), wire("distortion coefficients")]
    depth: Annotated[Bool, wire("true when camera/{name}/depth is published (aligned to color)")]
    depth_scale: Annotated[Float(0.0, 1.0), wire("metres per depth unit (0 without depth)", "m")]
    jpeg_quality: Annotated[Int(1, 100), wire("JPEG quality of camera/{name}/color")]


RECORDER_EVENTS = ("saved", "failed", "spilled", "lost")


class RecorderEvent(Message, kw_only=True, tag=1):
    """What became of a stopped episode: written, failed (frames kept), spilled to a file, or lost."""

    SCHEMA: ClassVar[str] = "recorder.event"
    event: Annotated[Choice(*RECORDER_EVENTS), wire("saved, failed (frames kept, retried), spilled, lost")]
    episode: Annotated[Int(-1), wire("index of the saved episode in the dataset (-1 if not saved)")]
    frames: Annotated[Int(0), wire("frames of the episode")]
    partial: Annotated[Bool, wire("the episode ended early (Ctrl-C, a full disk)")]
    late_slots: Annotated[Int(0), wire("slots sampled more than one period late")]
    reason: Annotated[Str, wire("why a write failed, or why the episode ended early ('' if neither)")]
    path: Annotated[Str, wire("file holding the frames of a spilled episode ('' otherwise)")]
# ---- arms (arm teleop node <-> arm driver), clutch, lift ------------------
CLUTCH_REASONS = ("start", "operator", "stale_pose", "invalid_pose", "uncalibrated", "no_arm_state",
                  "shutdown", "arm_fault")
CLUTCH_ASKED = ("start", "operator", "shutdown")    # a release nobody has to explain; the others: the arm let go
ARM_JOINTS_MAX = 16
JointAngle = Float(-TWO_PI, TWO_PI)


def _same_length(msg: Message, a: str, b: str) -> None:
    if len(getattr(msg, a)) != len(getattr(msg, b)):
        raise MessageError("length", f"{b} has {len(getattr(msg, b))} values, {a} has {len(getattr(msg, a))}")


class ArmCommand(Message, kw_only=True, tag=1):
    """Joint targets for one arm, in the robot file's joint order, from the arm teleop node."""

    SCHEMA: ClassVar[str] = "arm.command"
    robot: Annotated[Str, wire("robot file name the joint order comes from")]
    joints: Annotated[Array(JointAngle, tuple(range(1, ARM_JOINTS_MAX + 1))), wire("joint targets", "rad")]
    velocity: Annotated[Array(Float(-50.0, 50.0), tuple(range(1, ARM_JOINTS_MAX + 1))),
                        wire("joint velocity of this step", "rad/s")]
    engaged: Annotated[Bool, wire("clutch engaged (false: the arm holds these targets)")]
    target_pos: Annotated[Array(Float(-10.0, 10.0), 3), wire("end-effector target position, robot_base", "m")]
    target_quat: Annotated[Array(Float(-1.0, 1.0), 4), wire("end-effector target orientation x, y, z, w")]
    clamped: Annotated[Bool, wire("the target was clamped into the workspace box")]

    def __post_init__(self) -> None:
        super().__post_init__()
        _same_length(self, "joints", "velocity")
        _check_unit_quat(self.target_quat, "target_quat")


class ArmState(Message, kw_only=True, tag=1):
    """Measured state of one arm, from whatever drives it (arm driver or emulator)."""

    SCHEMA: ClassVar[str] = "arm.state"
    robot: Annotated[Str, wire("robot file name the joint order comes from")]
    joints: Annotated[Array(JointAngle, tuple(range(1, ARM_JOINTS_MAX + 1))), wire("measured joint angles", "rad")]
    velocity: Annotated[Array(Float(-50.0, 50.0), tuple(range(1, ARM_JOINTS_MAX + 1))),
                        wire("measured joint velocities", "rad/s")]
    ee_pos: Annotated[Array(Float(-10.0, 10.0), 3), wire("end-effector position, robot_base", "m")]
    ee_quat: Annotated[Array(Float(-1.0, 1.0), 4), wire("end-effector orientation x, y, z, w")]
    fault: Annotated[Str, wire("driver fault ('' = none); a fault releases the clutch")]

    def __post_init__(self) -> None:
        super().__post_init__()
        _same_length(self, "joints", "velocity")
        _check_unit_quat(self.ee_quat, "ee_quat")


class ClutchState(Message, kw_only=True, tag=1):
    """The clutch of one arm (one writer: the arm teleop node of that side)."""

    SCHEMA: ClassVar[str] = "teleop.clutch"
    engaged: Annotated[Bool, wire("true while wrist motion drives the arm")]
    reason: Annotated[Choice(*CLUTCH_REASONS), wire("why the clutch is in this state")]
    changed_ns: Annotated[Int(0), wire("wall-clock time of the last change", "ns")]


class LiftCommand(Message, kw_only=True, tag=1):
    """Vertical lift target (one joint shared by both arms, commanded by one node)."""

    SCHEMA: ClassVar[str] = "lift.command"
    position: Annotated[Float(-2.0, 2.0), wire("lift target", "m")]


class LiftState(Message, kw_only=True, tag=1):
    """Measured vertical lift position."""

    SCHEMA: ClassVar[str] = "lift.state"
    position: Annotated[Float(-2.0, 2.0), wire("measured lift position", "m")]
    velocity: Annotated[Float(-5.0, 5.0), wire("measured lift velocity", "m/s")]


# ---- simulated workcell (cdf sim <-> emulators in --sim mode, renderers) ----
SIM_SCENES = ("cups", "film-roll", "shadow-gestures", "empty")
# the emulated (Ruiyan bus) hands the world simulates, and their motor counts, from the hand registry
SIM_HANDS = (*hand_types(bus="ruiyan"), *hand_types(bus="sim"))   # hands that can stand in a simulated world
SIM_MOTORS = tuple(sorted({n for h in SIM_HANDS for n in hand_spec(h).joint_counts}))
Stroke = Float(0.0, 1.0)


class SimHandCommand(Message, kw_only=True, tag=1):
    """What an emulated hand's motors were told (its latest 0xAA per motor), for the world's actuators."""

    SCHEMA: ClassVar[str] = "sim.hand.command"
    hand: Annotated[Choice(*SIM_HANDS), wire("hand type")]
    target: Annotated[Array(Stroke, SIM_MOTORS),
                      wire("motor target, fraction of the full stroke (0 open); Shadow: per joint, fraction of its "
                           "range (0 = lower limit)")]
    speed: Annotated[Array(Float(0.0, 100.0), same_length_as="target"),
                     wire("commanded motor speed, full strokes per second", "1/s")]
    current_limit: Annotated[Array(Float(0.0, 20.0), same_length_as="target"),
                             wire("commanded current limit per motor", "A")]
    enabled: Annotated[Array(Bool, same_length_as="target"),
                       wire("false: the motor is faulted or never commanded (holds still: no torque; a Shadow "
                            "joint's servo holds its position)")]


class SimHandState(Message, kw_only=True, tag=1):
    """The simulated hand's motors as the world measures them (what the emulator answers on its bus)."""

    SCHEMA: ClassVar[str] = "sim.hand.state"
    hand: Annotated[Choice(*SIM_HANDS), wire("hand type")]
    position: Annotated[Array(Stroke, SIM_MOTORS),
                        wire("motor position, fraction of the full stroke (0 open); Shadow: per joint, fraction of "
                             "its range")]
    velocity: Annotated[Array(Float(-100.0, 100.0), same_length_as="position"),
                        wire("motor velocity, full strokes per second", "1/s")]
    current: Annotated[Array(Float(-20.0, 20.0), same_length_as="position"),
                       wire("motor current from the actuator torque (docs/sim.md: N-per-mA map)", "A")]
    contact: Annotated[Array(Float(0.0, 500.0), same_length_as="position"),
                       wire("normal contact force on the links this motor drives", "N")]
    resets: Annotated[Int(0), wire("world resets since start (a reset reopens every hand)")]


class SimWorld(Message, kw_only=True, tag=1):
    """The world's state: enough to render any camera of it again (the recorder stores it)."""

    SCHEMA: ClassVar[str] = "sim.world"
    scene: Annotated[Choice(*SIM_SCENES), wire("scene name")]
    sim_time: Annotated[Float(0.0, FLOAT_MAX), wire("simulated time since the last reset", "s")]
    bodies: Annotated[Array(Str), wire("free bodies, in the order of poses")]
    poses: Annotated[Array(Float(-100.0, 100.0)),
                     wire("7 values per body: x, y, z (m), qw, qx, qy, qz, world frame")]
    joints: Annotated[Map(Float(-100.0, 100.0)),
                      wire("hinge joint -> angle (rad), slide joint (the robot's lift) -> position (m)")]
    rtf: Annotated[Float(0.0, 1000.0), wire("real-time factor over the last second (sim s per wall s)")]
    resets: Annotated[Int(0), wire("world resets since start")]
    success: Annotated[Map(Bool), wire("task detector -> achieved now (e.g. cup_stacked, cup_lifted)")]
    robot: Annotated[Str, wire("the robot whose arms the hands ride (cdf sim --arms); empty: tracker-driven mounts")] = ""

    def __post_init__(self) -> None:
        super().__post_init__()
        if len(self.poses) != 7 * len(self.bodies):
            raise MessageError("length", f"poses has {len(self.poses)} values, 7 x {len(self.bodies)} bodies expected")

    def pose(self, body: str) -> list[float]:
        """The 7-value pose of one body (KeyError if the world has no such free body)."""
        if body not in self.bodies:
            raise KeyError(body)
        i = 7 * self.bodies.index(body)
        return self.poses[i:i + 7]


SIM_EVENTS = ("reset", "start")


class SimEvent(Message, kw_only=True, tag=1):
    """A world event: a start or a reset after an unstable state (logged as well)."""

    SCHEMA: ClassVar[str] = "sim.event"
    event: Annotated[Choice(*SIM_EVENTS), wire("start or reset")]
    reason: Annotated[Str, wire("why (non-finite state, speed above the limit, operator request)")]
    sim_time: Annotated[Float(0.0, FLOAT_MAX), wire("simulated time at the event", "s")]
