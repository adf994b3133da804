"""An approximate 20-joint hand pose from a robot hand's commanded joints, to draw it beside the operator.

Only for the picture: the robot's joints are mapped onto the operator-hand
skeleton of cdf_fabric.hand_skeleton by the hand spec's `skeleton` table
(cdf_fabric.hands: RY-H2 spreads each finger's single stroke angle over
MCP/PIP/DIP; RY-H1 maps swing/proximal/distal; the Shadow hand maps joint for joint).
"""

from __future__ import annotations

import numpy as np

from cdf_fabric.hands import hand_spec
from cdf_fabric.joints import GLOVE_JOINT_INDEX


def glove_like(hand: str, target: list[float]) -> np.ndarray | None:
    """20 glove-order angles drawing a hand's joint targets; None for an unknown hand or length."""
    q = np.zeros(len(GLOVE_JOINT_INDEX))
    try:
        names = hand_spec(hand).joint_names(len(target))
    except KeyError:
        return None
    t = dict(zip(names, target, strict=True))
    for glove_joint, hand_joint, weight in hand_spec(hand).skeleton:
        if hand_joint in t:
            q[GLOVE_JOINT_INDEX[glove_joint]] = weight * t[hand_joint]
    return q
