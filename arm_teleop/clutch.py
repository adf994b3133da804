"""The clutch: wrist motion relative to the engage pose -> end-effector target.

While engaged, the end effector moves by the wrist's motion since the engage
instant (position scaled, rotation scaled along its geodesic), starting from
the pose the arm was commanded to at engage, so engaging never makes the arm
jump. Released, the target is frozen (the arm holds its last commanded pose).
Both poses are in robot_base (the tracker calibration's target frame).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import mink
import numpy as np

from cdf_fabric.messages import CLUTCH_REASONS  # why the clutch is in its state: the contract's one list


@dataclass(frozen=True)
class MappingConfig:
    """How wrist motion maps to end-effector motion."""

    position_scale: float = 1.0
    rotation_scale: float = 1.0     # 0 keeps the engage orientation, 1 follows the wrist's rotation


@dataclass
class Anchor:
    wrist_pos: np.ndarray
    wrist_rot: np.ndarray
    ee_pos: np.ndarray
    ee_rot: np.ndarray


class Clutch:
    """Engaged/released state with the anchor poses captured at engage."""

    def __init__(self, mapping: MappingConfig = MappingConfig()):
        self.mapping = mapping
        self.engaged = False
        self.reason = "start"
        self.changed_ns = time.time_ns()
        self.anchor: Anchor | None = None

    def engage(self, wrist_pos, wrist_rot, ee_pos, ee_rot) -> None:
        """Engage at these poses: the target starts exactly at `ee_pos`/`ee_rot`."""
        self.anchor = Anchor(np.array(wrist_pos, float), np.array(wrist_rot, float),
                             np.array(ee_pos, float), np.array(ee_rot, float))
        self._set(True, "operator")

    def release(self, reason: str) -> bool:
        """Release (no-op if already released); returns whether the state changed."""
        if reason not in CLUTCH_REASONS:
            raise ValueError(f"unknown clutch reason {reason!r}")
        if not self.engaged:
            return False
        self.anchor = None
        self._set(False, reason)
        return True

    def _set(self, engaged: bool, reason: str) -> None:
        self.engaged, self.reason, self.changed_ns = engaged, reason, time.time_ns()

    def target(self, wrist_pos, wrist_rot) -> tuple[np.ndarray, np.ndarray]:
        """End-effector target for this wrist pose (only while engaged)."""
        if self.anchor is None:
            raise RuntimeError("clutch released: no target")
        a, m = self.anchor, self.mapping
        pos = a.ee_pos + m.position_scale * (np.asarray(wrist_pos, float) - a.wrist_pos)
        delta = np.asarray(wrist_rot, float) @ a.wrist_rot.T
        if m.rotation_scale != 1.0:
            tangent = mink.SO3.from_matrix(delta).log() * m.rotation_scale
            delta = mink.SO3.exp(tangent).as_matrix()
        return pos, delta @ a.ee_rot


def clamp_to_box(pos: np.ndarray, lo, hi) -> tuple[np.ndarray, bool]:
    """`pos` clamped into the workspace box, and whether it had to be."""
    clamped = np.clip(pos, lo, hi)
    return clamped, bool(np.any(clamped != pos))
