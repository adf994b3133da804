"""Which stream fills which slice of which dataset feature (the recorded layout).

Names are `<side>.<source>.<joint or field>`, so a reader (or `cdf replay`)
can find every slice from meta/info.json alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cdf_fabric.joints import FINGERS, GLOVE_JOINTS, hand_joint_names
from cdf_fabric.streams import SIDES

from .lerobot_writer import Feature

POSE_FIELDS = ("x", "y", "z", "qx", "qy", "qz", "qw")
AGE_STREAMS = tuple(f"{kind}/{side}/{stream}" for side in SIDES for kind, stream in (
    ("glove", "joints"), ("tracker", "pose"), ("hand", "state"), ("hand", "command"), ("hand", "current"),
    ("haptics", "command")))


# Filled by the recorder's clock, not by a stream: the real time each frame was sampled (seconds
# since the episode's first slot; `timestamp` is the slot, on the fps grid) and 1 when that was
# more than one period after the slot (a late slot, recorded with the newest values).
TIMING_FEATURES = (("observation.sample_time", ("sample_time_s",)), ("observation.late", ("late",)))


@dataclass(frozen=True)
class Slice:
    feature: str
    key: str            # stream key the values come from
    names: tuple[str, ...]
    extract: str        # how to read the message: glove | pose | hand_position | hand_target | force | haptics | valid


def layout(hand: str, hand_joints: int) -> list[Slice]:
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
    return [Slice(feature, key.format(side=side), tuple(f"{side}.{prefix}.{n}" for n in names), kind)
            for feature, key, prefix, names, kind in table for side in SIDES]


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
    else:
        raise ValueError(kind)
    arr = np.asarray(values, dtype=np.float64)
    return arr if arr.shape == (width,) else np.zeros(width)
