"""Forward kinematics of the operator's hand for drawing: 20 glove joints -> 3D finger polylines.

Shared by the glove side and the monitor (which only sees the wire), so it
lives in the core.  Lengths are the paper's finger segments (l1..l3 for the
phalanges) scaled per finger; the palm layout is a nominal one.  Frame: x
towards the fingertips, y towards the thumb side of a right hand (mirrored
for the left), z out of the back of the hand; metres.
"""

from __future__ import annotations

import math

import numpy as np

from .joints import FINGERS, GLOVE_JOINT_INDEX

PHALANGES_MM = (44.33, 24.21, 23.51)
FINGER_SCALE = {"thumb": 0.9, "index": 1.0, "middle": 1.08, "ring": 1.0, "pinky": 0.82}
# (x, y) of each finger's base (MCP, thumb: TM) on the palm, mm
FINGER_BASE_MM = {"thumb": (10.0, 30.0), "index": (90.0, 22.0), "middle": (95.0, 2.0), "ring": (90.0, -17.0),
                  "pinky": (80.0, -34.0)}


def _rot_y(a: float) -> np.ndarray:          # flexion: fingertip goes towards -z (palm side)
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rot_z(a: float) -> np.ndarray:          # split / abduction
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def finger_polylines(angles: np.ndarray | list[float], side: str = "right") -> dict[str, np.ndarray]:
    """Points (metres) from the wrist through each finger's joints to its tip."""
    a = np.asarray(angles, dtype=float)
    j = GLOVE_JOINT_INDEX
    mirror = -1.0 if side == "left" else 1.0
    out: dict[str, np.ndarray] = {}
    for finger in FINGERS:
        bx, by = FINGER_BASE_MM[finger]
        base = np.array([bx, by * mirror, 0.0]) / 1000.0
        lengths = np.asarray(PHALANGES_MM) * FINGER_SCALE[finger] / 1000.0
        if finger == "thumb":
            split, flex = a[j["thumb_tm_split"]], [a[j["thumb_tm_bend"]], a[j["thumb_mcp"]], a[j["thumb_ip"]]]
            r = _rot_z(mirror * (0.8 + split))
        else:
            split = a[j[f"{finger}_mcp_split"]]
            flex = [a[j[f"{finger}_mcp"]], a[j[f"{finger}_pip"]], a[j[f"{finger}_dip"]]]
            r = _rot_z(mirror * split)
        points = [np.zeros(3), base]
        p = base.copy()
        for theta, length in zip(flex, lengths, strict=True):
            r = r @ _rot_y(theta)
            p = p + r @ np.array([length, 0.0, 0.0])
            points.append(p.copy())
        out[finger] = np.asarray(points)
    return out
