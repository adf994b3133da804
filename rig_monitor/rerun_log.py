"""Turning fabric messages into rerun entities.

Layout (per side S; one entity per quantity, its unit in the name):
  S/glove/joints_rad                 20 glove angles (rad)
  S/hand/position_rad/command|measured   commanded and measured hand joints (rad), one plot
  S/hand/current_A, S/hand/force_N   motor currents (A); forces (N) with the Table I thresholds
  S/haptics/level, S/haptics/ff_mode, S/haptics/tension_N   per finger
  S/tracker/valid                    1 while tracking, 0 when lost
  world/S/operator, world/S/robot    3D skeletons (5 strips each) of the operator's and the commanded robot hand
  world/S/wrist                      tracker pose (Transform3D)
  S/arm/joints_rad/command|measured  arm joint targets and measured joints (rad), one plot
  world/S/arm/ee_target, world/S/arm/ee   the arm's end-effector target (commanded) and measured pose
  world/S/arm/links, world/S/arm/joints   the measured arm: base -> bodies -> end effector (robot model, arm_links.py)
  both/lift/position_m               measured lift height (m)
  S/arm/clutch_engaged               1 while the clutch is engaged; a release is an alert with its reason
  log/alerts                         releases, hand motor faults, nodes turning unhealthy (WARN / ERROR)
  log/status                         node health changes only (not the 1 Hz status stream)
  cameras/NAME/color    camera images (EncodedImage, 2 Hz), cameras/NAME/depth (DepthImage, 1 Hz); see images.py
  world/sim/boxes|capsules|cylinders|spheres   the simulated workcell's geoms (sim_scene.py, at the stream budget)
  stats/rate_hz, stats/latency_ms     one series per data stream (named by its key), 1 Hz
  stats/monitor_dropped               samples the monitor dropped (count)

Data budget (what keeps a software-rendered browser viewer live): each stream
is logged at most `max_hz` (10) times a second by the caller, 3D skeletons at
`skeleton_hz` (10) as one entity per hand, stats once a second, status only
on change: about 24 entities and 300 rows/s for the bimanual rig.  The per
stream stats are one entity per quantity with a series per key (not an entity
per key): a viewer ingests a bounded number of chunks per drawn frame, and 80
stats entities were most of them.
"""

from __future__ import annotations

import time

import numpy as np
import rerun as rr

from cdf_fabric import messages as m
from cdf_fabric.hand_skeleton import finger_polylines
from cdf_fabric.hands import hand_joint_names
from cdf_fabric.joints import FINGERS, GLOVE_JOINTS

from .arm_links import ArmLinks
from .images import log_image
from .robot_pose import glove_like
from .sim_scene import SimScene

THRESHOLDS_N = (0.1, 0.5, 1.0)
ROBOT_OFFSET = np.array([0.0, 0.15, 0.0])
ROBOT_COLOR = [230, 120, 40]
ARM_COLOR = [90, 140, 220]
TIMELINE = "time"


class RigLogger:
    """Logs decoded messages to rerun (the caller decimates)."""

    def __init__(self, skeleton_hz: float = 10.0, robot_files: tuple[str, ...] = ()):
        self.skeleton_period_ns = int(1e9 / skeleton_hz)
        self.arm_links = ArmLinks(robot_files)
        self._lift: float | None = None
        self._arm_problems: set[tuple[str, str]] = set()
        self._last_skeleton: dict[str, int] = {}
        self.logged = 0
        self.latency_ms: dict[str, float] = {}
        self._names_sent: set[str] = set()
        self._stat_keys: dict[str, list[str]] = {}      # stats entity -> its series' keys, in index order
        self._health: dict[str, str] = {}
        self._motor_faults: dict[str, tuple[int, ...]] = {}
        self._arm_faults: dict[str, str] = {}
        self._rate_t0 = time.monotonic()
        self.sim_scene = SimScene(robot_files)
        self.on_first_sim_world = None       # called once when a simulated world first shows up (layout)
        self._sim_problem_logged = ""

    def _series_names(self, entity: str, names: list[str] | tuple[str, ...]) -> None:
        if entity not in self._names_sent:
            rr.log(entity, rr.SeriesLines(names=list(names)), static=True)
            self._names_sent.add(entity)

    def _skeleton_due(self, what: str, now_ns: int) -> bool:
        if now_ns - self._last_skeleton.get(what, 0) < self.skeleton_period_ns:
            return False
        self._last_skeleton[what] = now_ns
        return True

    @staticmethod
    def _skeleton(entity: str, angles, side: str, offset=None, color=None) -> None:
        strips = [pts if offset is None else pts + offset for pts in finger_polylines(angles, side).values()]
        rr.log(entity, rr.LineStrips3D(strips, colors=None if color is None else [color] * len(strips)))

    def handle(self, key: str, msg: m.Message, recv_ns: int) -> None:
        """Log one (already decimated by the caller) message."""
        self.latency_ms[key] = (recv_ns - msg.src_ns) / 1e6
        rr.set_time(TIMELINE, timestamp=msg.src_ns / 1e9)
        parts = key.split("/")
        side = parts[1] if len(parts) > 1 else "both"
        self.logged += 1
        if isinstance(msg, m.GloveJoints):
            self._series_names(f"{side}/glove/joints_rad", GLOVE_JOINTS)
            rr.log(f"{side}/glove/joints_rad", rr.Scalars(msg.angles))
            if self._skeleton_due(f"operator/{side}", recv_ns):
                self._skeleton(f"world/{side}/operator", msg.angles, side)
        elif isinstance(msg, m.HandCommand):
            names = hand_joint_names(msg.hand, len(msg.target))
            self._series_names(f"{side}/hand/position_rad/command", [f"{n} cmd" for n in names])
            rr.log(f"{side}/hand/position_rad/command", rr.Scalars(msg.target))
            pose = glove_like(msg.hand, msg.target) if self._skeleton_due(f"robot/{side}", recv_ns) else None
            if pose is not None:       # the commanded robot hand, drawn 15 cm beside the operator's
                self._skeleton(f"world/{side}/robot", pose, side, ROBOT_OFFSET, ROBOT_COLOR)
        elif isinstance(msg, m.HandState):
            self._series_names(f"{side}/hand/position_rad/measured", hand_joint_names(msg.hand, len(msg.position)))
            rr.log(f"{side}/hand/position_rad/measured", rr.Scalars(msg.position))
            self._motor_fault_alerts(side, msg)
        elif isinstance(msg, m.HandCurrent):
            names = hand_joint_names(msg.hand, len(msg.current))
            self._series_names(f"{side}/hand/current_A", names)
            self._series_names(f"{side}/hand/force_N", [*names, "0.1 N", "0.5 N", "1 N"])
            rr.log(f"{side}/hand/current_A", rr.Scalars(msg.current))
            rr.log(f"{side}/hand/force_N", rr.Scalars([*msg.force, *THRESHOLDS_N]))
        elif isinstance(msg, m.HapticsCommand):
            for what, values in (("level", msg.level), ("ff_mode", msg.ff_mode), ("tension_N", msg.ff_tension)):
                self._series_names(f"{side}/haptics/{what}", FINGERS)
                rr.log(f"{side}/haptics/{what}", rr.Scalars([float(v) for v in values]))
        elif isinstance(msg, m.HapticsRelease):
            rr.log("log/alerts", rr.TextLog(f"{side}: RELEASE {msg.reason}: {msg.detail}", level="WARN"))
        elif isinstance(msg, m.TrackerPose):
            rr.log(f"world/{side}/wrist", rr.Transform3D(translation=msg.position,
                                                         quaternion=rr.Quaternion(xyzw=msg.quat)))
            rr.log(f"{side}/tracker/valid", rr.Scalars([1.0 if msg.valid else 0.0]))
        elif isinstance(msg, m.ArmCommand):
            self._series_names(f"{side}/arm/joints_rad/command", [f"j{i} cmd" for i in range(len(msg.joints))])
            rr.log(f"{side}/arm/joints_rad/command", rr.Scalars(msg.joints))
            rr.log(f"world/{side}/arm/ee_target", rr.Transform3D(translation=msg.target_pos,
                                                                 quaternion=rr.Quaternion(xyzw=msg.target_quat)))
        elif isinstance(msg, m.ArmState):
            self._series_names(f"{side}/arm/joints_rad/measured", [f"j{i}" for i in range(len(msg.joints))])
            rr.log(f"{side}/arm/joints_rad/measured", rr.Scalars(msg.joints))
            rr.log(f"world/{side}/arm/ee", rr.Transform3D(translation=msg.ee_pos,
                                                          quaternion=rr.Quaternion(xyzw=msg.ee_quat)))
            if self._skeleton_due(f"arm/{side}", recv_ns):
                self._arm(side, msg)
            if msg.fault != self._arm_faults.get(side, ""):      # alerts on change only
                self._arm_faults[side] = msg.fault
                text, level = (f"{side} arm FAULT {msg.fault}", "ERROR") if msg.fault else (f"{side} arm: fault cleared", "INFO")
                rr.log("log/alerts", rr.TextLog(text, level=level))
        elif isinstance(msg, m.LiftState):
            self._lift = msg.position
            rr.log("both/lift/position_m", rr.Scalars([msg.position]))
        elif isinstance(msg, m.ClutchState):
            rr.log(f"{side}/arm/clutch_engaged", rr.Scalars([1.0 if msg.engaged else 0.0]))
            if not msg.engaged and msg.reason not in ("start", "operator"):
                rr.log("log/alerts", rr.TextLog(f"{side} arm clutch released: {msg.reason}", level="WARN"))
        elif isinstance(msg, m.CameraImage):
            log_image(side, parts[2], msg)
        elif isinstance(msg, m.NodeStatus):
            self._health_change(msg)
        elif isinstance(msg, m.SimWorld):
            self._sim_world(msg)

    def _sim_world(self, msg: m.SimWorld) -> None:
        """The workcell's geoms; the first world also asks for the layout with the scene view."""
        if self.sim_scene.log(msg):
            if self.on_first_sim_world is not None:     # the layout with the scene view, once there is a scene
                hook, self.on_first_sim_world = self.on_first_sim_world, None
                hook()
        elif self.sim_scene.problem != self._sim_problem_logged:
            self._sim_problem_logged = self.sim_scene.problem
            rr.log("log/alerts", rr.TextLog(f"sim scene not drawn: {self.sim_scene.problem}", level="WARN"))

    def _arm(self, side: str, msg: m.ArmState) -> None:
        """The measured arm as its links (base -> end effector), or one alert saying why it cannot be drawn."""
        points = self.arm_links.links(msg.robot, side, list(msg.joints), self._lift)
        if points is not None:
            rr.log(f"world/{side}/arm/links", rr.LineStrips3D([points], radii=0.012, colors=[ARM_COLOR]))
            rr.log(f"world/{side}/arm/joints", rr.Points3D(points, radii=0.02, colors=[ARM_COLOR]))
            return
        problem = self.arm_links.problem(msg.robot) or f"{len(msg.joints)} joints do not fit its {side} arm"
        if (msg.robot, side) not in self._arm_problems:
            self._arm_problems.add((msg.robot, side))
            rr.log("log/alerts", rr.TextLog(f"{side} arm of {msg.robot!r} not drawn: {problem}", level="WARN"))

    def _motor_fault_alerts(self, side: str, msg: m.HandState) -> None:
        """An ERROR line when a motor's status code turns non-zero (and one when all are clear again)."""
        faults = tuple(i for i, code in enumerate(msg.status) if code)
        if faults == self._motor_faults.get(side, ()):
            return
        self._motor_faults[side] = faults
        if faults:
            codes = ", ".join(f"motor {i}: {msg.status[i]}" for i in faults)
            rr.log("log/alerts", rr.TextLog(f"{side} hand FAULT {codes}", level="ERROR"))
        else:
            rr.log("log/alerts", rr.TextLog(f"{side} hand: motor faults cleared", level="INFO"))

    def _health_change(self, msg: m.NodeStatus) -> None:
        if self._health.get(msg.node) == msg.health:
            return                   # the 1 Hz status stream is not news; a change is
        first = msg.node not in self._health
        self._health[msg.node] = msg.health
        ok = msg.health == "ok"
        text = f"{msg.node}: {msg.health}, drops {msg.counters.get('drops', 0)}"
        rr.log("log/status", rr.TextLog(text, level="INFO" if ok else "WARN"))
        if not ok or not first:
            rr.log("log/alerts", rr.TextLog(text, level="INFO" if ok else "WARN"))

    def _stat_series(self, entity: str, values: dict[str, float], silent: float = float("nan")) -> None:
        """One row of a per-key stat: series in the order keys first appeared (a series keeps its index);
        a key silent this second reads `silent` (0 for a rate; NaN, a gap, for a latency), and new keys
        re-send the names."""
        order = self._stat_keys.setdefault(entity, [])
        new = [key for key in values if key not in order]
        if new:
            order.extend(sorted(new))
            rr.log(entity, rr.SeriesLines(names=list(order)), static=True)
        if order:
            rr.log(entity, rr.Scalars([values.get(key, silent) for key in order]))

    def log_stats(self, dropped_by_monitor: int, counts: dict[str, int]) -> None:
        """Per data stream rate (Hz, every sample counted) over the last window, and the newest latency."""
        now = time.monotonic()
        window = max(1e-3, now - self._rate_t0)
        rr.set_time(TIMELINE, timestamp=time.time())
        rates = {key: n / window for key, n in counts.items() if not key.endswith("/status")}  # status: 1 Hz by design
        self._stat_series("stats/rate_hz", rates, silent=0.0)
        self._stat_series("stats/latency_ms", {key: ms for key, ms in self.latency_ms.items() if key in rates})
        rr.log("stats/monitor_dropped", rr.Scalars([float(dropped_by_monitor)]))
        self._rate_t0 = now
