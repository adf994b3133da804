"""Differential inverse kinematics for one arm, with mink on the robot's MuJoCo model.

mink (a maintained IK library built on MuJoCo) solves, each cycle, a small QP
for the joint velocity that best moves the end-effector site towards its
target, subject to the model's joint ranges (`ConfigurationLimit`) and the
robot file's velocity limits (`VelocityLimit`); Levenberg-Marquardt damping on
the frame task keeps the step bounded near singularities and for unreachable
targets. The other arm and the lift are frozen (equality constraints), so one
node only ever moves its own arm. On top of the QP this module bounds the
acceleration (change of velocity per cycle) and clips the result to the
joint ranges, so a single cycle can never step further than the limits allow.
"""

from __future__ import annotations

from dataclasses import dataclass

import mink
import mujoco
import numpy as np

from cdf_fabric.robots import RobotSpec


@dataclass(frozen=True)
class IKConfig:
    """Weights and damping of the IK problem."""

    position_cost: float = 1.0          # per metre of error
    orientation_cost: float = 0.5       # per radian of error
    posture_cost: float = 1e-3          # pull towards home in the null space
    lm_damping: float = 1.0             # frame-task LM damping (singularities, unreachable targets)
    solver_damping: float = 1e-3        # damping on every joint velocity
    solver: str = "daqp"


class ArmIK:
    """One arm's IK: current joints + target pose -> next joints, within every limit."""

    def __init__(self, robot: RobotSpec, side: str, config: IKConfig = IKConfig()):
        self.robot = robot
        self.arm = robot.arm(side)
        self.config = config
        self.model = mujoco.MjModel.from_xml_path(str(robot.model_path))
        self.configuration = mink.Configuration(self.model)
        self.qadr = np.array([self.model.joint(j).qposadr[0] for j in self.arm.joints])
        self.dofadr = np.array([self.model.joint(j).dofadr[0] for j in self.arm.joints])
        self.lower = np.array(self.arm.lower)
        self.upper = np.array(self.arm.upper)
        self.vmax = np.array(self.arm.max_velocity)
        self.amax = np.array(self.arm.max_acceleration)
        self.q_full = self.model.qpos0.copy()
        if robot.lift is not None:
            self.q_full[self.model.joint(robot.lift.joint).qposadr[0]] = robot.lift.home
        for other in robot.arms.values():
            for j, h in zip(other.joints, other.home, strict=True):
                self.q_full[self.model.joint(j).qposadr[0]] = h
        frozen = sorted(set(range(self.model.nv)) - set(self.dofadr.tolist()))
        self.frame_task = mink.FrameTask(self.arm.ee_site, "site", position_cost=config.position_cost,
                                         orientation_cost=config.orientation_cost, lm_damping=config.lm_damping)
        self.posture_task = mink.PostureTask(self.model, cost=config.posture_cost)
        self.posture_task.set_target(self.q_full.copy())
        self.limits = [mink.ConfigurationLimit(self.model),
                       mink.VelocityLimit(self.model, dict(zip(self.arm.joints, self.vmax, strict=True)))]
        self.constraints = [mink.DofFreezingTask(self.model, frozen)] if frozen else []

    def set_lift(self, height: float) -> None:
        """The lift height the arm hangs from (it moves the whole arm in robot_base)."""
        if self.robot.lift is not None:
            self.q_full[self.model.joint(self.robot.lift.joint).qposadr[0]] = height

    def forward(self, q_arm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """End-effector position (m) and rotation matrix in robot_base for these arm joints."""
        q = self.q_full.copy()
        q[self.qadr] = q_arm
        self.configuration.update(q)
        pose = self.configuration.get_transform_frame_to_world(self.arm.ee_site, "site")
        return pose.translation().copy(), pose.rotation().as_matrix().copy()

    def step(self, q_arm: np.ndarray, v_prev: np.ndarray, target_pos: np.ndarray, target_rot: np.ndarray,
             dt: float) -> tuple[np.ndarray, np.ndarray]:
        """One bounded IK step from `q_arm` (moving at `v_prev`) towards the target pose.

        Returns (next joints, joint velocity used). The velocity respects the
        velocity limits, changes by at most max_acceleration * dt from
        `v_prev`, and the next joints stay inside the joint ranges.
        """
        q = self.q_full.copy()
        q[self.qadr] = np.clip(q_arm, self.lower, self.upper)
        self.configuration.update(q)
        target = mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(target_rot), target_pos)
        self.frame_task.set_target(target)
        try:
            v_full = mink.solve_ik(self.configuration, [self.frame_task, self.posture_task], dt,
                                   self.config.solver, damping=self.config.solver_damping,
                                   limits=self.limits, constraints=self.constraints)
            v = np.asarray(v_full)[self.dofadr]
        except mink.NoSolutionFound:
            v = np.zeros(len(self.dofadr))
        if not np.all(np.isfinite(v)):
            v = np.zeros(len(self.dofadr))
        dv = self.amax * dt
        v = np.clip(v, v_prev - dv, v_prev + dv)
        v = np.clip(v, -self.vmax, self.vmax)
        q_next = np.clip(q[self.qadr] + v * dt, self.lower, self.upper)
        return q_next, (q_next - q[self.qadr]) / dt


def rotation_error(r_a: np.ndarray, r_b: np.ndarray) -> float:
    """Angle (rad) of the rotation between two rotation matrices."""
    cos = (np.trace(r_a.T @ r_b) - 1.0) / 2.0
    return float(np.arccos(np.clip(cos, -1.0, 1.0)))
