"""Joint names and their fixed order on the wire.

These tables are part of the wire contract (keyexprs.md): a position in a
`glove/{side}/joints` or `hand/{side}/...` array always means the joint named
here at that index.
"""

from __future__ import annotations

FINGERS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "pinky")

# 20 glove joints: thumb TM bend, TM split, MCP, IP; then per long finger
# MCP split, MCP bend, PIP (coupled, computed from DIP), DIP.
GLOVE_JOINTS: tuple[str, ...] = (
    "thumb_tm_bend", "thumb_tm_split", "thumb_mcp", "thumb_ip",
    *(f"{f}_{j}" for f in FINGERS[1:] for j in ("mcp_split", "mcp", "pip", "dip")),
)
GLOVE_JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(GLOVE_JOINTS)}
# The four PIP joints are not sensed: they follow DIP through the paper's eq. 2.
GLOVE_COUPLED_JOINTS: tuple[str, ...] = tuple(f"{f}_pip" for f in FINGERS[1:])

# Five servos (cable force feedback) and six LRA channels, in board order.
SERVOS: tuple[str, ...] = FINGERS
LRA_CHANNELS: tuple[str, ...] = (*FINGERS, "palm")

HAND_TYPES: tuple[str, ...] = ("ry-h2", "ry-h1", "shadow-sim")

# RY-H2: motor IDs 1..6.
RY_H2_JOINTS: tuple[str, ...] = ("thumb_rotation", "thumb_bend", "index", "middle", "ring", "pinky")
# RY-H1: motor IDs 1..15 (swing, proximal, distal per finger), optional 16th.
RY_H1_JOINTS: tuple[str, ...] = tuple(f"{f}_{j}" for f in FINGERS for j in ("swing", "proximal", "distal"))
RY_H1_JOINTS_16: tuple[str, ...] = (*RY_H1_JOINTS, "thumb_second")
# Shadow Dexterous Hand, 24 joints (prefix rh_/lh_ dropped), wrist first.
SHADOW_JOINTS: tuple[str, ...] = (
    "WRJ2", "WRJ1",
    "FFJ4", "FFJ3", "FFJ2", "FFJ1",
    "MFJ4", "MFJ3", "MFJ2", "MFJ1",
    "RFJ4", "RFJ3", "RFJ2", "RFJ1",
    "LFJ5", "LFJ4", "LFJ3", "LFJ2", "LFJ1",
    "THJ5", "THJ4", "THJ3", "THJ2", "THJ1",
)


def hand_joint_names(hand: str, count: int) -> tuple[str, ...]:
    """Joint names of a hand type for an array of `count` entries (RY-H1 may have 16)."""
    if hand == "ry-h2":
        table = RY_H2_JOINTS
    elif hand == "ry-h1":
        table = RY_H1_JOINTS_16 if count == 16 else RY_H1_JOINTS
    elif hand == "shadow-sim":
        table = SHADOW_JOINTS
    else:
        raise KeyError(f"unknown hand type {hand!r}; known: {HAND_TYPES}")
    if len(table) != count:
        raise KeyError(f"{hand} has {len(table)} joints, not {count}")
    return table


HAND_JOINT_COUNTS: dict[str, tuple[int, ...]] = {"ry-h2": (6,), "ry-h1": (15, 16), "shadow-sim": (24,)}
