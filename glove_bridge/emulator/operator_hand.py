"""A scripted operator hand: joint angles over time, turned into potentiometer counts.

Motions cycle open -> fist -> open -> pinch -> open -> grasp (or hold one
static pose).  Each channel gets white noise and a slow drift, since the paper
names encoder drift and zero-offset fluctuation as limitations.  Counts come
from the glove's physics (`glove_physics`), never from the bridge's model, so
a bridge recovers the scripted joints only as well as its model matches the
geometry.

Every pose states PIP itself.  Most follow the natural PIP-DIP synergy the
paper's eq. 2 is fitted to (PIP deg = (DIP deg + 0.230) / 0.989, a fact about
hands, restated here); `hook` and `press` break it as real fingers do (a hook
grip flexes PIP with DIP half bent; pressing a fingertip on a surface
hyperextends DIP while PIP bends).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cdf_fabric.emulation.script import OperatorScript
from cdf_fabric.joints import FINGERS, GLOVE_JOINT_INDEX, GLOVE_JOINTS

from .glove_physics import DEG, GlovePhysics


def natural_pip_deg(dip_deg: float) -> float:
    """PIP (deg) of a finger moving freely, from its DIP (deg): the synergy of the paper's eq. 2."""
    return (dip_deg + 0.230) / 0.989


def _pose(mcp: dict[str, float], dip: dict[str, float], split: dict[str, float], thumb: dict[str, float],
          pip: dict[str, float] | None = None) -> np.ndarray:
    """A 20-joint pose (rad) from degrees per finger; PIP natural unless given."""
    out = np.zeros(len(GLOVE_JOINTS))
    j = GLOVE_JOINT_INDEX
    pip = pip or {}
    for f in FINGERS[1:]:
        out[j[f"{f}_mcp"]] = mcp.get(f, 0.0) * DEG
        out[j[f"{f}_dip"]] = dip.get(f, 0.0) * DEG
        out[j[f"{f}_pip"]] = pip.get(f, natural_pip_deg(dip.get(f, 0.0))) * DEG
        out[j[f"{f}_mcp_split"]] = split.get(f, 0.0) * DEG
    for name, deg in thumb.items():
        out[j[f"thumb_{name}"]] = deg * DEG
    return out


# Poses whose PIP breaks the natural synergy (the bridge's eq. 2 cannot see it).
UNCOUPLED_POSES = ("hook", "press")


def named_poses() -> dict[str, np.ndarray]:
    """The scripted key poses (rad): flat, fist, pinch, grasp, spread, and the uncoupled hook and press."""
    long = FINGERS[1:]
    return {
        "flat": _pose({}, {}, {}, {}),
        "fist": _pose({f: 85.0 for f in long}, {f: 70.0 for f in long}, {}, {"tm_bend": 30.0, "mcp": 45.0, "ip": 50.0}),
        "pinch": _pose({"index": 45.0, "middle": 10.0}, {"index": 40.0, "middle": 8.0}, {},
                       {"tm_bend": 35.0, "tm_split": 25.0, "mcp": 25.0, "ip": 30.0}),
        "grasp": _pose({f: 50.0 for f in long}, {f: 35.0 for f in long}, {"index": 3.0, "pinky": -3.0},
                       {"tm_bend": 25.0, "tm_split": 30.0, "mcp": 20.0, "ip": 25.0}),
        "spread": _pose({}, {}, {"index": 12.0, "middle": 0.0, "ring": -10.0, "pinky": -18.0},
                        {"tm_split": 35.0}),
        "hook": _pose({f: 5.0 for f in long}, {f: 40.0 for f in long}, {}, {"mcp": 10.0, "ip": 20.0},
                      pip={f: 90.0 for f in long}),
        "press": _pose({"index": 40.0, "middle": 30.0}, {"index": -15.0, "middle": -10.0}, {},
                       {"tm_bend": 20.0, "mcp": 20.0, "ip": -10.0}, pip={"index": 45.0, "middle": 35.0}),
    }


MOTION_CYCLE = ("flat", "fist", "flat", "pinch", "flat", "grasp")


@dataclass
class OperatorHandConfig:
    """Scripted motion: seconds per transition and hold, static pose, noise and drift."""

    static_pose: str | None = None     # hold this pose instead of cycling
    transition_s: float = 1.5
    hold_s: float = 0.5
    noise_counts: float = 0.6          # white noise per channel (std, counts)
    drift_counts_per_min: float = 3.0  # slow drift amplitude per channel
    pip_gain: float = 1.0              # PIP = gain x the natural synergy's PIP in every pose (1: follows it)
    seed: int = 1


class OperatorHand:
    """Joint angles of the scripted operator at any time, and the resulting counts."""

    def __init__(self, cfg: OperatorHandConfig | None = None, physics: GlovePhysics | None = None):
        self.cfg = cfg = cfg or OperatorHandConfig()
        self.physics = physics or GlovePhysics()
        self.poses = named_poses()
        if cfg.pip_gain != 1.0:            # an operator whose PIP leads (> 1) or lags (< 1) the coupling
            pips = [GLOVE_JOINT_INDEX[f"{f}_pip"] for f in FINGERS[1:]]
            for pose in self.poses.values():
                pose[pips] *= cfg.pip_gain
        if cfg.static_pose is not None and cfg.static_pose not in self.poses:
            raise ValueError(f"unknown pose {cfg.static_pose!r}; known: {sorted(self.poses)}")
        self._rng = np.random.default_rng(cfg.seed)
        self._drift_phase = self._rng.uniform(0, 2 * math.pi, 21)
        self.override: str | None = None  # set by the emulator's pose control
        self.script: tuple[OperatorScript, str] | None = None   # (script, side): keyframed poses on the wall clock

    def joints(self, t: float) -> np.ndarray:
        """Noise-free joint angles (rad) at time t (s since start)."""
        if self.script is not None:
            script, side = self.script
            sample = script.sample(side)
            a, b = self.poses[sample.pose_a], self.poses[sample.pose_b]
            return a + (b - a) * sample.u
        pose = self.override or self.cfg.static_pose
        if pose is not None:
            return self.poses[pose].copy()
        seg = self.cfg.transition_s + self.cfg.hold_s
        k = int(t // seg)
        a = self.poses[MOTION_CYCLE[k % len(MOTION_CYCLE)]]
        b = self.poses[MOTION_CYCLE[(k + 1) % len(MOTION_CYCLE)]]
        u = min(1.0, (t - k * seg) / self.cfg.transition_s)
        s = 0.5 - 0.5 * math.cos(math.pi * u)   # smooth start and stop
        return a + (b - a) * s

    def counts(self, t: float, noisy: bool = True) -> dict[int, float]:
        """Counts per potentiometer word (relative to the flat pose) at time t."""
        counts = self.physics.counts(self.joints(t))
        if not noisy:
            return counts
        drift = (self.cfg.drift_counts_per_min * np.sin(2 * math.pi * t / 60.0 + self._drift_phase)).tolist()
        if self.cfg.noise_counts:
            noise = self._rng.normal(0.0, self.cfg.noise_counts, 21).tolist()
            return {w: c + drift[w] + noise[w] for w, c in counts.items()}
        return {w: c + drift[w] for w, c in counts.items()}
