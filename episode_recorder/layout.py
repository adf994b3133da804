"""Which stream fills which slice of which dataset feature (the recorded layout).

Names are `<side>.<source>.<joint or field>`, so a reader (or `cdf replay`)
can find every slice from meta/info.json alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cdf_fabric.hands import hand_joint_names
from cdf_fabric.joints import FINGERS, GLOVE_JOINTS
from cdf_fabric.streams import SIDES

from .lerobot_writer import Feature

POSE_FIELDS = ("x", "y", "z", "qx", "qy", "qz", "qw")
AGE_STREAMS = tuple(f"{kind}/{side}/{stream}" for side in SIDES for kind, stream in (
    ("glove", "joints"), ("tracker", "pose"), ("hand", "state"), ("hand", "command"), ("hand", "current"),
    ("haptics", "command")))


# Filled by the recorder's clock, not by a stream: the real time each frame was sampled (seconds
# since the episode's first slot; `timestamp` is the slot, on the fps grid) and 1 when that was
# more than one period after the slot (a late slot, recorded with the newest values).
# One feature of two names: LeRobot's loader reads a one-name feature as a scalar column, which the
# writer's fixed-size list columns are not (it refuses to load the dataset).
TIMING_FEATURES = (("observation.timing", ("sample_time_s", "late")),)


@dataclass(frozen=True)
class Slice:
    feature: str
    key: str            # stream key the values come from
    names: tuple[str, ...]
    extract: str        # how to read the message: glove | pose | hand_position | hand_target | force | haptics | valid
    #                     | arm_joints | lift


def arm_slices(arm_joints: int) -> list[Slice]:
    """Both arms' joints (state and action) and the one lift, the paper's 14 + 1 layout for 7-joint arms.

    Joint i is the robot file's i-th joint of that arm (its `[arms.SIDE] joints` order, as on the wire).
    """
    names = tuple(f"j{i}" for i in range(arm_joints))
    slices = [Slice(feature, key.format(side=side), tuple(f"{side}.arm.{n}" for n in names), "arm_joints")
              for feature, key in (("observation.state", "arm/{side}/state"), ("action", "arm/{side}/command"))
              for side in SIDES]
    slices += [Slice("observation.state", "lift/both/state", ("both.lift.position",), "lift"),
               Slice("action", "lift/both/command", ("both.lift.position",), "lift")]
    return slices


def layout(hand: str, hand_joints: int, arm_joints: int = 0) -> list[Slice]:
    hj = hand_joint_names(hand, hand_joints)
    haptic_fields = tuple(f"{what}.{f}" for what in ("level", "ff_mode", "ff_tension") for f in FINGERS)
    # (feature, stream, name prefix, field names, extractor), each for both sides in turn
    table = (
        ("observation.state", "glove/{side}/joints", "glove", GLOVE_JOINTS, "glove"),
        ("observation.state", "tracker/{side}/pose", "wrist", POSE_FIELDS, "pose"),
        ("observation.state", "hand/{side}/state", "hand", hj, "hand_position"),
        ("action", "hand/{side}/command", "hand", hj, "hand_target"),
        ("action", "tracker/{side}/pose", "wrist_target", POSE_FIELDS, "pose"),
        ("observation.force", "hand/{side}/current", "force", hj, "force"),
        ("observation.haptics", "haptics/{side}/command", "haptics", haptic_fields, "haptics"),
        ("observation.valid", "tracker/{side}/pose", "tracker", ("valid",), "valid"),
    )
    slices = [Slice(feature, key.format(side=side), tuple(f"{side}.{prefix}.{n}" for n in names), kind)
              for feature, key, prefix, names, kind in table for side in SIDES]
    return slices + (arm_slices(arm_joints) if arm_joints else [])


def features_of(slices: list[Slice]) -> list[Feature]:
    order: dict[str, list[str]] = {}
    for s in slices:
        order.setdefault(s.feature, []).extend(s.names)
    feats = [Feature(name, tuple(names)) for name, names in order.items()]
    feats.append(Feature("observation.age", tuple(f"age.{k}" for k in AGE_STREAMS)))
    feats += [Feature(name, names) for name, names in TIMING_FEATURES]
    return feats


def extract(kind: str, msg, width: int) -> np.ndarray:
    """Values of one slice from a message (zeros if the message does not fit the layout)."""
    if kind == "glove":
        values = msg.angles
    elif kind == "pose":
        values = [*msg.position, *msg.quat]
    elif kind == "hand_position":
        values = msg.position
    elif kind == "hand_target":
        values = msg.target
    elif kind == "force":
        values = msg.force
    elif kind == "haptics":
        values = [*msg.level, *msg.ff_mode, *msg.ff_tension]
    elif kind == "valid":
        values = [1.0 if msg.valid else 0.0]
    elif kind == "arm_joints":
        values = msg.joints
    elif kind == "lift":
        values = [msg.position]
    else:
        raise ValueError(kind)
    arr = np.asarray(values, dtype=np.float64)
    return arr if arr.shape == (width,) else np.zeros(width)
