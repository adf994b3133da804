"""Turning fabric messages into rerun entities.

Layout (per side S):
  S/glove/joints        20 glove angles (rad), one series each
  S/hand/command        commanded hand joints; S/hand/state measured
  S/hand/current        motor currents (A); S/hand/force forces (N) with the Table I thresholds
  S/haptics/level       Table I level per finger; S/haptics/ff_mode, S/haptics/tension
  world/S/operator      3D skeleton of the operator's hand (glove kinematics)
  world/S/robot         the commanded robot hand on the same skeleton, 15 cm beside it
  world/S/wrist         tracker pose (Transform3D)
  cameras/NAME/color    camera images (EncodedImage, 5 Hz), cameras/NAME/depth (DepthImage, 2 Hz); see images.py
  log/status, log/releases   text logs
  stats/rate/KEY, stats/latency_ms/KEY   per-stream rate and end-to-end latency (from src_ns)
"""

from __future__ import annotations

import time

import numpy as np
import rerun as rr

from cdf_fabric import messages as m
from cdf_fabric.hand_skeleton import finger_polylines
from cdf_fabric.joints import FINGERS, GLOVE_JOINTS, hand_joint_names

from .images import camera_views, log_image
from .robot_pose import glove_like

THRESHOLDS_N = (0.1, 0.5, 1.0)
ROBOT_OFFSET = np.array([0.0, 0.15, 0.0])
TIMELINE = "time"


class RigLogger:
    """Logs decoded messages to rerun (the caller decimates)."""

    def __init__(self, max_hz: float = 30.0, skeleton_hz: float = 10.0):
        self.skeleton_period_ns = int(1e9 / skeleton_hz)
        self._last_skeleton: dict[str, int] = {}
        self.logged = 0
        self.latency_ms: dict[str, float] = {}
        self._names_sent: set[str] = set()
        self._rate_t0 = time.monotonic()

    def _series_names(self, entity: str, names: list[str] | tuple[str, ...]) -> None:
        if entity not in self._names_sent:
            rr.log(entity, rr.SeriesLines(names=list(names)), static=True)
            self._names_sent.add(entity)

    def _skeleton_due(self, what: str, now_ns: int) -> bool:
        """3D skeletons are drawn at skeleton_hz (10 Hz): plenty for the eye, a third of the cost."""
        if now_ns - self._last_skeleton.get(what, 0) < self.skeleton_period_ns:
            return False
        self._last_skeleton[what] = now_ns
        return True

    def handle(self, key: str, msg: m.Message, recv_ns: int) -> None:
        """Log one (already decimated by the caller) message."""
        self.latency_ms[key] = (recv_ns - msg.src_ns) / 1e6
        rr.set_time(TIMELINE, timestamp=msg.src_ns / 1e9)
        parts = key.split("/")
        side = parts[1] if len(parts) > 1 else "both"
        self.logged += 1
        if isinstance(msg, m.GloveJoints):
            self._series_names(f"{side}/glove/joints", GLOVE_JOINTS)
            rr.log(f"{side}/glove/joints", rr.Scalars(msg.angles))
            if not self._skeleton_due(f"operator/{side}", recv_ns):
                return
            for finger, pts in finger_polylines(msg.angles, side).items():
                rr.log(f"world/{side}/operator/{finger}", rr.LineStrips3D([pts]))
        elif isinstance(msg, m.HandCommand):
            self._series_names(f"{side}/hand/command", hand_joint_names(msg.hand, len(msg.target)))
            rr.log(f"{side}/hand/command", rr.Scalars(msg.target))
            pose = glove_like(msg.hand, msg.target) if self._skeleton_due(f"robot/{side}", recv_ns) else None
            if pose is not None:       # the commanded robot hand, drawn 15 cm beside the operator's
                for finger, pts in finger_polylines(pose, side).items():
                    rr.log(f"world/{side}/robot/{finger}", rr.LineStrips3D([pts + ROBOT_OFFSET], colors=[[230, 120, 40]]))
        elif isinstance(msg, m.HandState):
            self._series_names(f"{side}/hand/state", hand_joint_names(msg.hand, len(msg.position)))
            rr.log(f"{side}/hand/state", rr.Scalars(msg.position))
        elif isinstance(msg, m.HandCurrent):
            names = hand_joint_names(msg.hand, len(msg.current))
            self._series_names(f"{side}/hand/current", names)
            self._series_names(f"{side}/hand/force", [*names, "0.1 N", "0.5 N", "1 N"])
            rr.log(f"{side}/hand/current", rr.Scalars(msg.current))
            rr.log(f"{side}/hand/force", rr.Scalars([*msg.force, *THRESHOLDS_N]))
        elif isinstance(msg, m.HapticsCommand):
            for what, values in (("level", msg.level), ("ff_mode", msg.ff_mode), ("tension", msg.ff_tension)):
                self._series_names(f"{side}/haptics/{what}", FINGERS)
                rr.log(f"{side}/haptics/{what}", rr.Scalars([float(v) for v in values]))
        elif isinstance(msg, m.HapticsRelease):
            rr.log("log/releases", rr.TextLog(f"{side}: RELEASE {msg.reason}: {msg.detail}", level="WARN"))
        elif isinstance(msg, m.TrackerPose):
            rr.log(f"world/{side}/wrist", rr.Transform3D(translation=msg.position,
                                                         quaternion=rr.Quaternion(xyzw=msg.quat)))
            rr.log(f"{side}/tracker/valid", rr.Scalars([1.0 if msg.valid else 0.0]))
        elif isinstance(msg, m.CameraImage):
            log_image(side, parts[2], msg)
        elif isinstance(msg, m.NodeStatus):
            level = "INFO" if msg.health == "ok" else "WARN"
            drops = msg.counters.get("drops", 0)
            rr.log("log/status", rr.TextLog(f"{msg.node}: {msg.health}, drops {drops}", level=level))

    def log_stats(self, dropped_by_monitor: int, counts: dict[str, int]) -> None:
        """Per-stream rate (Hz, every sample counted) over the last window, and the newest latency."""
        now = time.monotonic()
        window = max(1e-3, now - self._rate_t0)
        rr.set_time(TIMELINE, timestamp=time.time())
        for key, n in counts.items():
            rr.log(f"stats/rate/{key}", rr.Scalars([n / window]))
            if key in self.latency_ms:
                rr.log(f"stats/latency_ms/{key}", rr.Scalars([self.latency_ms[key]]))
        rr.log("stats/monitor_dropped", rr.Scalars([float(dropped_by_monitor)]))
        self._rate_t0 = now


def blueprint():
    """Default layout: one tab per side (glove, hand, force, haptics, 3D), plus a fabric tab."""
    import rerun.blueprint as rrb

    def side_tab(side: str):
        return rrb.Horizontal(
            rrb.Vertical(rrb.TimeSeriesView(origin=f"{side}/glove", name=f"{side} glove joints"),
                         rrb.TimeSeriesView(origin=f"{side}/hand", name=f"{side} hand")),
            rrb.Vertical(rrb.TimeSeriesView(origin=f"{side}/haptics", name=f"{side} haptics"),
                         rrb.Spatial3DView(origin=f"world/{side}", name=f"{side} operator hand")),
            rrb.Vertical(*camera_views(side)),
            name=side)

    return rrb.Blueprint(rrb.Tabs(side_tab("left"), side_tab("right"),
                                  rrb.Vertical(rrb.TimeSeriesView(origin="stats", name="rates and latency"),
                                               rrb.TextLogView(origin="log", name="status and releases"),
                                               name="fabric")))


