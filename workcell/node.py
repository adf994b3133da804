"""`cdf sim --scene SCENE`: the process that owns the world and keeps it in real time.

Inputs: tracker/{side}/pose (valid poses move the wrist mounts; the world
frame is the frame the poses are expressed in) and sim/{side}/hand/command
(the hand emulators' motor commands).  With `--arms` / `--robot FILE` the
wrists ride the robot's arms instead and the world is their driver
(workcell/arms.py): it follows arm/{side}/command and lift/both/command from
the arm teleop nodes (`cdf arm --backend zenoh`) and publishes
arm/{side}/state and lift/both/state; the tracker poses reach the world only
through the arm teleop's IK.  Outputs: sim/{side}/hand/state at
the loop rate, sim/both/world at `world_hz` (what renderers and the recorder
need), sim/both/event at start and at every reset.

Pacing: every loop cycle steps the physics until simulated time catches up
with wall time (at most `max_steps` per cycle); when it falls further behind
than `max_lag_s` the gap is dropped and counted (`lag_drops`), so a starved
process slows the world down instead of bursting.  The real-time factor
(simulated s per wall s over the last second) is in the status and in
sim/both/world.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from dataclasses import dataclass

from cdf_fabric.messages import SimEvent, SimHandState, SimWorld
from cdf_fabric.node import Node, NodeIdentity, config_hash
from cdf_fabric.pubsub import Latest
from cdf_fabric.robots import load_robot
from cdf_fabric.session import ZenohConfig
from cdf_fabric.streams import SIDES, SIM_EVENT, SIM_HAND_COMMAND, SIM_HAND_STATE, SIM_WORLD, TRACKER_POSE

from .arms import SimArms
from .world import World

log = logging.getLogger(__name__)


@dataclass
class SimConfig:
    scene: str = "cups"
    seed: int = 0
    loop_hz: float = 250.0        # hand state rate; physics runs at the model's 500 Hz inside
    world_hz: float = 30.0
    max_steps: int = 25           # physics steps per cycle at most (50 ms of simulated time)
    max_lag_s: float = 0.25
    pose_max_age_s: float = 0.2   # an older tracker pose is not applied (the mount holds)
    hand: str | None = None       # the hand on both wrists (None: the scene's, workcell.build.SCENE_HANDS)
    robot: str | None = None      # robot file: the hands ride its arms (None: mounts follow the tracker poses)


class SimRunner:
    """World + fabric glue; `cycle()` is one loop step."""

    def __init__(self, cfg: SimConfig, node: Node):
        self.cfg = cfg
        self.node = node
        self.robot = load_robot(cfg.robot) if cfg.robot else None
        self.world = World(cfg.scene, cfg.seed, cfg.hand, self.robot)
        self.dt = float(self.world.model.opt.timestep)
        self.poses = {side: Latest() for side in SIDES}
        self.commands = {side: Latest() for side in SIDES}
        self.arms = SimArms(node, self.world, self.robot) if self.robot is not None else None
        self._applied: dict[str, int] = {}
        for side in SIDES:
            if self.arms is None:         # with arms, only the arm teleop's IK turns wrist poses into motion
                node.subscribe(TRACKER_POSE.key(side), self.poses[side], spec=TRACKER_POSE)
            node.subscribe(SIM_HAND_COMMAND.key(side), self.commands[side], spec=SIM_HAND_COMMAND,
                           single_producer=True)
        self.state_pubs = {side: node.publisher(SIM_HAND_STATE, side) for side in SIDES}
        self.world_pub = node.publisher(SIM_WORLD)
        self.event_pub = node.publisher(SIM_EVENT)
        self.t0 = time.perf_counter()
        self.sim_elapsed = 0.0          # simulated seconds since t0 (across resets)
        self.lag_drops = 0
        self.events_sent = 0
        self.next_world = 0.0
        self.window: deque[tuple[float, float]] = deque()
        self.step_ms: deque[float] = deque(maxlen=500)
        self.rtf = 0.0
        node.extra_counters = lambda: {"resets": self.world.counters.resets, "lag_drops": self.lag_drops,
                                       "refused_commands": self.world.counters.refused_commands,
                                       "clamped_poses": self.world.counters.clamped_poses,
                                       "physics_steps": self.world.counters.steps}
        node.extra_stats = lambda: {"rtf": round(self.rtf, 4), "step_ms": self._median_step_ms()}
        self.event_pub.put(SimEvent(event="start", reason=f"scene {cfg.scene} seed {cfg.seed}", sim_time=0.0))

    def _median_step_ms(self) -> float:
        values = sorted(self.step_ms)
        return round(values[len(values) // 2], 4) if values else 0.0

    def _inputs(self) -> None:
        for side in SIDES:
            pose = self.poses[side].get(self.cfg.pose_max_age_s)
            if pose is not None and pose.msg.valid and self._applied.get(f"pose/{side}") != pose.msg.seq:
                self._applied[f"pose/{side}"] = pose.msg.seq
                self.world.set_wrist(side, pose.msg.position, pose.msg.quat)
            cmd = self.commands[side].get()
            if cmd is not None and self._applied.get(f"cmd/{side}") != cmd.msg.seq:
                self._applied[f"cmd/{side}"] = cmd.msg.seq
                m = cmd.msg
                if m.hand != self.world.hands[side].hand:      # another hand type's rows: never applied
                    self.world.counters.refused_commands += 1
                    continue
                self.world.command_hand(side, m.target, m.speed, m.current_limit, m.enabled)

    def cycle(self) -> None:
        self._inputs()
        wall = time.perf_counter() - self.t0
        behind = wall - self.sim_elapsed
        if behind > self.cfg.max_lag_s:
            self.lag_drops += 1
            self.sim_elapsed = wall - self.dt
            behind = self.dt
        steps = min(self.cfg.max_steps, int(behind / self.dt))
        if steps:
            if self.arms is not None:
                self.arms.step(steps * self.dt)      # the arms move in simulated time, like everything else
            start = time.perf_counter()
            self.world.step(steps)
            self.step_ms.append((time.perf_counter() - start) * 1e3 / steps)
            self.sim_elapsed += steps * self.dt
        self._rtf(wall)
        self._publish(wall)
        if self.arms is not None:
            self.arms.publish(wall)

    def _rtf(self, wall: float) -> None:
        self.window.append((wall, self.sim_elapsed))
        while self.window and wall - self.window[0][0] > 1.0:
            self.window.popleft()
        span = wall - self.window[0][0]
        if span > 0.2:
            self.rtf = (self.sim_elapsed - self.window[0][1]) / span

    def _publish(self, wall: float) -> None:
        w = self.world
        for when, reason in w.events[self.events_sent:]:
            self.event_pub.put(SimEvent(event="reset", reason=reason[:200], sim_time=when))
        self.events_sent = len(w.events)
        for side in SIDES:
            s = w.hand_state(side)
            self.state_pubs[side].put(SimHandState(hand=w.hands[side].hand, resets=w.counters.resets, **s))
        if wall >= self.next_world:
            self.next_world = wall + 1.0 / self.cfg.world_hz
            poses, joints = w.snapshot()
            self.world_pub.put(SimWorld(scene=w.scene, sim_time=float(w.data.time), bodies=w.free_bodies,
                                        poses=poses, joints=joints,
                                        rtf=min(1000.0, self.rtf), resets=w.counters.resets, success=w.success(),
                                        robot=self.robot.name if self.robot else ""))


def run_sim(cfg: SimConfig, zenoh_cfg: ZenohConfig) -> int:
    """Run the world until SIGINT/SIGTERM."""
    with Node(NodeIdentity("sim", "both"), zenoh_cfg, config_digest=config_hash(cfg.__dict__)) as node:
        runner = SimRunner(cfg, node)
        m = runner.world.model
        arms = f", arms of {runner.robot.name}" if runner.robot else ""
        print(f"cdf sim: running scene {cfg.scene} (seed {cfg.seed}, hand {runner.world.hands['left'].hand}{arms}, "
              f"physics {1 / runner.dt:.0f} Hz, "
              f"{m.nbody} bodies, {m.nu} actuators, objects at {runner.world.placed})", flush=True)
        node.run_loop(cfg.loop_hz, runner.cycle)
        print(f"cdf sim: stopped (resets {runner.world.counters.resets}, rtf {runner.rtf:.3f}, "
              f"lag drops {runner.lag_drops})", flush=True)
    return 0
