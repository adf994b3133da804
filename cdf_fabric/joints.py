"""Glove joint names and their fixed order on the wire.

These tables are part of the wire contract (keyexprs.md): a position in a
`glove/{side}/joints` array always means the joint named here at that index.
Robot hand joints (`hand/{side}/...` arrays) are in the hand registry,
cdf_fabric.hands.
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
