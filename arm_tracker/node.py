"""`cdf tracker [--source openvr|survive|emulated]`: wrist poses on tracker/{side}/pose.

Trackers are assigned to sides by serial number (config), never by
enumeration order.  Every cycle each side gets a pose: the newest valid one
(in `robot_base` with a calibration, else `tracker_world`), or, while
tracking is lost, the last good pose with valid = false.  A NaN, an
infinite value or a degenerate quaternion from a source is counted and
treated as lost tracking: nothing non-finite or non-unit is ever published.
A sample older than `stale_s` is lost tracking too, whatever the source
says (libsurvive, for one, keeps reporting its last pose as valid after a
tracker stops updating).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from cdf_fabric.messages import TrackerPose
from cdf_fabric.node import Node, NodeIdentity, config_hash
from cdf_fabric.session import ZenohConfig
from cdf_fabric.streams import SIDES, TRACKER_POSE
from cdf_fabric.transforms import matrix_to_quat, pose_matrix, rotation_angle

from .calibration import TrackerCalibration, load_tracker_calibration
from .sources import PoseSource, TrackerSample, make_source
from .sources.emulated import DEFAULT_SERIALS

log = logging.getLogger(__name__)


@dataclass
class TrackerConfig:
    source: str = "emulated"
    rate_hz: float = 100.0
    stale_s: float = 0.1            # a sample older than this is lost tracking, for every source
    serials: dict[str, str] = field(default_factory=lambda: dict(zip(SIDES, DEFAULT_SERIALS, strict=True)))
    calibration_files: dict[str, str] = field(default_factory=dict)
    source_options: dict = field(default_factory=dict)


@dataclass
class SideState:
    last_matrix: np.ndarray | None = None
    last_t: float = 0.0
    lin_vel: np.ndarray = field(default_factory=lambda: np.zeros(3))
    ang_vel: np.ndarray = field(default_factory=lambda: np.zeros(3))
    valid: bool = False
    lost_since: float | None = None
    warned: bool = False


def sane(sample: TrackerSample) -> bool:
    """Finite position within 100 m and a finite, non-zero quaternion (plain floats: 7 values a sample)."""
    try:
        p = [float(v) for v in sample.position]
        q = [float(v) for v in sample.quat]
    except (TypeError, ValueError):
        return False
    if len(p) != 3 or len(q) != 4 or not all(math.isfinite(v) for v in (*p, *q)):
        return False
    norm2 = sum(v * v for v in q)          # finite values can still overflow it: such a quaternion is garbage
    return math.isfinite(norm2) and norm2 > 1e-12 and all(abs(v) < 100.0 for v in p)


def _bounded(values, limit: float) -> list[float]:
    """Each value within +-limit, NaN as 0 (nan_to_num + clip, on 3 plain floats)."""
    return [0.0 if math.isnan(v) else max(-limit, min(limit, v)) for v in (float(x) for x in values)]


class TrackerPublisher:
    """Source samples -> validated, calibrated poses per side."""

    def __init__(self, cfg: TrackerConfig, node: Node, source: PoseSource):
        self.cfg = cfg
        self.node = node
        self.source = source
        self.by_serial = {serial: side for side, serial in cfg.serials.items()}
        self.calibration: dict[str, TrackerCalibration] = {}
        for side, path in cfg.calibration_files.items():
            cal = load_tracker_calibration(path)
            if cal.side != side:
                raise ValueError(f"{path} calibrates the {cal.side} tracker, not {side}")
            self.calibration[side] = cal
        self.state = {side: SideState() for side in cfg.serials}
        self.pubs = {side: node.publisher(TRACKER_POSE, side) for side in cfg.serials}

    def step(self) -> None:
        now = time.monotonic()
        seen: dict[str, TrackerSample] = {}
        for sample in self.source.poll():
            side = self.by_serial.get(sample.serial)
            if side is None:
                self.node.counters["unassigned_samples"] += 1
                continue
            seen[side] = sample
        now_ns = time.time_ns()
        for side, state in self.state.items():
            sample = seen.get(side)
            if sample is not None and not sane(sample):
                self.node.counters[f"{side}_invalid_samples"] += 1
                sample = None
            if sample is not None and abs(now_ns - sample.t_ns) > self.cfg.stale_s * 1e9:
                self.node.counters[f"{side}_stale_samples"] += 1
                sample = None
            if sample is not None and sample.valid:
                if state.warned:
                    log.warning("tracker %s: tracking regained", side)
                state.lost_since, state.warned = None, False
                self._update(side, state, sample, now)
            else:
                if state.valid:
                    self.node.counters[f"{side}_tracking_lost"] += 1
                    state.lost_since = now
                if state.lost_since is not None and not state.warned and now - state.lost_since > 0.2:
                    log.warning("tracker %s: tracking lost for more than 200 ms", side)
                    state.warned = True
                state.valid = False
                state.lin_vel[:] = 0.0
                state.ang_vel[:] = 0.0
            self._publish(side, state, sample.t_ns if sample is not None else time.time_ns())

    def _update(self, side: str, state: SideState, sample: TrackerSample, now: float) -> None:
        m = pose_matrix(sample.position, sample.quat / np.linalg.norm(sample.quat))
        cal = self.calibration.get(side)
        if cal is not None:
            m = cal.apply(m)
        if state.last_matrix is not None and state.valid and now > state.last_t:
            dt = now - state.last_t
            state.lin_vel = (m[:3, 3] - state.last_matrix[:3, 3]) / dt
            rel = m[:3, :3] @ state.last_matrix[:3, :3].T
            angle = rotation_angle(rel)
            if angle > 1e-9:
                axis = np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]])
                state.ang_vel = axis / (2 * math.sin(angle)) * angle / dt if math.sin(angle) > 1e-9 else np.zeros(3)
            else:
                state.ang_vel = np.zeros(3)
        if sample.lin_vel is not None and cal is None:
            state.lin_vel = np.asarray(sample.lin_vel, dtype=float)
        if sample.ang_vel is not None and cal is None:
            state.ang_vel = np.asarray(sample.ang_vel, dtype=float)
        state.last_matrix, state.last_t, state.valid = m, now, True

    def _publish(self, side: str, state: SideState, t_ns: int) -> None:
        m = state.last_matrix if state.last_matrix is not None else np.eye(4)
        cal = self.calibration.get(side)
        frame = cal.frame if cal is not None else "tracker_world"
        self.pubs[side].put(TrackerPose(position=_bounded(m[:3, 3], 100.0),
                                        quat=matrix_to_quat(m[:3, :3]).tolist(), lin_vel=_bounded(state.lin_vel, 50.0),
                                        ang_vel=_bounded(state.ang_vel, 100.0), frame=frame, valid=state.valid,
                                        serial=self.cfg.serials[side], src_ns=t_ns))


def run_tracker(cfg: TrackerConfig, zenoh_cfg: ZenohConfig) -> int:
    """Run the tracker node until SIGINT/SIGTERM."""
    source = make_source(cfg.source, **(cfg.source_options if cfg.source == "emulated" else {}))
    source.open()
    digest = config_hash({"serials": cfg.serials, "calibration": cfg.calibration_files, "source": cfg.source})
    try:
        with Node(NodeIdentity("tracker", "both"), zenoh_cfg, config_digest=digest) as node:
            publisher = TrackerPublisher(cfg, node, source)
            print(f"cdf tracker: running ({cfg.source}; " +
                  ", ".join(f"{s}={serial}" for s, serial in cfg.serials.items()) + ")", flush=True)
            node.run_loop(cfg.rate_hz, publisher.step)
    finally:
        source.close()
    return 0
