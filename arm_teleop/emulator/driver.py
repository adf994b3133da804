"""The emulated arm driver: node `arm/{side}` that follows `arm/{side}/command`.

It stands where the lab's arm driver stands on the robot PC: it subscribes to
joint commands, moves a kinematic arm within the robot file's limits (never
faster, never outside the joint ranges), and publishes `arm/{side}/state` with
the joints and the end-effector pose from MuJoCo's own kinematics. Without a
command for `hold_after_s` it simply holds where it is, like a real position
controller. If it drives the lift it also follows `lift/both/command` and
publishes `lift/both/state`.
"""

from __future__ import annotations

import logging
import threading

from cdf_fabric.messages import ArmCommand, ArmState, LiftState
from cdf_fabric.node import Node, NodeIdentity, config_hash
from cdf_fabric.pubsub import Latest
from cdf_fabric.robots import RobotSpec
from cdf_fabric.session import ZenohConfig
from cdf_fabric.streams import ARM_COMMAND, ARM_STATE, LIFT_COMMAND, LIFT_STATE
from cdf_fabric.transforms import matrix_to_quat

from .kinematic import STATE_HZ, ForwardKinematics, arm_joints, command_fits, lift_joints

log = logging.getLogger(__name__)
STEP_HZ = 200.0
STATE_EVERY = round(STEP_HZ / STATE_HZ)


class EmulatedArm:
    """Kinematic arm (and optionally the lift) behind the command/state keys of one side."""

    def __init__(self, node: Node, robot: RobotSpec, side: str, drive_lift: bool):
        self.node, self.robot, self.side = node, robot, side
        self.arm = robot.arm(side)
        self.joints = arm_joints(self.arm)
        lift = robot.lift
        self.fk = ForwardKinematics(str(robot.model_path), self.arm.joints, self.arm.ee_site,
                                    {lift.joint: lift.home} if lift else {})
        self.commands = Latest()
        self.lift_cmd = Latest()
        self.lift = lift_joints(lift) if drive_lift and lift else None
        self.state_pub = node.publisher(ARM_STATE, side)
        self.lift_pub = node.publisher(LIFT_STATE, side) if self.lift else None
        node.subscribe(ARM_COMMAND.key(side), self._on_command, spec=ARM_COMMAND)
        if self.lift:
            node.subscribe(LIFT_COMMAND.key(side), self.lift_cmd, spec=LIFT_COMMAND)
        self.cycle = 0
        self.last_seq: int | None = None

    def _on_command(self, msg: ArmCommand, key: str, recv_ns: int) -> None:
        if not command_fits(self.robot, self.side, msg):
            self.node.counters["command_wrong_robot"] += 1
            return
        self.commands(msg, key, recv_ns)

    def step(self) -> None:
        dt = 1.0 / STEP_HZ
        cmd = self.commands.get()
        if cmd is not None and cmd.msg.seq != self.last_seq:
            self.last_seq = cmd.msg.seq
            self.joints.set_target(cmd.msg.joints)
        self.joints.step(dt)
        if self.lift is not None:
            lc = self.lift_cmd.get()
            if lc is not None:
                self.lift.set_target([lc.msg.position])
            self.lift.step(dt)
            self.fk.set_fixed(self.robot.lift.joint, float(self.lift.q[0]))
        self.cycle += 1
        if self.cycle % STATE_EVERY:
            return
        pos, rot = self.fk.ee(self.joints.q)
        src_ns = cmd.msg.src_ns if cmd is not None else None
        extra = {"src_ns": src_ns} if src_ns is not None else {}
        self.state_pub.put(ArmState(robot=self.robot.name, joints=self.joints.q.tolist(),
                                    velocity=self.joints.v.tolist(), ee_pos=pos.tolist(),
                                    ee_quat=matrix_to_quat(rot).tolist(), fault="", **extra))
        if self.lift_pub is not None:
            self.lift_pub.put(LiftState(position=float(self.lift.q[0]), velocity=float(self.lift.v[0])))


def run_emulated_arm(robot: RobotSpec, side: str, zenoh_cfg: ZenohConfig, drive_lift: bool,
                     stop: threading.Event | None = None, handle_signals: bool = True,
                     ready: threading.Event | None = None) -> int:
    """Run the emulated driver until stopped (SIGINT/SIGTERM or `stop`)."""
    digest = config_hash({"robot": robot.name, "side": side, "lift": drive_lift})
    with Node(NodeIdentity("arm", side), zenoh_cfg, digest, handle_signals=handle_signals) as node:
        if stop is not None:
            threading.Thread(target=lambda: (stop.wait(), node.stop.set()), daemon=True).start()
        arm = EmulatedArm(node, robot, side, drive_lift)
        if handle_signals:
            print(f"emulated arm {side}: running ({robot.name}{', lift' if arm.lift else ''})", flush=True)
        if ready is not None:
            ready.set()
        node.run_loop(STEP_HZ, arm.step)
    return 0


class EmulatedArmDriver:
    """The emulated driver on its own session and thread, for `cdf arm --backend emulated`."""

    def __init__(self, robot: RobotSpec, side: str, zenoh_cfg: ZenohConfig, drive_lift: bool):
        self._stop = threading.Event()
        self._ready = threading.Event()
        self._thread = threading.Thread(
            target=run_emulated_arm, name=f"emulated-arm-{side}", daemon=True,
            kwargs=dict(robot=robot, side=side, zenoh_cfg=zenoh_cfg, drive_lift=drive_lift,
                        stop=self._stop, handle_signals=False, ready=self._ready))

    def start(self, timeout_s: float = 10.0) -> None:
        self._thread.start()
        if not self._ready.wait(timeout_s):
            raise RuntimeError("emulated arm driver did not start")

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=3.0)
