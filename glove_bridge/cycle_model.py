"""The glove model compiled for the board loop: counts -> calibrated joint angles in plain floats.

`counts_to_joints` (eq. 1-3, direct encoders) is linear in the counts and
the calibration is a per-joint scale and offset, so both fold into one
sparse row per joint, `base + k1 * count[w1] + k2 * count[w2]`, followed by
the calibration's clip (its range, then +-pi) and PIP recomputed from the
calibrated DIP (eq. 2).  The rows are derived from `counts_to_joints` itself
(its response to each count) and checked against the reference on random
inputs when built: the equations live in kinematics.py only.  For 20 joints
of at most two terms each, this beats numpy's per-call overhead several times
over (bench/glove_loop.py, in situ).
"""

from __future__ import annotations

import math

import numpy as np

from cdf_fabric.joints import GLOVE_JOINTS

from .calibration import _PIP_DIP, GloveCalibration
from .kinematics import DEFAULT_CHANNELS, ChannelMap, KinematicsConfig, counts_to_joints, pip_from_dip

MAX_TERMS = 2          # counts feeding one joint (MCP: 1, DIP/PIP: 2, split: 1)


def _clip_bounds(lo: float, hi: float) -> tuple[float, float]:
    """clip(clip(x, lo, hi), -pi, pi) == clip(x, L, H) with these L, H (clips compose monotonically)."""
    return min(math.pi, max(-math.pi, lo)), min(math.pi, max(-math.pi, hi))


class CycleModel:
    """counts (21 signed) -> calibrated joint angles (20, rad), as `calibration.apply(counts_to_joints(...))`."""

    def __init__(self, kin: KinematicsConfig, calibration: GloveCalibration,
                 channels: ChannelMap = DEFAULT_CHANNELS):
        base = counts_to_joints(np.zeros(21), kin, channels)
        gain = np.array([counts_to_joints(np.eye(21)[w], kin, channels) - base for w in range(21)]).T
        rows = []
        for j, name in enumerate(GLOVE_JOINTS):
            cal = calibration.joints[name]
            terms = [(w, cal.scale * float(gain[j, w])) for w in range(21) if gain[j, w] != 0.0]
            if len(terms) > MAX_TERMS:
                raise ValueError(f"{name} depends on {len(terms)} counts; CycleModel folds at most {MAX_TERMS}")
            terms += [(0, 0.0)] * (MAX_TERMS - len(terms))
            rows.append((cal.scale * float(base[j]) + cal.offset, *terms[0], *terms[1], *_clip_bounds(cal.lo, cal.hi)))
        self._rows = tuple(rows)
        # eq. 2 is affine in DIP: pip = a * dip + b
        b = pip_from_dip(0.0, kin)
        a = pip_from_dip(1.0, kin) - b
        self._pips = tuple((pip, dip, a, b, *_clip_bounds(calibration.joints[GLOVE_JOINTS[pip]].lo,
                                                          calibration.joints[GLOVE_JOINTS[pip]].hi))
                           for pip, dip in _PIP_DIP)
        for counts in np.random.default_rng(0).integers(-2000, 2000, (4, 21)):
            want = calibration.apply(counts_to_joints(counts, kin, channels), kin)
            if not np.allclose(self.angles(counts.tolist()), want, atol=1e-9, rtol=0):
                raise ValueError("the kinematic model is not affine in the counts: CycleModel cannot fold it")

    def angles(self, counts: list[int]) -> list[float]:
        """Calibrated joint angles (rad) in GLOVE_JOINTS order, plain floats."""
        out = [lo if (v := b + k1 * counts[w1] + k2 * counts[w2]) < lo else hi if v > hi else v
               for b, w1, k1, w2, k2, lo, hi in self._rows]
        for pip, dip, a, b, lo, hi in self._pips:
            v = a * out[dip] + b
            out[pip] = lo if v < lo else hi if v > hi else v
        return out
