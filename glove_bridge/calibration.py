"""Per-joint glove calibration: scale, offset and range, in a versioned, hashed file.

Guided procedure (the prompts live in the CLI, never here):
 1. flat hand -> the board's zero calibration (0x0020): every channel ~500;
 2. fist      -> fit each flexion joint's scale so the fist reads the nominal fist;
 3. spread    -> fit each split joint's scale so the spread reads the nominal spread.
Joints that barely moved in their pose keep scale 1.  PIP is not sensed and
is recomputed from the calibrated DIP by the coupling (eq. 2).  The file's
`hash` is the SHA-256 of its canonical content; it travels in every
`glove/{side}/joints` message and in the bridge's status.

Version 2 adds an optional `cable` section (`cdf calibrate cable`): per
finger the scale and offset of the cable model, fitted from passive servo
readings, with the fit's residual.  A file without it is still written and
read as version 1.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from cdf_fabric import config_check as cc
from cdf_fabric.errors import ConfigError
from cdf_fabric.joints import FINGERS, GLOVE_COUPLED_JOINTS, GLOVE_JOINT_INDEX, GLOVE_JOINTS

from .kinematics import DEG, KinematicsConfig, pip_from_dip

FORMAT = "cdf-glove-calibration"
VERSION = 2                      # written when the file holds a cable fit
READS_VERSIONS = (1, 2)
MIN_MOTION = 3.0 * DEG           # a joint must move this much in its pose to fit a scale
RANGE_MARGIN = 15.0 * DEG

_PIP_DIP = tuple((GLOVE_JOINT_INDEX[p], GLOVE_JOINT_INDEX[p.replace("_pip", "_dip")]) for p in GLOVE_COUPLED_JOINTS)

NOMINAL_FIST_DEG: dict[str, float] = {
    **{f"{f}_mcp": 85.0 for f in FINGERS[1:]},
    **{f"{f}_dip": 70.0 for f in FINGERS[1:]},
    "thumb_tm_bend": 30.0, "thumb_mcp": 45.0, "thumb_ip": 50.0,
}
NOMINAL_SPREAD_DEG: dict[str, float] = {
    "index_mcp_split": 12.0, "ring_mcp_split": -10.0, "pinky_mcp_split": -18.0, "thumb_tm_split": 35.0,
}


@dataclass
class JointCalibration:
    scale: float = 1.0
    offset: float = 0.0      # rad, added after scaling
    lo: float = -math.pi     # rad, calibrated range
    hi: float = math.pi


@dataclass
class CableCalibration:
    """One finger's cable fit: passive servo ticks = scale x model ticks + offset_ticks.

    residual_ticks is the RMS error of the fit, samples the points behind it.
    """

    scale: float = 1.0
    offset_ticks: float = 0.0
    residual_ticks: float = 0.0
    samples: int = 0


@dataclass
class GloveCalibration:
    """Calibration of one glove; `hash` identifies its content; `cable` is None until fitted."""

    side: str
    joints: dict[str, JointCalibration] = field(default_factory=lambda: {n: JointCalibration() for n in GLOVE_JOINTS})
    created: str = ""
    notes: str = ""
    cable: dict[str, CableCalibration] | None = None

    def content(self) -> dict:
        out = {"format": FORMAT, "version": 1 if self.cable is None else VERSION, "side": self.side,
               "joints": {n: asdict(self.joints[n]) for n in GLOVE_JOINTS}}
        if self.cable is not None:
            out["cable"] = {f: asdict(self.cable[f]) for f in FINGERS}
        return out

    @property
    def hash(self) -> str:
        blob = json.dumps(self.content(), sort_keys=True, separators=(",", ":")).encode()
        return hashlib.sha256(blob).hexdigest()[:16]

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """scale, offset, lo, hi as arrays in GLOVE_JOINTS order.

        Built on first use and kept (apply runs every cycle); call
        `invalidate()` after editing `joints` in place.
        """
        if getattr(self, "_arrays", None) is None:
            table = np.array([(c.scale, c.offset, c.lo, c.hi) for c in (self.joints[n] for n in GLOVE_JOINTS)])
            self._arrays = (table[:, 0], table[:, 1], table[:, 2], table[:, 3])
        return self._arrays

    def invalidate(self) -> None:
        self._arrays = None

    def apply(self, raw_angles: np.ndarray, kin: KinematicsConfig) -> np.ndarray:
        """Model angles -> calibrated angles (rad), clipped to each joint's range and to +-pi."""
        scale, offset, lo, hi = self.arrays()
        out = np.clip(scale * raw_angles + offset, lo, hi)
        for pip, dip in _PIP_DIP:
            out[pip] = min(hi[pip], max(lo[pip], pip_from_dip(out[dip], kin)))
        return np.clip(out, -math.pi, math.pi)

    def save(self, path: str | Path) -> str:
        data = {**self.content(), "created": self.created or time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                "notes": self.notes, "hash": self.hash}
        Path(path).write_text(json.dumps(data, indent=2) + "\n")
        return self.hash


def load_calibration(path: str | Path) -> GloveCalibration:
    """Read a calibration file; ConfigError if it is not one, of another version, or edited."""
    try:
        data = json.loads(cc.read_text(path, "glove calibration"))
    except ValueError as exc:       # ConfigError is a ValueError too: re-raise it unchanged
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"cannot read glove calibration {path}: {exc}") from exc
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ConfigError(f"{path} is not a glove calibration file (format != {FORMAT!r})")
    if type(data.get("version")) is not int or data.get("version") not in READS_VERSIONS:
        raise ConfigError(f"{path}: calibration version {data.get('version')!r}, this build reads {READS_VERSIONS}")
    joints = cc.number_records(data.get("joints"), GLOVE_JOINTS, JointCalibration, f"{path}: joints", "joint",
                               finite=False)
    for name, c in joints.items():
        if not all(math.isfinite(x) for x in (c.scale, c.offset, c.lo, c.hi)) or c.lo >= c.hi:
            raise ConfigError(f"{path}: joint {name} has invalid values {c}")
    cable = _load_cable(data, path) if data["version"] >= 2 else None
    cal = GloveCalibration(side=cc.string(data.get("side", ""), f"{path}: side"), joints=joints,
                           created=cc.string(data.get("created", ""), f"{path}: created"),
                           notes=cc.string(data.get("notes", ""), f"{path}: notes"), cable=cable)
    if data.get("hash") != cal.hash:
        raise ConfigError(f"{path}: content hash {data.get('hash')!r} does not match {cal.hash!r} "
                          "(file edited by hand or corrupted); recalibrate")
    return cal


def _load_cable(data: dict, path: str | Path) -> dict[str, CableCalibration]:
    out = cc.number_records(data.get("cable"), FINGERS, CableCalibration, f"{path}: cable", "finger")
    for f, fit in out.items():
        if fit.scale <= 0:
            raise ConfigError(f"{path}: cable fit of {f} has invalid values {fit}")
        fit.samples = int(fit.samples)
    return out


def fit_calibration(side: str, flat: np.ndarray, fist: np.ndarray, spread: np.ndarray) -> GloveCalibration:
    """Fit per-joint scale, offset and range from mean model angles (rad) in the three poses.

    Raises ConfigError when the fist did not move the fingers (wrong pose,
    cable off its gear) so a bad calibration is never saved silently.
    """
    cal = GloveCalibration(side=side)
    moved = 0
    for name, targets in ((NOMINAL_FIST_DEG, fist), (NOMINAL_SPREAD_DEG, spread)):
        for joint, nominal_deg in name.items():
            i = GLOVE_JOINT_INDEX[joint]
            delta = targets[i] - flat[i]
            if abs(delta) < MIN_MOTION:
                continue
            scale = nominal_deg * DEG / delta
            if not 0.25 <= scale <= 4.0:
                raise ConfigError(f"{joint}: pose moved it {delta / DEG:.1f} deg where about {nominal_deg:.0f} "
                                  "was expected; check the cable and the pose, then recalibrate")
            cal.joints[joint].scale = scale
            cal.joints[joint].offset = -scale * flat[i]
            if name is NOMINAL_FIST_DEG:
                moved += 1
    if moved < len(NOMINAL_FIST_DEG) // 2:
        raise ConfigError(f"only {moved} of {len(NOMINAL_FIST_DEG)} flexion joints moved between flat and fist: "
                          "close the hand fully for the fist step")
    for i, joint in enumerate(GLOVE_JOINTS):
        c = cal.joints[joint]
        seen = [c.scale * pose[i] + c.offset for pose in (flat, fist, spread)]
        c.lo = max(-math.pi, min(seen) - RANGE_MARGIN)
        c.hi = min(math.pi, max(seen) + RANGE_MARGIN)
    return cal
