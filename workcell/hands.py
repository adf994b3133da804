"""What the world needs to know about a simulated hand's motors: one row per motor.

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

AMP_PER_NEWTON = 0.065      # the paper: 1 N = 65 mA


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
SIM_HANDS = {"ry-h2": RY_H2}
