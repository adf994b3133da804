"""The scripted operator of the sim scenes: keyframed wrist poses and glove poses.

The script is played by the tracker emulator (wrist poses) and the glove
emulators (finger poses), so everything still goes through the glove and
hand bridges; nothing here touches the world.  Keyframes are computed from
the scene's seeded start poses (scenes.start_poses), as an operator who sees
the table would place the hand.

cups: the left hand stacks cup_b on cup_a (approach from its +y side, close,
lift, carry over cup_a, lower, open, retreat); the right hand stays home.
film-roll: both hands carry the roll together, palms pressed on its two end
faces (a 9 cm roll is too thick for one RY-H2 to close around): descend beside
the ends, press in, lift, carry it to the target area, lower, let go, retreat.
Other scenes: both hands at home run through the glove gestures.

Grasp geometry (this model's, measured in the world, not a guess):
GRASP_OFFSET puts the palm 5 mm from the cup with the cup at the finger
roots; a cup closed on by a fist sits at HELD_OFFSET from the wrist mount.
"""

from __future__ import annotations

import math

from .build import HOME
from .scenes import CUP_HALF_H, ROLL_HALF_LENGTH, TARGET_CENTER, start_poses

GRASP_OFFSET = (-0.068, 0.053, 0.005)        # left-hand mount minus cup centre, to grasp it
HELD_OFFSET = (0.033, -0.046, -0.003)        # cup centre minus left-hand mount, once grasped
SAFE_Z = 0.96                                # mount height that carries a cup clear of the other
# film roll, both palms on its end faces (measured in the world, 8 of 8 seeds lifted and placed):
PALM_FACE = 0.012        # palm surface from the mount, along the palm normal
ROLL_SQUEEZE = 0.008     # mount targets this far inside the end faces: the soft weld presses the palms on
ROLL_CLEAR = 0.04        # palms this far off the end faces while approaching and after letting go
ROLL_BEHIND = -0.03      # mounts behind the roll's centre along the fingers (palm centres 0.03 m past it)
ROLL_LIFT = 0.12         # carried this high above its resting height
GESTURES = ("flat", "fist", "flat", "pinch", "flat", "spread", "flat", "grasp", "flat")


def _xyzw(wxyz) -> list[float]:
    w, x, y, z = wxyz
    return [x, y, z, w]


def _home(side: str, pose: str = "flat") -> dict:
    pos, quat = HOME[side]
    return {"pos": list(pos), "quat": _xyzw(quat), "pose": pose}


def cups_keyframes(seed: int) -> list[dict]:
    """Left hand stacks cup_b onto cup_a; (t, left, right) keyframes."""
    objects = start_poses("cups", seed)
    ax, ay, az, _ = objects["cup_a"]
    bx, by, bz, _ = objects["cup_b"]
    quat = _xyzw(HOME["left"][1])
    g = [bx + GRASP_OFFSET[0], by + GRASP_OFFSET[1], bz + GRASP_OFFSET[2]]
    place_z = az + 2 * CUP_HALF_H + 0.005 - HELD_OFFSET[2]
    p = [ax - HELD_OFFSET[0], ay - HELD_OFFSET[1], place_z]
    steps = [  # (t, left mount position, glove pose)
        (0.0, list(HOME["left"][0]), "flat"),
        (1.5, [g[0], g[1], SAFE_Z], "flat"),
        (3.0, g, "flat"),
        (3.5, g, "flat"),
        (5.0, g, "fist"),          # close around the cup
        (5.8, g, "fist"),
        (7.3, [g[0], g[1], SAFE_Z], "fist"),   # lift
        (9.3, [p[0], p[1], SAFE_Z], "fist"),   # carry over cup_a
        (10.8, p, "fist"),                     # lower onto it
        (11.3, p, "fist"),
        (12.5, p, "flat"),                     # open
        (13.5, [p[0], p[1], 1.02], "flat"),    # retreat
        (14.5, [p[0], p[1], 1.02], "flat"),
    ]
    return [{"t": t, "left": {"pos": pos, "quat": quat, "pose": pose}, "right": _home("right")}
            for t, pos, pose in steps]


def _yawed(wxyz, yaw: float) -> list[float]:
    """A mount orientation turned about the world z by yaw, as x, y, z, w."""
    w, x, y, z = wxyz
    cw, sw = math.cos(yaw / 2), math.sin(yaw / 2)
    # (cw, 0, 0, sw) * (w, x, y, z)
    return [cw * x - sw * y, cw * y + sw * x, cw * z + sw * w, cw * w - sw * z]


def film_roll_keyframes(seed: int) -> list[dict]:
    """Both hands carry the roll to the target area, palms pressed on its end faces."""
    rx, ry, rz, yaw = start_poses("film-roll", seed)["roll"]
    axis = (-math.sin(yaw), math.cos(yaw))          # the roll's axis in the table plane (+y at yaw 0)
    fwd = (math.cos(yaw), math.sin(yaw))
    quat = {"left": _yawed(HOME["left"][1], yaw), "right": _yawed(HOME["right"][1], yaw)}

    def mounts(cx: float, cy: float, z: float, off: float) -> dict:
        cx, cy = cx + ROLL_BEHIND * fwd[0], cy + ROLL_BEHIND * fwd[1]
        reach = ROLL_HALF_LENGTH + PALM_FACE + off
        return {"left": [cx + axis[0] * reach, cy + axis[1] * reach, z],
                "right": [cx - axis[0] * reach, cy - axis[1] * reach, z]}

    # measured: the roll settles at the mounts' centre, so that centre goes on the target centre
    tx, ty = TARGET_CENTER[0] - ROLL_BEHIND * fwd[0], TARGET_CENTER[1] - ROLL_BEHIND * fwd[1]
    steps = [  # (t, both mounts)
        (0.0, {side: list(HOME[side][0]) for side in ("left", "right")}),
        (2.0, mounts(rx, ry, rz + 0.10, ROLL_CLEAR)),
        (3.0, mounts(rx, ry, rz, ROLL_CLEAR)),
        (4.0, mounts(rx, ry, rz, -ROLL_SQUEEZE)),                 # press in
        (4.5, mounts(rx, ry, rz, -ROLL_SQUEEZE)),
        (6.0, mounts(rx, ry, rz + ROLL_LIFT, -ROLL_SQUEEZE)),     # lift
        (8.0, mounts(tx, ty, rz + ROLL_LIFT, -ROLL_SQUEEZE)),     # carry over the target area
        (9.5, mounts(tx, ty, rz + 0.003, -ROLL_SQUEEZE)),         # lower
        (10.0, mounts(tx, ty, rz + 0.003, -ROLL_SQUEEZE)),
        (11.0, mounts(tx, ty, rz + 0.003, ROLL_CLEAR)),           # let go
        (12.0, mounts(tx, ty, rz + 0.10, ROLL_CLEAR)),            # retreat
        (13.0, mounts(tx, ty, rz + 0.10, ROLL_CLEAR)),
    ]
    return [{"t": t, **{side: {"pos": pos[side], "quat": quat[side] if t > 0 else _xyzw(HOME[side][1]),
                               "pose": "flat"} for side in ("left", "right")}} for t, pos in steps]


def gesture_keyframes(repeats: int = 3) -> list[dict]:
    """Both hands at home, cycling the glove gestures `repeats` times (1.5 s per change, 0.5 s hold)."""
    frames, t = [], 0.0
    for pose in GESTURES * repeats:
        frames.append({"t": t, "left": _home("left", pose), "right": _home("right", pose)})
        frames.append({"t": t + 0.5, "left": _home("left", pose), "right": _home("right", pose)})
        t += 2.0
    return frames


def keyframes(scene: str, seed: int) -> list[dict]:
    """The operator script of a scene."""
    if scene == "cups":
        return cups_keyframes(seed)
    return film_roll_keyframes(seed) if scene == "film-roll" else gesture_keyframes()


def script_length_s(frames: list[dict]) -> float:
    return float(frames[-1]["t"])
