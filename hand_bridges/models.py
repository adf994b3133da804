"""Hand models: joint names and ranges, and the joint <-> motor-word maps.

RY-H2 (6 motors, IDs 1..6): each joint is one motor, 0..4095 over its stroke.
RY-H1 (15 motors, IDs 1..15, optional 16th): per finger swing, proximal,
distal; swing and proximal form a differential pair
    m1 = K (swing / 2 + prox),  m2 = K (-swing / 2 + prox),  K = 4095 / 90 per deg,
distal = 4095 / 75 per deg; left hands swap m1 and m2; the 16th motor drives
the thumb's second joint (0..110 deg, 4095 / 110).  Both pair motors must stay
in 0..4095, so a pair reaches |swing| / 2 <= prox <= 90 - |swing| / 2: targets
are clipped in joint space (`clip`) before the pair map, keeping the swing and
moving the proximal joint just as far as the mechanism needs (a 12 deg swing
at an open hand becomes 12 deg swing + 6 deg proximal).  Clipping motor by
motor instead would distort both (6 deg swing + 3 deg proximal).
Shadow (simulation, 24 joints): no motors, joint targets only.

Joint names, ranges and motor ids are the hand registry's (cdf_fabric.hands);
a spec's `motor_map` names the class here that turns joints into motor words.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cdf_fabric.hands import hand_spec
from cdf_fabric.joints import FINGERS

DEG = math.pi / 180.0
COUNTS = 4095.0


@dataclass(frozen=True)
class HandModel:
    """Joint names, joint ranges (rad) and motor IDs of one hand type."""

    name: str
    joints: tuple[str, ...]
    lo: tuple[float, ...]
    hi: tuple[float, ...]
    motor_ids: tuple[int, ...]          # empty for simulation targets

    @property
    def has_motors(self) -> bool:
        return bool(self.motor_ids)

    def clip(self, q: np.ndarray) -> np.ndarray:
        """The nearest reachable joint target: each joint within its range (and any coupling the hand has)."""
        return np.minimum(np.maximum(np.asarray(q, dtype=float), self.lo), self.hi)

    def joints_to_motors(self, q: np.ndarray, side: str) -> np.ndarray:
        raise NotImplementedError

    def motors_to_joints(self, m: np.ndarray, side: str) -> np.ndarray:
        raise NotImplementedError


class RyH2(HandModel):
    """One motor per joint, 0..4095 over 0..hi (motor map "stroke")."""

    def joints_to_motors(self, q: np.ndarray, side: str) -> np.ndarray:
        stroke = np.asarray(self.hi)
        return np.minimum(np.maximum(np.rint(q / stroke * COUNTS), 0), COUNTS).astype(np.int64)

    def motors_to_joints(self, m: np.ndarray, side: str) -> np.ndarray:
        return np.asarray(m, dtype=float) / COUNTS * np.asarray(self.hi)


K_PAIR = COUNTS / 90.0      # counts per degree, differential pair
K_DISTAL = COUNTS / 75.0
K_THUMB2 = COUNTS / 110.0


PAIR_SPAN_DEG = 90.0        # each pair motor covers 0..90 deg of (prox +- swing / 2)


class RyH1(HandModel):
    """Swing / proximal differential pairs and a distal motor per finger (motor map "ruiyan-pair").

    The maps are linear, so each is one precomputed matrix per side (built
    from the pair equations above on first use); clip works on the pair
    columns at once.  Vectorised, these take about a tenth of the per-finger
    loops' time for 15 joints.
    """

    def clip(self, q: np.ndarray) -> np.ndarray:
        """Joint ranges, then each differential pair into |swing|/2 <= prox <= 90 - |swing|/2 (swing kept)."""
        out = super().clip(q)
        swing = np.arange(len(FINGERS)) * 3
        half = np.abs(out[swing]) / 2
        out[swing + 1] = np.minimum(np.maximum(out[swing + 1], half), PAIR_SPAN_DEG * DEG - half)
        return out

    def _matrix(self, side: str) -> np.ndarray:
        """Motor counts per joint radian: rows motors, columns joints, for one side."""
        cache = self.__dict__.setdefault("_maps", {})
        if side not in cache:
            n = len(self.joints)
            m = np.zeros((n, n))
            for f in range(len(FINGERS)):
                first, second = (3 * f + 1, 3 * f) if side == "left" else (3 * f, 3 * f + 1)
                m[first, 3 * f], m[first, 3 * f + 1] = K_PAIR / 2, K_PAIR          # m1 = K (swing / 2 + prox)
                m[second, 3 * f], m[second, 3 * f + 1] = -K_PAIR / 2, K_PAIR       # m2 = K (-swing / 2 + prox)
                m[3 * f + 2, 3 * f + 2] = K_DISTAL
            if n == 16:
                m[15, 15] = K_THUMB2
            cache[side] = (m / DEG, np.linalg.inv(m / DEG))
        return cache[side]

    def joints_to_motors(self, q: np.ndarray, side: str) -> np.ndarray:
        to_motors, _ = self._matrix(side)
        return np.minimum(np.maximum(np.rint(to_motors @ self.clip(q)), 0), COUNTS).astype(np.int64)

    def motors_to_joints(self, m: np.ndarray, side: str) -> np.ndarray:
        _, to_joints = self._matrix(side)
        return to_joints @ np.asarray(m, dtype=float)


class Shadow(HandModel):
    """Joint targets only, no motors (motor map "none")."""


# A spec's motor_map -> the model class implementing it.
MOTOR_MAPS: dict[str, type[HandModel]] = {"stroke": RyH2, "ruiyan-pair": RyH1, "none": Shadow}


def hand_model(name: str, sixteen: bool = False) -> HandModel:
    """The model of a registered hand type; `sixteen` picks its largest variant (RY-H1's 16th motor)."""
    try:
        spec = hand_spec(name)
    except KeyError as exc:
        raise ValueError(exc.args[0]) from None
    n = spec.count(sixteen)
    cls = MOTOR_MAPS.get(spec.motor_map)
    if cls is None:
        raise ValueError(f"{name}: unknown motor map {spec.motor_map!r}; known: {', '.join(MOTOR_MAPS)}")
    return cls(spec.name, spec.joints[:n], tuple(lo for lo, _ in spec.limits[:n]),
               tuple(hi for _, hi in spec.limits[:n]), spec.motor_ids[:n])


RY_H2 = hand_model("ry-h2")
RY_H1 = hand_model("ry-h1")
RY_H1_16 = hand_model("ry-h1", sixteen=True)
SHADOW = hand_model("shadow-sim")
