"""`cdf arm --side S --robot FILE`: the arm teleop node (identity `arm_teleop/{side}`).

Wrist poses (`tracker/{side}/pose`, robot_base) drive the arm's end effector
through the clutch and mink IK; joint targets go out on `arm/{side}/command`,
one per tracker sample (and a hold command at the keepalive rate while no
fresh pose arrives). The arm's measured state comes back on `arm/{side}/state`
from whatever drives it: the emulated driver (`--backend emulated`, started on
its own session in this process) or the lab's driver on the robot PC
(`--backend zenoh`). The node is the only writer of its clutch state: it
serves `teleop/{side}/clutch` (action=engage|release|status) and publishes
`teleop/{side}/clutch/state`. It starts released, and releases by itself on
a stale or invalid pose, a lost arm state or an arm fault.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from cdf_fabric.control import ControlError, query_params
from cdf_fabric.lag import MAX_QUEUE_S, QueueingDelay
from cdf_fabric.messages import ArmCommand, ClutchState, LiftCommand, TrackerPose
from cdf_fabric.node import Node, NodeIdentity, config_hash
from cdf_fabric.pubsub import Latest
from cdf_fabric.robots import RobotSpec, load_robot
from cdf_fabric.session import ZenohConfig
from cdf_fabric.streams import ARM_COMMAND, ARM_STATE, CLUTCH_QUERY, CLUTCH_STATE, LIFT_COMMAND, TRACKER_POSE
from cdf_fabric.transforms import matrix_to_quat, quat_to_matrix

from .clutch import Clutch, MappingConfig, clamp_to_box
from .ik import ArmIK, IKConfig

log = logging.getLogger(__name__)
CALIBRATED_FRAME = "robot_base"


@dataclass
class ArmTeleopConfig:
    side: str
    robot_file: str
    backend: str = "emulated"                 # emulated | zenoh
    mapping: MappingConfig = field(default_factory=MappingConfig)
    ik: IKConfig = field(default_factory=IKConfig)
    pose_timeout_s: float = 0.1               # an older (or invalid) wrist pose releases the clutch
    state_timeout_s: float = 0.5              # no arm state this long: release, hold
    keepalive_hz: float = 50.0                # hold commands while no pose arrives
    allow_uncalibrated: bool = False          # accept poses not in robot_base (demo only)


class ArmTeleop:
    """Pose samples -> clutch -> IK -> arm commands, on a worker thread (never in a callback)."""

    def __init__(self, cfg: ArmTeleopConfig, node: Node, robot: RobotSpec):
        self.cfg, self.node, self.robot = cfg, node, robot
        self.arm = robot.arm(cfg.side)
        self.ik = ArmIK(robot, cfg.side, cfg.ik)
        self.clutch = Clutch(cfg.mapping)
        self.lock = threading.Lock()            # clutch + commanded joints (worker vs queryable)
        self.poses: queue.Queue[tuple[TrackerPose, int]] = queue.Queue(maxsize=4)
        self._pose_queueing = QueueingDelay()
        self.queries: queue.Queue = queue.Queue(maxsize=16)      # clutch queries, answered by the worker
        self.state = Latest()
        self.q_cmd: np.ndarray | None = None    # last commanded joints (None until the arm state is known)
        self.v_cmd = np.zeros(len(self.arm.joints))
        self.last_pose: tuple[TrackerPose, int] | None = None
        self.lift_owner = robot.lift is not None and robot.lift.commanded_by == cfg.side
        self.lift_target = robot.lift.home if robot.lift else 0.0
        self.lift_cmd = self.lift_target
        self.ik_ms: list[float] = []
        self.cmd_pub = node.publisher(ARM_COMMAND, cfg.side)
        self.clutch_pub = node.publisher(CLUTCH_STATE, cfg.side)
        self.lift_pub = node.publisher(LIFT_COMMAND, cfg.side) if self.lift_owner else None
        # one wrist-pose producer (the tracker, or a `cdf replay --force` in its place), never two mixed
        node.subscribe(TRACKER_POSE.key(cfg.side), self._on_pose, spec=TRACKER_POSE, single_producer=True)
        node.subscribe(ARM_STATE.key(cfg.side), self.state, spec=ARM_STATE)

    # callbacks: hand over, never block -----------------------------------
    def _on_pose(self, msg: TrackerPose, key: str, recv_ns: int) -> None:
        queued_s = self._pose_queueing.observe(msg.pid, msg.seq, msg.pub_ns, recv_ns, time.monotonic())
        if queued_s > MAX_QUEUE_S:
            # it waited on the way (cdf_fabric.lag): its age is its queueing delay, so it reads stale
            self.node.counters["late_poses"] += 1
            recv_ns -= int(queued_s * 1e9)
        try:
            self.poses.put_nowait((msg, recv_ns))
        except queue.Full:
            try:
                self.poses.get_nowait()
                self.node.counters["pose_superseded"] += 1
            except queue.Empty:
                pass
            self.poses.put_nowait((msg, recv_ns))

    def _on_query(self, query) -> None:
        try:
            self.queries.put_nowait(query)
        except queue.Full:
            self.node.counters["clutch_queries_refused"] += 1
            query.reply(query.key_expr, b"error: busy")

    def _answer_queries(self) -> None:
        while True:
            try:
                query = self.queries.get_nowait()
            except queue.Empty:
                return
            try:
                text = self.on_clutch_query(query_params(query))
            except ControlError as exc:
                text = f"error: {exc}"
            try:
                query.reply(query.key_expr, text.encode())
            except Exception as exc:  # the asker may have timed out and gone
                log.debug("clutch reply not sent: %s", exc)
            finally:
                query.drop()

    # clutch --------------------------------------------------------------
    def pose_problem(self, now_ns: int) -> str | None:
        """Why the newest pose cannot drive the arm (a clutch reason), or None."""
        if self.last_pose is None:
            return "stale_pose"
        pose, recv_ns = self.last_pose
        if (now_ns - recv_ns) / 1e9 > self.cfg.pose_timeout_s:
            return "stale_pose"
        if not pose.valid:
            return "invalid_pose"
        if pose.frame != CALIBRATED_FRAME and not self.cfg.allow_uncalibrated:
            return "uncalibrated"
        return None

    def arm_problem(self) -> str | None:
        state = self.state.get(self.cfg.state_timeout_s)
        if state is None or self.q_cmd is None:
            return "no_arm_state"
        if state.msg.fault:
            return "arm_fault"
        return None

    def engage(self) -> tuple[bool, str]:
        with self.lock:
            problem = self.arm_problem() or self.pose_problem(time.time_ns())
            if problem is not None:
                return False, f"cannot engage: {problem}"
            if self.clutch.engaged:
                return True, "engaged"
            pose = self.last_pose[0]
            ee_pos, ee_rot = self.ik.forward(self.q_cmd)      # the commanded pose: no jump
            self.clutch.engage(pose.position, quat_to_matrix(pose.quat), ee_pos, ee_rot)
            self.v_cmd[:] = 0.0
        self.publish_clutch()
        log.warning("arm %s: clutch ENGAGED", self.cfg.side)
        return True, "engaged"

    def release(self, reason: str) -> bool:
        with self.lock:
            changed = self.clutch.release(reason)
            if changed:
                self.v_cmd[:] = 0.0
        if changed:
            self.node.counters[f"clutch_release_{reason}"] += 1
            self.publish_clutch()
            log.warning("arm %s: clutch released (%s): holding", self.cfg.side, reason)
        return changed

    def publish_clutch(self) -> None:
        self.clutch_pub.put(ClutchState(engaged=self.clutch.engaged, reason=self.clutch.reason,
                                        changed_ns=self.clutch.changed_ns))

    def on_clutch_query(self, params: dict[str, str]) -> str:
        action = params.get("action", "status")
        if action == "engage":
            ok, text = self.engage()
            return text if ok else f"error: {text}"
        if action == "release":
            self.release("operator")
            return "released"
        if action == "lift" and self.lift_owner:
            try:
                height = float(params.get("height", "nan"))
            except ValueError:
                height = float("nan")
            lift = self.robot.lift
            if not lift.lower <= height <= lift.upper:
                return f"error: height must be a number in [{lift.lower}, {lift.upper}] m"
            self.lift_target = height
            return f"lift target {height:.3f} m"
        if action != "status":
            return "error: action must be engage, release, status (or lift with height=M on the lift's node)"
        return f"{'engaged' if self.clutch.engaged else 'released'} ({self.clutch.reason})"

    # worker --------------------------------------------------------------
    def step(self, fresh: tuple[TrackerPose, int] | None, dt: float) -> None:
        """One command: IK towards the clutch target while engaged, else hold."""
        if fresh is not None:
            self.last_pose = fresh
        state = self.state.get(self.cfg.state_timeout_s)
        if self.q_cmd is None:
            if state is None:
                return                       # nothing is commanded before the arm's position is known
            if len(state.msg.joints) != len(self.arm.joints):
                self.node.counters["arm_state_wrong_length"] += 1
                return
            self.q_cmd = np.array(state.msg.joints, float)
            self.ik.set_lift(self.lift_cmd)
        problem = self.arm_problem() or (self.pose_problem(time.time_ns()) if self.clutch.engaged else None)
        if problem is not None and self.clutch.engaged:
            self.release(problem)
        clamped = False
        with self.lock:
            if self.clutch.engaged and fresh is not None:
                pose = fresh[0]
                target_pos, target_rot = self.clutch.target(pose.position, quat_to_matrix(pose.quat))
                target_pos, clamped = clamp_to_box(target_pos, self.arm.workspace_min, self.arm.workspace_max)
                t0 = time.perf_counter()
                self.q_cmd, self.v_cmd = self.ik.step(self.q_cmd, self.v_cmd, target_pos, target_rot, dt)
                self.ik_ms.append((time.perf_counter() - t0) * 1e3)
                if clamped:
                    self.node.counters["workspace_clamped"] += 1
            else:
                self.v_cmd[:] = 0.0
                target_pos, target_rot = self.ik.forward(self.q_cmd)
            src_ns = fresh[0].src_ns if fresh is not None else time.time_ns()
            cmd = ArmCommand(robot=self.robot.name, joints=self.q_cmd.tolist(), velocity=self.v_cmd.tolist(),
                             engaged=self.clutch.engaged, target_pos=np.asarray(target_pos).tolist(),
                             target_quat=matrix_to_quat(target_rot).tolist(), clamped=clamped, src_ns=src_ns)
        self.cmd_pub.put(cmd)
        self.node.counters["commands"] += 1
        if self.lift_pub is not None:
            step = self.robot.lift.max_velocity * dt
            self.lift_cmd += float(np.clip(self.lift_target - self.lift_cmd, -step, step))
            self.ik.set_lift(self.lift_cmd)
            self.lift_pub.put(LiftCommand(position=self.lift_cmd, src_ns=src_ns))

    def run(self) -> None:
        period = 1.0 / self.cfg.keepalive_hz
        last = time.monotonic()
        while not self.node.stop.is_set():
            try:
                fresh = self.poses.get(timeout=period)
            except queue.Empty:
                fresh = None
            now = time.monotonic()
            dt = min(max(now - last, 1e-3), 0.05)     # bounded step whatever the gap
            last = now
            self._answer_queries()
            self.step(fresh, dt)
            self.node.beat()

    def stats(self) -> dict[str, float]:
        recent = self.ik_ms[-500:]
        self.ik_ms = recent
        return {"ik_ms_median": float(np.median(recent)) if recent else 0.0,
                "ik_ms_max": float(max(recent)) if recent else 0.0}


def run_arm_teleop(cfg: ArmTeleopConfig, zenoh_cfg: ZenohConfig) -> int:
    """Run the arm teleop node until SIGINT/SIGTERM; the clutch is released at start and shutdown."""
    robot = load_robot(cfg.robot_file)
    robot.arm(cfg.side)
    digest = config_hash({"side": cfg.side, "robot": robot.name, "backend": cfg.backend,
                          "scale": cfg.mapping.position_scale, "rot": cfg.mapping.rotation_scale})
    driver = None
    if cfg.backend == "emulated":
        from .emulator.driver import EmulatedArmDriver

        driver = EmulatedArmDriver(robot, cfg.side, zenoh_cfg, drive_lift=robot.lift is not None
                                   and robot.lift.commanded_by == cfg.side)
        driver.start()
    try:
        with Node(NodeIdentity("arm_teleop", cfg.side), zenoh_cfg, digest) as node:
            teleop = ArmTeleop(cfg, node, robot)
            node.extra_stats = teleop.stats
            node.queryable(CLUTCH_QUERY.key(cfg.side), teleop._on_query)
            teleop.publish_clutch()
            node.set_health("ok")
            print(f"arm {cfg.side}: running ({robot.name}, backend {cfg.backend}); clutch released", flush=True)
            worker = threading.Thread(target=teleop.run, name="arm-teleop", daemon=True)
            worker.start()
            try:
                node.wait()
            finally:
                worker.join(timeout=2.0)
                teleop.release("shutdown")
    finally:
        if driver is not None:
            driver.stop()
    return 0
