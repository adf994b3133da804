"""The stream registry: every key template, its schema, QoS and who uses it.

This table is the code side of keyexprs.md; `tests/test_keyexprs_contract.py`
fails when the two disagree.  Keys are relative to the rig namespace, which
Zenoh's `namespace` setting prefixes on the wire.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import zenoh

from . import messages as m
from .errors import ConfigError
from .schema import Message

SIDES = ("left", "right")
# Nodes that serve no single side (router, doctor, recorder, haptics --side both) use "both".
NODE_SIDES = ("left", "right", "both")
# Devices whose side slot holds a name instead (camera/head/color, camera/head/status).
NAMED_DEVICES = ("camera",)
NAME_RE = re.compile(r"[a-z][a-z0-9_]{0,31}")


def check_name(name: str) -> str:
    """A camera (named device) name: lowercase letters, digits and '_', starting with a letter."""
    if not NAME_RE.fullmatch(name or ""):
        raise ConfigError(f"name {name!r} must be 1-32 of a-z, 0-9 and _, starting with a letter")
    return name


def side_allowed(device: str, side: str) -> bool:
    """Whether `side` may fill the side slot of a node key of `device` (status, liveliness)."""
    if device in NAMED_DEVICES:
        return NAME_RE.fullmatch(side) is not None
    return side in NODE_SIDES


@dataclass(frozen=True)
class StreamSpec:
    """One stream of the contract."""

    template: str            # e.g. "glove/{side}/joints"; {device} only for status; {name} for cameras
    schema: type[Message]
    producer: str
    consumers: str
    rate: str
    priority: zenoh.Priority
    congestion: zenoh.CongestionControl
    express: bool
    # single-producer consumers accept a takeover publisher (cdf replay --force) on this stream;
    # only for what a replay publishes, never for a stream that commands a glove or a motor
    takeover: bool = False
    # False: best effort. Over a QUIC link with mixed reliability (`?mixed_rel=1`) such samples
    # travel as datagrams, so a lost packet delays nothing behind it (docs/deploy.md section 8);
    # every other link carries both alike
    reliable: bool = True

    @property
    def parts(self) -> list[str]:
        return self.template.split("/")

    def key(self, side: str, device: str | None = None) -> str:
        """The concrete key for one side, or camera name (and device, for status); a node-wide stream has one key."""
        if not any(p in self.template for p in ("{side}", "{name}")):
            return self.template
        if "{name}" in self.template:
            return self.template.format(name=check_name(side))
        if "{device}" in self.template:
            if not side_allowed(device or "", side):
                raise ConfigError(f"{device} node side {side!r} is not allowed (sides {NODE_SIDES}; "
                                  f"{'/'.join(NAMED_DEVICES)} take a name)")
        elif side not in SIDES:
            raise ConfigError(f"side must be one of {SIDES}, got {side!r}")
        return self.template.format(side=side, device=device or "")

    def matches(self, key: str) -> bool:
        """Whether a concrete key (namespace already stripped) belongs to this stream."""
        got = key.split("/")
        want = self.parts
        if len(got) != len(want):
            return False
        for g, w in zip(got, want, strict=True):
            if w == "{side}":
                ok = side_allowed(got[0], g) if "{device}" in self.template else g in SIDES
                if not ok:
                    return False
            elif w == "{name}":
                if NAME_RE.fullmatch(g) is None:
                    return False
            elif w == "{device}":
                if not g or g.startswith("@"):
                    return False
            elif g != w:
                return False
        return True


P, CC = zenoh.Priority, zenoh.CongestionControl

GLOVE_RAW = StreamSpec("glove/{side}/raw", m.GloveRaw, "glove bridge", "recorder, monitor",
                       "decimated: 100 Hz (`cdf glove --aux-rate`), every Nth board cycle", P.DATA, CC.DROP, False)
GLOVE_JOINTS = StreamSpec("glove/{side}/joints", m.GloveJoints, "glove bridge",
                          "hand bridge, monitor, recorder", "board rate, every cycle (~450-600 Hz at 500 kbaud)",
                          P.REAL_TIME, CC.DROP, True, takeover=True, reliable=False)
GLOVE_SERVO = StreamSpec("glove/{side}/servo", m.GloveServo, "glove bridge", "monitor, recorder",
                         "decimated: 100 Hz (`cdf glove --aux-rate`), plus right after every write to the board",
                         P.DATA, CC.DROP, False)
HAPTICS_COMMAND = StreamSpec("haptics/{side}/command", m.HapticsCommand, "haptics", "glove bridge, monitor, recorder",
                             "on change + 50 Hz keepalive", P.REAL_TIME, CC.DROP, True, reliable=False)
HAPTICS_RELEASE = StreamSpec("haptics/{side}/release", m.HapticsRelease, "haptics", "monitor, recorder, operator",
                             "event", P.INTERACTIVE_HIGH, CC.BLOCK, True)
HAND_COMMAND = StreamSpec("hand/{side}/command", m.HandCommand, "hand bridge", "monitor, recorder",
                          "hand rate (>= 80 Hz)", P.DATA_HIGH, CC.DROP, False)
HAND_STATE = StreamSpec("hand/{side}/state", m.HandState, "hand bridge", "monitor, recorder",
                        "hand rate (>= 80 Hz)", P.DATA_HIGH, CC.DROP, False)
HAND_CURRENT = StreamSpec("hand/{side}/current", m.HandCurrent, "hand bridge", "haptics, monitor, recorder",
                          "hand rate (>= 80 Hz)", P.REAL_TIME, CC.DROP, True, reliable=False)
TRACKER_POSE = StreamSpec("tracker/{side}/pose", m.TrackerPose, "arm tracker", "arm controller, monitor, recorder",
                          ">= 90 Hz", P.DATA_HIGH, CC.DROP, True, takeover=True, reliable=False)
RECORDER_EVENT = StreamSpec("recorder/event", m.RecorderEvent, "recorder", "cdf record stop, monitor, operator",
                            "event (one per stopped episode)", P.INTERACTIVE_HIGH, CC.BLOCK, False)
CAMERA_COLOR = StreamSpec("camera/{name}/color", m.CameraImage, "camera bridge", "recorder, monitor",
                          "camera rate (30 Hz)", P.BACKGROUND, CC.DROP, False)
CAMERA_DEPTH = StreamSpec("camera/{name}/depth", m.CameraImage, "camera bridge (--depth)", "recorder, monitor",
                          "camera rate (30 Hz)", P.BACKGROUND, CC.DROP, False)
CAMERA_INFO = StreamSpec("camera/{name}/info", m.CameraInfo, "camera bridge (queryable)", "recorder, tools",
                         "on query", P.BACKGROUND, CC.DROP, False)
ARM_COMMAND = StreamSpec("arm/{side}/command", m.ArmCommand, "arm teleop", "arm driver, monitor, recorder",
                         "one per tracker sample (~100 Hz) + 50 Hz hold", P.REAL_TIME, CC.DROP, True)
ARM_STATE = StreamSpec("arm/{side}/state", m.ArmState, "arm driver", "arm teleop, monitor, recorder",
                       "driver rate (100 Hz emulated)", P.DATA_HIGH, CC.DROP, False)
CLUTCH_STATE = StreamSpec("teleop/{side}/clutch/state", m.ClutchState, "arm teleop", "monitor, recorder, operator",
                          "on change", P.INTERACTIVE_HIGH, CC.BLOCK, True)
LIFT_COMMAND = StreamSpec("lift/both/command", m.LiftCommand, "arm teleop (the robot file's lift side)",
                          "arm driver, recorder", "with the arm commands", P.REAL_TIME, CC.DROP, True)
LIFT_STATE = StreamSpec("lift/both/state", m.LiftState, "arm driver (lift side)", "monitor, recorder",
                        "driver rate", P.DATA_HIGH, CC.DROP, False)
SIM_HAND_COMMAND = StreamSpec("sim/{side}/hand/command", m.SimHandCommand,
                              "hand emulator (--sim); hand bridge of the simulated Shadow", "cdf sim",
                              "on every 0xAA that changes a motor + 20 Hz keepalive; Shadow: every bridge cycle", P.REAL_TIME, CC.DROP, True)
SIM_HAND_STATE = StreamSpec("sim/{side}/hand/state", m.SimHandState, "cdf sim",
                            "hand emulator (--sim); hand bridge of the simulated Shadow",
                            "250 Hz (every 2nd physics step)", P.REAL_TIME, CC.DROP, True)
SIM_WORLD = StreamSpec("sim/both/world", m.SimWorld, "cdf sim", "camera bridge (--source sim), recorder, monitor",
                       "30 Hz", P.DATA, CC.DROP, False)
SIM_EVENT = StreamSpec("sim/both/event", m.SimEvent, "cdf sim", "monitor, recorder, operator", "event",
                       P.INTERACTIVE_HIGH, CC.BLOCK, True)
NODE_STATUS = StreamSpec("{device}/{side}/status", m.NodeStatus, "every node", "doctor, monitor, launch",
                         "1 Hz", P.DATA_LOW, CC.DROP, False)

STREAMS: tuple[StreamSpec, ...] = (
    GLOVE_RAW, GLOVE_JOINTS, GLOVE_SERVO, HAPTICS_COMMAND, HAPTICS_RELEASE,
    HAND_COMMAND, HAND_STATE, HAND_CURRENT, TRACKER_POSE, RECORDER_EVENT, CAMERA_COLOR, CAMERA_DEPTH, CAMERA_INFO,
    ARM_COMMAND, ARM_STATE, CLUTCH_STATE, LIFT_COMMAND, LIFT_STATE,
    SIM_HAND_COMMAND, SIM_HAND_STATE, SIM_WORLD, SIM_EVENT, NODE_STATUS,
)

@dataclass(frozen=True)
class QuerySpec:
    """A queryable of the contract: one server answers text replies to `key?params`."""

    template: str
    server: str
    askers: str
    params: str

    def key(self, side: str) -> str:
        if "{side}" in self.template and side not in SIDES:
            raise ConfigError(f"side must be one of {SIDES}, got {side!r}")
        return self.template.format(side=side)


CLUTCH_QUERY = QuerySpec("teleop/{side}/clutch", "arm teleop (the only writer of the clutch state)",
                         "cdf clutch, operator tools", "action=engage|release|status; action=lift;height=M")
QUERIES: tuple[QuerySpec, ...] = (CLUTCH_QUERY,)

# Liveliness tokens: every node declares LIVELINESS_PREFIX/<device>/<side>.
LIVELINESS_PREFIX = "live"


def stream_for_key(key: str) -> StreamSpec | None:
    """The stream a concrete key belongs to (specific streams before status), or None."""
    for spec in STREAMS:
        if spec.matches(key):
            return spec
    return None
