"""Frame calibration: tracker world -> robot base, and tracker mount -> wrist.

From N paired poses (T_world_tracker_i as measured by the tracker,
T_base_wrist_i as reported by the robot with the wrist at the same place):

    T_base_wrist_i = X  T_world_tracker_i  Y,     X = T_base_world,  Y = T_tracker_wrist

an AX = YB problem.  Rotations: R_Ai R_Z = R_X R_Bi with A_i = T_base_wrist_i,
B_i = T_world_tracker_i, Z = Y^-1, solved linearly with Kronecker products
(null space of the stacked system, each 3x3 block projected onto SO(3));
translations by linear least squares.  The result is stored like the glove
calibration: versioned JSON with a content hash.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cdf_fabric.errors import ConfigError
from cdf_fabric.transforms import homogeneous, project_to_so3, rotation_angle

FORMAT = "cdf-tracker-calibration"
VERSION = 1


def solve_ax_yb(base_wrist: list[np.ndarray], world_tracker: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """X = T_base_world and Y = T_tracker_wrist (4x4) from paired poses. Needs >= 3 well-spread pairs."""
    if len(base_wrist) != len(world_tracker) or len(base_wrist) < 3:
        raise ConfigError("frame calibration needs at least 3 paired poses")
    rows = []
    for a, b in zip(base_wrist, world_tracker, strict=True):
        ra, rb = a[:3, :3], b[:3, :3]
        # R_A R_Z - R_X R_B = 0, unknowns [vec(R_Z); vec(R_X)] (column-major vec)
        rows.append(np.hstack([np.kron(np.eye(3), ra), -np.kron(rb.T, np.eye(3))]))
    _, s, vt = np.linalg.svd(np.vstack(rows))
    v = vt[-1]
    rz = v[:9].reshape(3, 3, order="F")
    rx = v[9:].reshape(3, 3, order="F")
    scale = np.cbrt(np.linalg.det(rx))
    if abs(scale) < 1e-9:
        raise ConfigError("paired poses are degenerate (rotate the wrist about different axes between poses)")
    rz, rx = project_to_so3(rz / scale), project_to_so3(rx / scale)
    # translations: R_A t_Z + t_A = R_X t_B + t_X  ->  [R_A, -I] [t_Z; t_X] = R_X t_B - t_A
    lhs = np.vstack([np.hstack([a[:3, :3], -np.eye(3)]) for a in base_wrist])
    rhs = np.concatenate([rx @ b[:3, 3] - a[:3, 3] for a, b in zip(base_wrist, world_tracker, strict=True)])
    sol, *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
    z = homogeneous(rz, sol[:3])
    return homogeneous(rx, sol[3:]), np.linalg.inv(z)


def residuals(x: np.ndarray, y: np.ndarray, base_wrist, world_tracker) -> tuple[float, float]:
    """Worst rotation (deg) and translation (m) error of X B Y against A over the pairs."""
    rot, trans = 0.0, 0.0
    for a, b in zip(base_wrist, world_tracker, strict=True):
        pred = x @ b @ y
        rot = max(rot, np.degrees(rotation_angle(pred[:3, :3].T @ a[:3, :3])))
        trans = max(trans, float(np.linalg.norm(pred[:3, 3] - a[:3, 3])))
    return rot, trans


@dataclass
class TrackerCalibration:
    """T_base_world and T_tracker_wrist of one side, with the frame name published poses carry."""

    side: str
    base_from_world: np.ndarray
    tracker_to_wrist: np.ndarray
    frame: str = "robot_base"

    def content(self) -> dict:
        return {"format": FORMAT, "version": VERSION, "side": self.side, "frame": self.frame,
                "base_from_world": np.round(self.base_from_world, 9).tolist(),
                "tracker_to_wrist": np.round(self.tracker_to_wrist, 9).tolist()}

    @property
    def hash(self) -> str:
        return hashlib.sha256(json.dumps(self.content(), sort_keys=True).encode()).hexdigest()[:16]

    def save(self, path: str | Path) -> str:
        Path(path).write_text(json.dumps({**self.content(), "hash": self.hash}, indent=2) + "\n")
        return self.hash

    def apply(self, world_tracker: np.ndarray) -> np.ndarray:
        return self.base_from_world @ world_tracker @ self.tracker_to_wrist


def load_tracker_calibration(path: str | Path) -> TrackerCalibration:
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot read tracker calibration {path}: {exc}") from exc
    if data.get("format") != FORMAT or data.get("version") != VERSION:
        raise ConfigError(f"{path} is not a version-{VERSION} tracker calibration")
    cal = TrackerCalibration(side=data["side"], base_from_world=np.asarray(data["base_from_world"], dtype=float),
                             tracker_to_wrist=np.asarray(data["tracker_to_wrist"], dtype=float),
                             frame=data.get("frame", "robot_base"))
    if data.get("hash") != cal.hash:
        raise ConfigError(f"{path}: content hash does not match (edited or corrupted); recalibrate")
    return cal
