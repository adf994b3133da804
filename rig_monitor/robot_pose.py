"""An approximate 20-joint hand pose from a robot hand's commanded joints, to draw it beside the operator.

Only for the picture: the robot's joints are mapped onto the operator-hand
skeleton of cdf_fabric.hand_skeleton (RY-H2 spreads each finger's single
stroke angle over MCP/PIP/DIP; RY-H1 maps swing/proximal/distal; the Shadow
hand maps joint for joint).
"""

from __future__ import annotations

import numpy as np

from cdf_fabric.joints import FINGERS, GLOVE_JOINT_INDEX, hand_joint_names


def glove_like(hand: str, target: list[float]) -> np.ndarray | None:
    j = GLOVE_JOINT_INDEX
    q = np.zeros(len(GLOVE_JOINT_INDEX))
    try:
        names = hand_joint_names(hand, len(target))
    except KeyError:
        return None
    t = dict(zip(names, target, strict=True))
    if hand == "ry-h2":
        q[j["thumb_tm_split"]] = t["thumb_rotation"] / 3.0
        q[j["thumb_ip"]] = q[j["thumb_mcp"]] = t["thumb_bend"]
        for f in FINGERS[1:]:
            q[j[f"{f}_mcp"]] = q[j[f"{f}_pip"]] = q[j[f"{f}_dip"]] = t[f] / 1.8
    elif hand == "ry-h1":
        for f in FINGERS:
            if f == "thumb":
                q[j["thumb_tm_split"]], q[j["thumb_tm_bend"]] = t["thumb_swing"], t["thumb_proximal"]
                q[j["thumb_ip"]] = t["thumb_distal"]
            else:
                q[j[f"{f}_mcp_split"]], q[j[f"{f}_mcp"]] = t[f"{f}_swing"], t[f"{f}_proximal"]
                q[j[f"{f}_pip"]] = q[j[f"{f}_dip"]] = t[f"{f}_distal"]
    elif hand == "shadow-sim":
        prefix = {"index": "FF", "middle": "MF", "ring": "RF", "pinky": "LF"}
        for f, p in prefix.items():
            q[j[f"{f}_mcp_split"]], q[j[f"{f}_mcp"]] = t[f"{p}J4"], t[f"{p}J3"]
            q[j[f"{f}_pip"]], q[j[f"{f}_dip"]] = t[f"{p}J2"], t[f"{p}J1"]
        q[j["thumb_tm_split"]], q[j["thumb_tm_bend"]] = t["THJ5"], t["THJ4"]
        q[j["thumb_mcp"]], q[j["thumb_ip"]] = t["THJ2"], t["THJ1"]
    return q
