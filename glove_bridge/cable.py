"""Force-feedback cable following (paper eq. 4-7).

The force-feedback cable runs along the back of the finger from a guide O1 on
the hand's back plate through guides A1, A2 (proximal phalanx), B1, B2
(middle phalanx) and C1, C2 (distal phalanx, C2 the anchor on the DIP
sleeve).  With frames chained by eq. 7,

    T_{n-1,n}(theta_n) = [[cos, -sin, 0, -l_{n-1}], [sin, cos, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]

(the finger extends along -x, flexion is +theta about z and bends it towards
-y, so the back of the finger is +y), the path length is eq. 5

    L_a = |A1'-O1| + |A2'-A1'| + |B1'-A2'| + |B2'-B1'| + |C1'-B2'| + |C2'-C1'| + sigma

and the servo angle eq. 4 is theta_s = L_a / r_s.  The bridge commands the
servo by the change of L_a from the calibrated flat pose, so that a straight
finger sits at exactly `sigma` of slack.  Guide points and r_s are not in the
paper: they are configuration with the defaults below (guides 10 mm above the
joint axes, 5 mm either side of each joint).  With straight segments between
guides, the length across a joint grows with flexion up to
180 deg - atan(2 d h / (h^2 - d^2)), 127 deg for these defaults: past every
finger joint's range.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from cdf_fabric.joints import FINGERS, GLOVE_JOINT_INDEX

from .registers import SERVO_TICKS_PER_TURN


@dataclass(frozen=True)
class CableGeometry:
    """Finger segment lengths l0..l3 (mm, paper values) and the cable guide points.

    Guide points are (x, y) in the frame they belong to: O1 in frame 0 (hand
    back), A* in frame 1 (proximal phalanx), B* in frame 2, C* in frame 3.
    """

    l0: float = 35.71
    l1: float = 44.33
    l2: float = 24.21
    l3: float = 23.51
    height: float = 10.0         # guide height above the joint axes (back of the finger)
    margin: float = 5.0          # distance of the guides either side of each joint

    @functools.cached_property
    def guides(self) -> dict[str, tuple[float, float]]:
        """Guide points (x, y) in their own frames, derived from the lengths."""
        h, d = self.height, self.margin
        return {
            "O1": (-(self.l0 - d), h),
            "A1": (-d, h), "A2": (-(self.l1 - d), h),
            "B1": (-d, h), "B2": (-(self.l2 - d), h),
            "C1": (-d, h), "C2": (-(self.l3 - d), h),
        }


@dataclass(frozen=True)
class CableConfig:
    """Cable-following parameters.

    r_s: servo output flange radius (mm); not in the paper, default 10 mm.
    sigma: cable slack (mm), paper value 2 mm.
    servo_sign: +1 if positive servo ticks pay out cable, per finger.
    """

    r_s: float = 10.0
    sigma: float = 2.0
    geometry: dict[str, CableGeometry] = field(default_factory=lambda: {f: CableGeometry() for f in FINGERS})
    servo_sign: dict[str, int] = field(default_factory=lambda: {f: 1 for f in FINGERS})


def transform(theta: float, length: float) -> np.ndarray:
    """Eq. 7 as a planar homogeneous matrix (the z row and column are identity)."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, -length], [s, c, 0.0], [0.0, 0.0, 1.0]])


def path_points(theta: tuple[float, float, float], geom: CableGeometry) -> list[np.ndarray]:
    """O1, A1', A2', B1', B2', C1', C2' in the base frame (eq. 6)."""
    g = geom.guides
    t01 = transform(theta[0], geom.l0)
    t02 = t01 @ transform(theta[1], geom.l1)
    t03 = t02 @ transform(theta[2], geom.l2)

    def p(name: str, t: np.ndarray | None) -> np.ndarray:
        v = np.array([g[name][0], g[name][1], 1.0])
        return (v if t is None else t @ v)[:2]

    return [p("O1", None), p("A1", t01), p("A2", t01), p("B1", t02), p("B2", t02), p("C1", t03), p("C2", t03)]


def cable_length_matrix(theta: tuple[float, float, float], geom: CableGeometry, sigma: float) -> float:
    """Eq. 5 evaluated literally with the eq. 7 matrices (reference for `cable_length`)."""
    pts = path_points(theta, geom)
    return float(sum(np.linalg.norm(b - a) for a, b in zip(pts, pts[1:], strict=False))) + sigma


def cable_length(theta: tuple[float, float, float], geom: CableGeometry, sigma: float) -> float:
    """Eq. 5: the cable path length (mm) for joint angles (MCP, PIP, DIP), plus slack sigma.

    The same chain as eq. 6-7, unrolled into planar rotations (about 20x
    faster than the matrix products, which matters at the board rate).
    """
    return _unrolled_length(theta[0], theta[1], theta[2], _chain_constants(geom)) + sigma


def _chain_constants(geom: CableGeometry) -> tuple[float, ...]:
    """l0, l1, l2 and the seven guide points flattened (x, y, ...) in path order, for `_unrolled_length`."""
    g = geom.guides
    return (geom.l0, geom.l1, geom.l2, *(v for name in ("O1", "A1", "A2", "B1", "B2", "C1", "C2") for v in g[name]))


def _unrolled_length(t1: float, t2: float, t3: float, k: tuple[float, ...]) -> float:
    """Eq. 5 without slack, plain floats: k from `_chain_constants`."""
    l0, l1, l2, ox_, oy_, a1x, a1y, a2x, a2y, b1x, b1y, b2x, b2y, c1x, c1y, c2x, c2y = k
    phi2 = t1 + t2
    phi3 = phi2 + t3
    c1, s1 = math.cos(t1), math.sin(t1)
    c2, s2 = math.cos(phi2), math.sin(phi2)
    c3, s3 = math.cos(phi3), math.sin(phi3)
    # frame origins: o1 = (-l0, 0); o_{k+1} = o_k + R(phi_k) (-l_k, 0)
    o1x = -l0
    o2x, o2y = o1x - c1 * l1, -s1 * l1
    o3x, o3y = o2x - c2 * l2, o2y - s2 * l2
    hyp = math.hypot
    pa1x, pa1y = o1x + c1 * a1x - s1 * a1y, s1 * a1x + c1 * a1y
    pa2x, pa2y = o1x + c1 * a2x - s1 * a2y, s1 * a2x + c1 * a2y
    pb1x, pb1y = o2x + c2 * b1x - s2 * b1y, o2y + s2 * b1x + c2 * b1y
    pb2x, pb2y = o2x + c2 * b2x - s2 * b2y, o2y + s2 * b2x + c2 * b2y
    pc1x, pc1y = o3x + c3 * c1x - s3 * c1y, o3y + s3 * c1x + c3 * c1y
    pc2x, pc2y = o3x + c3 * c2x - s3 * c2y, o3y + s3 * c2x + c3 * c2y
    return (hyp(pa1x - ox_, pa1y - oy_) + hyp(pa2x - pa1x, pa2y - pa1y) + hyp(pb1x - pa2x, pb1y - pa2y)
            + hyp(pb2x - pb1x, pb2y - pb1y) + hyp(pc1x - pb2x, pc1y - pb2y) + hyp(pc2x - pc1x, pc2y - pc1y))


def finger_chain(joints: np.ndarray, finger: str) -> tuple[float, float, float]:
    """The three flexion angles the cable crosses: MCP, PIP, DIP (thumb: MCP, IP, 0)."""
    j = GLOVE_JOINT_INDEX
    if finger == "thumb":
        return float(joints[j["thumb_mcp"]]), float(joints[j["thumb_ip"]]), 0.0
    return float(joints[j[f"{finger}_mcp"]]), float(joints[j[f"{finger}_pip"]]), float(joints[j[f"{finger}_dip"]])


class FingerFit(Protocol):
    scale: float
    offset_ticks: float


class CableFollower:
    """Servo targets that keep each force-feedback cable at `sigma` of slack.

    `fit` (from `cdf calibrate cable`) maps the model onto the real glove per
    finger: ticks = scale x model ticks + offset_ticks.  Every constant of a
    finger is folded once here: `servo_ticks` runs every board cycle.
    """

    def __init__(self, cfg: CableConfig = CableConfig(), fit: Mapping[str, FingerFit] | None = None):
        self.cfg = cfg
        j = GLOVE_JOINT_INDEX
        ticks_per_rad = SERVO_TICKS_PER_TURN / (2 * math.pi)
        self._fingers = []
        for f in FINGERS:
            k = _chain_constants(cfg.geometry[f])
            # Length in the calibrated flat pose without slack: the servo zero.
            base = cfg.sigma - _unrolled_length(0.0, 0.0, 0.0, k)
            joints = ((j["thumb_mcp"], j["thumb_ip"], None) if f == "thumb"
                      else (j[f"{f}_mcp"], j[f"{f}_pip"], j[f"{f}_dip"]))
            gain = cfg.servo_sign[f] / cfg.r_s
            self._fingers.append((*joints, k, base, gain, gain * ticks_per_rad,
                                  fit[f].scale if fit else 1.0, fit[f].offset_ticks if fit else 0.0))

    def _angles(self, joints: Sequence[float]) -> list[float]:
        out = []
        for mcp, pip, dip, k, base, gain, _, _, _ in self._fingers:
            length = _unrolled_length(joints[mcp], joints[pip], 0.0 if dip is None else joints[dip], k)
            out.append(gain * (length + base))
        return out

    def servo_angles(self, joints: np.ndarray) -> np.ndarray:
        """Eq. 4: servo angle (rad) relative to the servo zero, per finger."""
        return np.array(self._angles([float(v) for v in joints]))

    def model_ticks(self, joints: np.ndarray) -> np.ndarray:
        """The model's servo position (ticks, unrounded, no fit) per finger: what `cdf calibrate cable` fits."""
        return self.servo_angles(joints) * (SERVO_TICKS_PER_TURN / (2 * math.pi))

    def servo_ticks(self, joints: Sequence[float]) -> list[int]:
        """Servo targets in ticks relative to the servo zero (4096 ticks per turn), fit applied (plain ints)."""
        out = []
        for mcp, pip, dip, k, base, _, gain_ticks, scale, offset in self._fingers:
            length = _unrolled_length(joints[mcp], joints[pip], 0.0 if dip is None else joints[dip], k)
            out.append(round(scale * (gain_ticks * (length + base)) + offset))
        return out
