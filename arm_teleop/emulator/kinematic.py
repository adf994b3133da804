"""A kinematic arm: joints follow their targets within velocity and acceleration limits.

This is the emulated robot, written independently of the teleop node's IK: it
only knows joint limits, and computes its own end-effector pose with MuJoCo's
forward kinematics on the robot model.
"""

from __future__ import annotations

import mujoco
import numpy as np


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
        for name, value in fixed.items():
            self.data.qpos[self.model.joint(name).qposadr[0]] = value
        self.site = self.model.site(ee_site).id

    def set_fixed(self, name: str, value: float) -> None:
        self.data.qpos[self.model.joint(name).qposadr[0]] = value

    def ee(self, q) -> tuple[np.ndarray, np.ndarray]:
        self.data.qpos[self.qadr] = q
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.site_xpos[self.site].copy(), self.data.site_xmat[self.site].reshape(3, 3).copy()
