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


@dataclass(frozen=True)
class Slice:
    feature: str
    key: str            # stream key the values come from
    names: tuple[str, ...]
    extract: str        # how to read the message: glove | pose | hand_position | hand_target | force | haptics


def layout(hand: str, hand_joints: int) -> list[Slice]:
    hj = hand_joint_names(hand, hand_joints)
    slices = []
    for side in SIDES:
        slices.append(Slice("observation.state", f"glove/{side}/joints", tuple(f"{side}.glove.{j}" for j in GLOVE_JOINTS),
                            "glove"))
    for side in SIDES:
        slices.append(Slice("observation.state", f"tracker/{side}/pose", tuple(f"{side}.wrist.{f}" for f in POSE_FIELDS),
                            "pose"))
    for side in SIDES:
        slices.append(Slice("observation.state", f"hand/{side}/state", tuple(f"{side}.hand.{j}" for j in hj),
                            "hand_position"))
    for side in SIDES:
        slices.append(Slice("action", f"hand/{side}/command", tuple(f"{side}.hand.{j}" for j in hj), "hand_target"))
    for side in SIDES:
        slices.append(Slice("action", f"tracker/{side}/pose", tuple(f"{side}.wrist_target.{f}" for f in POSE_FIELDS),
                            "pose"))
    for side in SIDES:
        slices.append(Slice("observation.force", f"hand/{side}/current", tuple(f"{side}.force.{j}" for j in hj),
                            "force"))
    for side in SIDES:
        names = tuple(f"{side}.haptics.{what}.{f}" for what in ("level", "ff_mode", "ff_tension") for f in FINGERS)
        slices.append(Slice("observation.haptics", f"haptics/{side}/command", names, "haptics"))
    return slices


def features_of(slices: list[Slice]) -> list[Feature]:
    order: dict[str, list[str]] = {}
    for s in slices:
        order.setdefault(s.feature, []).extend(s.names)
    feats = [Feature(name, tuple(names)) for name, names in order.items()]
    feats.append(Feature("observation.age", tuple(f"age.{k}" for k in AGE_STREAMS)))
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
    else:
        raise ValueError(kind)
    arr = np.asarray(values, dtype=np.float64)
    return arr if arr.shape == (width,) else np.zeros(width)
