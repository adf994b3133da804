"""What the world needs to know about a simulated hand: one row per motor (RY-H2) or per joint (Shadow).

The stroke of each motor is its actuator's control range in the model file
(one place); this table adds what the file cannot say: the lever that turns
an actuator torque into a fingertip force, and so into a motor current.

Current map (documented in docs/sim.md): the paper's figure, 1 N of fingertip
force = 65 mA of motor current, applied to the force the actuator torque
would produce at the fingertip:

    current [A] = torque [N m] / lever [m] * 0.065 [A/N]

so a finger pressing on a cup reads the current the real hand's bridge
turns back into newtons with the same 65 mA per N.  The lever of a long
finger is its length from MCP to tip (proximal + distal link); the thumb's
motors use the thumb's length.  ASSUMED, like the link lengths.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SimMotor:
    """One motor of a simulated hand: its actuator in the model and its torque-to-force lever."""

    actuator: str            # actuator name in the hand model file (prefixed with the side in a scene)
    lever_m: float           # fingertip distance from the driven joint
    links: tuple[str, ...]   # bodies whose contacts load this motor (for the contact force field)


RY_H2 = (
    SimMotor("m1", 0.090, ("thumb_base",)),
    SimMotor("m2", 0.075, ("thumb_prox", "thumb_dist")),
    SimMotor("m3", 0.085, ("index_prox", "index_dist")),
    SimMotor("m4", 0.091, ("middle_prox", "middle_dist")),
    SimMotor("m5", 0.085, ("ring_prox", "ring_dist")),
    SimMotor("m6", 0.072, ("pinky_prox", "pinky_dist")),
)
# RY-H1: per finger (thumb..pinky) the two motors of the differential pair (tendons swing/2 + prox and
# -swing/2 + prox) load the whole finger; the distal motor (PIP, DIP coupled) its two outer links.
_RY_H1_LEVER = {"thumb": 0.098, "index": 0.092, "middle": 0.098, "ring": 0.092, "pinky": 0.078}
RY_H1 = tuple(
    motor
    for i, f in enumerate(("thumb", "index", "middle", "ring", "pinky"))
    for motor in (SimMotor(f"m{3 * i + 1}", _RY_H1_LEVER[f], (f"{f}_prox", f"{f}_mid", f"{f}_dist")),
                  SimMotor(f"m{3 * i + 2}", _RY_H1_LEVER[f], (f"{f}_prox", f"{f}_mid", f"{f}_dist")),
                  SimMotor(f"m{3 * i + 3}", _RY_H1_LEVER[f] * 0.5, (f"{f}_mid", f"{f}_dist"))))
SIM_HANDS = {"ry-h2": RY_H2, "ry-h1": RY_H1}


@dataclass(frozen=True)
class SimJoint:
    """One joint of a joint-servo hand (the Shadow-class model): one row of its sim/{side}/hand/* arrays.

    A coupled pair (J1, J2) shares its tendon's actuator (J0): the world drives
    the pair's summed target and measures each joint on its own.
    """

    joint: str               # joint name in the model file (prefixed with the side in a scene)
    actuator: str            # the actuator driving it
    lever_m: float           # fingertip distance from the joint (for the current map)
    link: str                # the body this joint moves; contacts on it load this row


def _shadow_rows() -> tuple[SimJoint, ...]:
    rows = [SimJoint("WRJ2", "A_WRJ2", 0.190, "carpals"), SimJoint("WRJ1", "A_WRJ1", 0.180, "palm")]
    for f, name in (("FF", "ff"), ("MF", "mf"), ("RF", "rf"), ("LF", "lf")):
        length = (0.040, 0.022, 0.024) if f == "LF" else (0.045, 0.025, 0.026)
        if f == "LF":
            rows.append(SimJoint("LFJ5", "A_LFJ5", 0.060 + sum(length), "lf_metacarpal"))
        rows += [SimJoint(f"{f}J4", f"A_{f}J4", sum(length), f"{name}_proximal"),
                 SimJoint(f"{f}J3", f"A_{f}J3", sum(length), f"{name}_proximal"),
                 SimJoint(f"{f}J2", f"A_{f}J0", sum(length[1:]), f"{name}_middle"),
                 SimJoint(f"{f}J1", f"A_{f}J0", length[2], f"{name}_distal")]
    rows += [SimJoint("THJ5", "A_THJ5", 0.098, "th_proximal"), SimJoint("THJ4", "A_THJ4", 0.098, "th_proximal"),
             SimJoint("THJ3", "A_THJ3", 0.060, "th_middle"), SimJoint("THJ2", "A_THJ2", 0.060, "th_middle"),
             SimJoint("THJ1", "A_THJ1", 0.028, "th_distal")]
    return tuple(rows)


# Rows in the hand registry's joint order (cdf_fabric.hands SHADOW_JOINTS; a test checks they agree).
SHADOW = _shadow_rows()
JOINT_HANDS = {"shadow": SHADOW}
