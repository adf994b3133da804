"""The robot's arms in the world: with `cdf sim --arms` the world is the arm driver.

It stands where the lab's arm driver stands on the robot PC (the arm teleop
runs `--backend zenoh` and cannot tell): each side follows
arm/{side}/command (single producer: that side's arm teleop) with the
emulated driver's joint model (arm_teleop.emulator.kinematic.KinematicJoints:
never faster, never outside the robot file's limits), in simulated time, and
the world's stiff arm is set to the result (World.set_arm).  arm/{side}/state
carries those joints and the end-effector pose from the world's own
kinematics, in robot_base; the lift likewise from lift/both/command.  Before
a first command an arm holds its home, like a driver that was just powered.
"""

from __future__ import annotations

import numpy as np

from arm_teleop.emulator.kinematic import STATE_HZ, arm_joints, command_fits, lift_joints
from cdf_fabric.messages import ArmCommand, ArmState, LiftState
from cdf_fabric.node import Node
from cdf_fabric.pubsub import Latest
from cdf_fabric.robots import RobotSpec
from cdf_fabric.streams import ARM_COMMAND, ARM_STATE, LIFT_COMMAND, LIFT_STATE
from cdf_fabric.transforms import matrix_to_quat

from .build import ROBOT_BASE
from .world import World


class SimArms:
    """Every arm of the world's robot (and its lift) behind the arm command/state keys."""

    def __init__(self, node: Node, world: World, robot: RobotSpec):
        self.node, self.world, self.robot = node, world, robot
        self.joints = {side: arm_joints(arm) for side, arm in robot.arms.items()}
        self.commands = {side: Latest() for side in robot.arms}
        self.state_pubs = {side: node.publisher(ARM_STATE, side) for side in robot.arms}
        for side in robot.arms:
            node.subscribe(ARM_COMMAND.key(side), lambda m, k, t, s=side: self._on_command(s, m, k, t),
                           spec=ARM_COMMAND, single_producer=True)
        lift = robot.lift
        self.lift = lift_joints(lift) if lift else None
        self.lift_cmd = Latest()
        self.lift_pub = node.publisher(LIFT_STATE, "both") if lift else None
        if lift:      # one writer: the arm teleop of the robot file's commanded_by side
            node.subscribe(LIFT_COMMAND.key("both"), self.lift_cmd, spec=LIFT_COMMAND, single_producer=True)
        self.last_src: dict[str, int] = {}
        self.next_state = 0.0

    def _on_command(self, side: str, msg: ArmCommand, key: str, recv_ns: int) -> None:
        if not command_fits(self.robot, side, msg):
            self.node.counters["command_wrong_robot"] += 1      # another robot's joints are never applied
            return
        self.commands[side](msg, key, recv_ns)

    def step(self, dt: float) -> None:
        """Move every arm towards its newest command by `dt` simulated seconds and pose the world's arms."""
        if dt <= 0:
            return
        for side, joints in self.joints.items():
            cmd = self.commands[side].get()
            if cmd is not None:
                joints.set_target(cmd.msg.joints)
                self.last_src[side] = cmd.msg.src_ns
            joints.step(dt)
            self.world.set_arm(side, joints.q)
        if self.lift is not None:
            lc = self.lift_cmd.get()
            if lc is not None:
                self.lift.set_target([lc.msg.position])
            self.lift.step(dt)
            self.world.set_lift(float(self.lift.q[0]))

    def publish(self, wall: float) -> None:
        """arm/{side}/state (and lift/both/state) at STATE_HZ of wall time."""
        if wall < self.next_state:
            return
        self.next_state = wall + 1.0 / STATE_HZ
        data = self.world.data
        base = np.asarray(ROBOT_BASE)
        for side, joints in self.joints.items():
            site = self.world.arms[side].site
            rot = data.site_xmat[site].reshape(3, 3)
            extra = {"src_ns": self.last_src[side]} if side in self.last_src else {}
            self.state_pubs[side].put(ArmState(robot=self.robot.name, joints=joints.q.tolist(),
                                               velocity=joints.v.tolist(), ee_pos=(data.site_xpos[site] - base).tolist(),
                                               ee_quat=matrix_to_quat(rot).tolist(), fault="", **extra))
        if self.lift_pub is not None:
            self.lift_pub.put(LiftState(position=float(self.lift.q[0]), velocity=float(self.lift.v[0])))

