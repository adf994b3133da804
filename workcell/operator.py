"""The scripted operator of the sim scenes: keyframed wrist poses and glove poses.

The script is played by the tracker emulator (wrist poses) and the glove
emulators (finger poses), so everything still goes through the glove and
hand bridges; nothing here touches the world.  Keyframes are computed from
the scene's seeded start poses (scenes.start_poses), as an operator who sees
the table would place the hand.

cups: the left hand stacks cup_b on cup_a (approach from its +y side, close,
lift, carry over cup_a, lower, open, retreat); the right hand stays home.
Other scenes: both hands at home run through the glove gestures (the
film-roll transfer has no scripted grasp yet).

Grasp geometry (this model's, measured in the world, not a guess):
GRASP_OFFSET puts the palm 5 mm from the cup with the cup at the finger
roots; a cup closed on by a fist sits at HELD_OFFSET from the wrist mount.
"""

from __future__ import annotations

from .build import HOME
from .scenes import CUP_HALF_H, start_poses

GRASP_OFFSET = (-0.068, 0.053, 0.005)        # left-hand mount minus cup centre, to grasp it
HELD_OFFSET = (0.033, -0.046, -0.003)        # cup centre minus left-hand mount, once grasped
SAFE_Z = 0.96                                # mount height that carries a cup clear of the other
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
    return cups_keyframes(seed) if scene == "cups" else gesture_keyframes()


def script_length_s(frames: list[dict]) -> float:
    return float(frames[-1]["t"])
