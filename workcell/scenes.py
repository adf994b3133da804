"""Per scene: seeded start poses of the task objects and the task's success detectors.

Start poses vary per episode (seed) within a few centimetres, so many
episodes are not one repeated trajectory.  Detectors read the world's state
only (positions, velocities), never the operator's commands.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import mujoco
import numpy as np

TABLE_Z = 0.75
CUP_HALF_H = 0.045
CUP_R = 0.036
LIFT_M = 0.03          # an object counts as lifted 3 cm above its resting height
ROLL_R = 0.045
ROLL_HALF_LENGTH = 0.07     # film_roll.xml: the cylinder's half length
TARGET_CENTER = (0.55, 0.20)
TARGET_HALF = 0.08
# nominal start xy per object, and the seeded jitter (m) around it
START_XY = {"cups": {"cup_a": (0.55, -0.12), "cup_b": (0.55, 0.12)}, "film-roll": {"roll": (0.55, -0.20)}}
JITTER_M = 0.02


def _free_adr(model: mujoco.MjModel, body: str) -> int:
    return model.jnt_qposadr[model.body(body).jntadr[0]]


def start_poses(scene: str, seed: int) -> dict[str, tuple[float, float, float, float]]:
    """The objects' start (x, y, z, yaw) for this seed: the world and the scripted operator both use it."""
    rng = np.random.default_rng(seed)
    out = {}
    for body, (x, y) in START_XY.get(scene, {}).items():
        x, y = x + rng.uniform(-JITTER_M, JITTER_M), y + rng.uniform(-JITTER_M, JITTER_M)
        yaw = rng.uniform(-0.3, 0.3) if body == "roll" else 0.0
        out[body] = (x, y, TABLE_Z + (CUP_HALF_H if body.startswith("cup") else ROLL_R), yaw)
    return out


def place_objects(scene: str, model: mujoco.MjModel, data: mujoco.MjData, seed: int) -> dict[str, tuple]:
    """Set the objects' start poses for this seed; returns {object: (x, y)}."""
    placed = {}
    for body, (x, y, z, yaw) in start_poses(scene, seed).items():
        adr = _free_adr(model, body)
        data.qpos[adr:adr + 3] = (x, y, z)
        if body == "roll":      # lying on its side, axis along y; yaw jitter
            q = np.array([math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0])
            qz = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
            out = np.zeros(4)
            mujoco.mju_mulQuat(out, qz, q)
            data.qpos[adr + 3:adr + 7] = out
        else:
            data.qpos[adr + 3:adr + 7] = (1.0, 0.0, 0.0, 0.0)
        placed[body] = (round(x, 4), round(y, 4))
    return placed


def _pos(data: mujoco.MjData, body: str) -> np.ndarray:
    return data.body(body).xpos


def _slow(data: mujoco.MjData, body: str, limit: float = 0.05) -> bool:
    return float(np.linalg.norm(data.body(body).cvel[3:])) < limit


def _cups(model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, bool]:
    a, b = _pos(data, "cup_a"), _pos(data, "cup_b")
    rest = TABLE_Z + CUP_HALF_H
    stacked = False
    for top, bottom, name in ((a, b, "cup_a"), (b, a, "cup_b")):
        on = (np.hypot(*(top[:2] - bottom[:2])) < CUP_R and abs(top[2] - bottom[2] - 2 * CUP_HALF_H) < 0.015
              and abs(bottom[2] - rest) < 0.01 and _slow(data, name))
        stacked = stacked or on
    return {"cup_lifted": bool(max(a[2], b[2]) > rest + LIFT_M), "cup_stacked": bool(stacked)}


def _roll(model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, bool]:
    p = _pos(data, "roll")
    rest = TABLE_Z + ROLL_R
    inside = abs(p[0] - TARGET_CENTER[0]) < TARGET_HALF and abs(p[1] - TARGET_CENTER[1]) < TARGET_HALF
    return {"roll_lifted": bool(p[2] > rest + LIFT_M),
            "roll_placed": bool(inside and abs(p[2] - rest) < 0.01 and _slow(data, "roll"))}


DETECTORS: dict[str, Callable[[mujoco.MjModel, mujoco.MjData], dict[str, bool]]] = {
    "cups": _cups, "film-roll": _roll, "shadow-gestures": lambda m, d: {}, "empty": lambda m, d: {}}
