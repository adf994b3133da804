"""`cdf replay DIR [--episode N]`: publish a recorded episode back onto the fabric, with its timing.

Glove joints drive the hand bridges (which retarget and command as live),
tracker poses drive whatever follows the wrists; the monitor shows both.
Slices are found by name in meta/info.json, so any dataset written by
`cdf record` replays.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from cdf_fabric.errors import ConfigError
from cdf_fabric.joints import GLOVE_JOINTS
from cdf_fabric.messages import GloveJoints, TrackerPose
from cdf_fabric.node import Node, NodeIdentity
from cdf_fabric.session import ZenohConfig
from cdf_fabric.streams import GLOVE_JOINTS as GLOVE_JOINTS_STREAM
from cdf_fabric.streams import SIDES, TRACKER_POSE

from .layout import POSE_FIELDS
from .lerobot_writer import EPISODES_FILE, data_file


def _indices(names: list[str], wanted: list[str]) -> list[int] | None:
    try:
        return [names.index(w) for w in wanted]
    except ValueError:
        return None


def load_episode(root: str | Path, episode: int) -> tuple[dict, dict[str, np.ndarray], np.ndarray]:
    root = Path(root)
    try:
        info = json.loads((root / "meta" / "info.json").read_text())
        episodes = pq.read_table(root / EPISODES_FILE).to_pylist()
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{root} is not a dataset written by `cdf record`: {exc}") from exc
    row = next((e for e in episodes if e["episode_index"] == episode), None)
    if row is None:
        raise ConfigError(f"{root} has no episode {episode} (it has {len(episodes)})")
    table = pq.read_table(root / data_file(row["data/file_index"]))
    mask = np.asarray(table.column("episode_index").to_pylist()) == episode
    if not mask.any():
        raise ConfigError(f"{root} has no episode {episode} (it has {info.get('total_episodes', 0)})")
    columns = {name: np.asarray(table.column(name).to_pylist())[mask] for name in
               ("observation.state", "observation.age", "action") if name in table.column_names}
    return info, columns, np.asarray(table.column("timestamp").to_pylist())[mask]


def run_replay(root: str, episode: int, zenoh_cfg: ZenohConfig, speed: float = 1.0) -> int:
    info, cols, timestamps = load_episode(root, episode)
    state_names = info["features"]["observation.state"]["names"]
    age_names = info["features"]["observation.age"]["names"]
    glove_idx = {s: _indices(state_names, [f"{s}.glove.{j}" for j in GLOVE_JOINTS]) for s in SIDES}
    pose_idx = {s: _indices(state_names, [f"{s}.wrist.{f}" for f in POSE_FIELDS]) for s in SIDES}
    age_of = {name.removeprefix("age."): i for i, name in enumerate(age_names)}
    with Node(NodeIdentity("replay", "both"), zenoh_cfg) as node:
        glove_pub = {s: node.publisher(GLOVE_JOINTS_STREAM, s) for s in SIDES if glove_idx[s]}
        pose_pub = {s: node.publisher(TRACKER_POSE, s) for s in SIDES if pose_idx[s]}
        print(f"cdf replay: episode {episode}, {len(timestamps)} frames at {info['fps']} fps", flush=True)
        t0 = time.monotonic()
        for frame, ts in enumerate(timestamps):
            delay = t0 + ts / speed - time.monotonic()
            if delay > 0 and node.stop.wait(delay):
                break
            state = cols["observation.state"][frame]
            ages = cols["observation.age"][frame]
            now = time.time_ns()
            for s, pub in glove_pub.items():
                if ages[age_of[f"glove/{s}/joints"]] >= 0:
                    pub.put(GloveJoints(angles=[float(state[i]) for i in glove_idx[s]], calib_hash="replay",
                                        src_ns=now))
            for s, pub in pose_pub.items():
                if ages[age_of[f"tracker/{s}/pose"]] >= 0:
                    p = [float(state[i]) for i in pose_idx[s]]
                    q = np.asarray(p[3:])
                    q = (q / np.linalg.norm(q)).tolist() if np.linalg.norm(q) > 0.5 else [0.0, 0.0, 0.0, 1.0]
                    pub.put(TrackerPose(position=p[:3], quat=q, lin_vel=[0.0] * 3, ang_vel=[0.0] * 3,
                                        frame="replay", valid=True, serial="replay", src_ns=now))
        print("cdf replay: done", flush=True)
    return 0
