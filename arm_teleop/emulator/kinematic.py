"""A kinematic arm: joints follow their targets within velocity and acceleration limits.

This is the emulated robot, written independently of the teleop node's IK: it
only knows joint limits, and computes its own end-effector pose with MuJoCo's
forward kinematics on the robot model.
"""

from __future__ import annotations

import mujoco
import numpy as np

STATE_HZ = 100.0              # an emulated arm (and lift) publishes its measured state this often
LIFT_ACCEL_PER_VEL = 5.0      # an emulated lift accelerates at most 5 x its velocity limit per second


class KinematicJoints:
    """Joints that move towards targets with bounded velocity and acceleration (braking in time)."""

    def __init__(self, home, lower, upper, vmax, amax):
        self.q = np.array(home, float)
        self.v = np.zeros_like(self.q)
        self.target = self.q.copy()
        self.lower, self.upper = np.array(lower, float), np.array(upper, float)
        self.vmax, self.amax = np.array(vmax, float), np.array(amax, float)

    def set_target(self, target) -> None:
        self.target = np.clip(np.asarray(target, float), self.lower, self.upper)

    def step(self, dt: float) -> None:
        if not self.v.any() and np.array_equal(self.target, self.q):
            return                      # at rest on its target: nothing moves (most cycles of a held arm)
        error = self.target - self.q
        # fastest speed from which the joint can still stop at the target
        v_stop = np.sqrt(2.0 * self.amax * np.abs(error))
        v_des = np.sign(error) * np.minimum.reduce([self.vmax, v_stop, np.abs(error) / dt])
        dv = self.amax * dt
        self.v = np.clip(v_des, self.v - dv, self.v + dv)
        self.q = np.clip(self.q + self.v * dt, self.lower, self.upper)


class ForwardKinematics:
    """End-effector pose of the robot model from joint values (MuJoCo's own kinematics)."""

    def __init__(self, model_path: str, joint_names, ee_site: str, fixed: dict[str, float]):
        self.model = mujoco.MjModel.from_xml_path(model_path)
        self.data = mujoco.MjData(self.model)
        self.qadr = [self.model.joint(j).qposadr[0] for j in joint_names]
        self.fixed_adr = {name: int(self.model.joint(name).qposadr[0]) for name in fixed}
        for name, value in fixed.items():
            self.data.qpos[self.fixed_adr[name]] = value
        self.site = self.model.site(ee_site).id

    def set_fixed(self, name: str, value: float) -> None:
        """Set a joint that is not the arm's (the lift), given when this was made."""
        self.data.qpos[self.fixed_adr[name]] = value

    def ee(self, q) -> tuple[np.ndarray, np.ndarray]:
        self.data.qpos[self.qadr] = q
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.site_xpos[self.site].copy(), self.data.site_xmat[self.site].reshape(3, 3).copy()


def arm_joints(arm) -> KinematicJoints:
    """An emulated arm at its home, within a robot file arm's limits (cdf_fabric.robots.ArmSpec)."""
    return KinematicJoints(arm.home, arm.lower, arm.upper, arm.max_velocity, arm.max_acceleration)


def lift_joints(lift) -> KinematicJoints:
    """An emulated lift at its home height (cdf_fabric.robots.LiftSpec)."""
    return KinematicJoints([lift.home], [lift.lower], [lift.upper], [lift.max_velocity],
                           [lift.max_velocity * LIFT_ACCEL_PER_VEL])


def command_fits(robot, side: str, msg) -> bool:
    """An arm command an emulated arm of `robot` applies: its robot's name and its arm's joint count."""
    return msg.robot == robot.name and len(msg.joints) == len(robot.arm(side).joints)
