"""Capturing tracker poses from the fabric for frame calibration (the prompts live in the CLI)."""

from __future__ import annotations

import time

import numpy as np

from cdf_fabric.errors import ConfigError
from cdf_fabric.pubsub import Subscription
from cdf_fabric.streams import TRACKER_POSE


def parse_pose(text: str) -> tuple[list[float], list[float]]:
    """'x y z qx qy qz qw' (m, unit quaternion) -> (position, quat); ConfigError when malformed."""
    try:
        values = [float(v) for v in text.replace(",", " ").split()]
    except ValueError as exc:
        raise ConfigError(f"pose must be 7 numbers 'x y z qx qy qz qw', got {text.strip()!r}") from exc
    if len(values) != 7 or not np.all(np.isfinite(values)):
        raise ConfigError(f"pose must be 7 finite numbers 'x y z qx qy qz qw', got {text.strip()!r}")
    q = np.asarray(values[3:])
    if abs(np.linalg.norm(q) - 1.0) > 0.01:
        raise ConfigError(f"quaternion norm is {np.linalg.norm(q):.4f}, expected 1")
    return values[:3], (q / np.linalg.norm(q)).tolist()


def mean_tracker_pose(session, side: str, seconds: float = 0.3, timeout_s: float = 3.0) -> tuple[list, list]:
    """Mean valid pose of tracker/{side}/pose (tracker_world frame) over `seconds`."""
    samples = []
    sub = Subscription(session, TRACKER_POSE.key(side), lambda m, k, t: samples.append(m), spec=TRACKER_POSE)
    try:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not any(s.valid for s in samples):
            time.sleep(0.02)
        time.sleep(seconds)
    finally:
        sub.close()
    valid = [s for s in samples if s.valid]
    if not valid:
        raise ConfigError(f"no valid tracker/{side}/pose: is `cdf tracker` running and the tracker seen?")
    if any(s.frame != "tracker_world" for s in valid):
        raise ConfigError("the tracker publishes a calibrated frame: run `cdf tracker` without --*-calibration "
                          "while calibrating")
    position = np.mean([s.position for s in valid], axis=0)
    quats = np.array([s.quat for s in valid])
    quats[quats @ quats[0] < 0] *= -1            # same hemisphere before averaging
    q = quats.mean(axis=0)
    return position.tolist(), (q / np.linalg.norm(q)).tolist()
