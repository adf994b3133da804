"""The glove model's error budget against the emulator's geometry (docs/glove.md), and the model applied to it."""

from __future__ import annotations

import math

import numpy as np

from glove_bridge.emulator.glove_physics import GlovePhysics
from glove_bridge.kinematics import KinematicsConfig, counts_to_joints

DEG = math.pi / 180
BUDGET_FLEXION_DEG = 2.5        # coupled motion, any flexion joint, uncalibrated closed form
BUDGET_DIRECT_DEG = 0.1         # split and TM encoders: quantisation only
COUPLING_DIP_GAIN = 0.52        # DIP error per degree of PIP off the natural synergy
PHYSICS = GlovePhysics()
KIN = KinematicsConfig()


def closed_form(joints: np.ndarray) -> np.ndarray:
    """The bridge's model applied to the counts the geometry produces (rounded as the ADC does)."""
    counts = np.zeros(21)
    for word, c in PHYSICS.counts(joints).items():
        counts[word] = round(c)
    return counts_to_joints(counts, KIN)


def cable_scale(poses: list[np.ndarray], flange_radius_mm: float) -> np.ndarray:
    """Per finger, the scale `cdf calibrate cable` should fit on these poses: the slope of the emulator's
    back-driven servo ticks (its cable geometry, this flange) on the bridge's cable model applied to the
    joints the bridge estimates (closed form)."""
    from dataclasses import replace

    from glove_bridge.cable import CableConfig, CableFollower

    model = CableFollower(replace(CableConfig(), sigma=0.0))
    x = np.array([model.model_ticks(closed_form(p)) for p in poses])
    y = np.array([PHYSICS.servo_backdrive_ticks(p, flange_radius_mm) for p in poses])
    return np.array([np.polyfit(x[:, i], y[:, i], 1)[0] for i in range(x.shape[1])])
