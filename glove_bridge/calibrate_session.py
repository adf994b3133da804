"""Sampling for the guided glove calibration (no prompts here: the CLI asks the operator)."""

from __future__ import annotations

import time

import numpy as np

from cdf_fabric.errors import DeviceError

from .board import GloveBoard
from .kinematics import KinematicsConfig, words_to_joints


def mean_pose(board: GloveBoard, samples: int, kin: KinematicsConfig) -> np.ndarray:
    """Mean model joint angles (rad) over `samples` position reads; failed reads are skipped."""
    poses = []
    attempts = 0
    while len(poses) < samples and attempts < samples * 3:
        attempts += 1
        try:
            poses.append(words_to_joints(board.read_positions(), kin))
        except DeviceError:
            continue
    if len(poses) < samples // 2:
        raise DeviceError(f"only {len(poses)} of {samples} position reads succeeded; check the link")
    return np.mean(poses, axis=0)


def zero_board(board: GloveBoard, settle_s: float = 0.3) -> None:
    """Board zero calibration in the current (flat) pose, then let it settle."""
    board.zero_calibration()
    time.sleep(settle_s)
