"""`cdf replay DIR [--episode N] [--force]`: publish a recorded episode back onto the fabric, with its timing.

Glove joints drive the hand bridges (which retarget and command as live),
tracker poses drive whatever follows the wrists; the monitor shows both.
Slices are found by name in meta/info.json, so any dataset written by
`cdf record` replays.

A replay never fights a live source: it refuses (exit 2) while a producer of
a key it would publish is alive (its liveliness token, or anything heard on
the key for LISTEN_S), unless --force, which takes the producer's place:
its publishers carry the takeover mark, so single-producer consumers (the
hand bridges) bind to the replay until it ends (cdf_fabric.producers).
It keeps the recorded validity: a
stream is published only for frames where its recorded sample was fresh
(age below STALE_S), as the consumers saw it live, and a pose keeps its
recorded `valid` flag. Every message it publishes carries `replay=true`.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import zenoh

from cdf_fabric.errors import ConfigError
from cdf_fabric.joints import GLOVE_JOINTS
from cdf_fabric.messages import GloveJoints, TrackerPose
from cdf_fabric.node import Node, NodeIdentity
from cdf_fabric.session import ZenohConfig, open_session
from cdf_fabric.streams import CAMERA_COLOR, LIVELINESS_PREFIX, SIDES, TRACKER_POSE
from cdf_fabric.streams import GLOVE_JOINTS as GLOVE_JOINTS_STREAM

from . import video_replay
from .layout import POSE_FIELDS
from .lerobot_writer import EPISODES_FILE, data_file

STALE_S = 0.25       # a recorded sample older than this was stale when recorded: not replayed
LISTEN_S = 0.5       # how long to listen for another producer before publishing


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
               ("observation.state", "observation.age", "observation.valid", "action") if name in table.column_names}
    return info, columns, np.asarray(table.column("timestamp").to_pylist())[mask]


def live_producers(session: zenoh.Session, keys: list[str], listen_s: float = LISTEN_S) -> list[str]:
    """Who else produces any of `keys` now: nodes by liveliness token, then anything heard on the keys."""
    found = []
    tokens = set()
    for reply in session.liveliness().get(f"{LIVELINESS_PREFIX}/**", timeout=2.0):
        if reply.ok is not None:
            tokens.add(str(reply.ok.key_expr).removeprefix(LIVELINESS_PREFIX + "/"))
    for key in keys:
        device, side, _ = key.split("/")
        for node in (f"{device}/{side}", f"{device}/both", "replay/both"):
            if node in tokens:
                found.append(f"{key}: node {node} is live")
    heard: set[str] = set()
    subs = [session.declare_subscriber(key, lambda s: heard.add(str(s.key_expr))) for key in keys]
    time.sleep(listen_s)            # a listening window, not synchronisation: we want to hear any producer
    for sub in subs:
        sub.undeclare()
    found += [f"{key}: messages are arriving" for key in sorted(heard)]
    return found


def run_replay(root: str, episode: int, zenoh_cfg: ZenohConfig, speed: float = 1.0, force: bool = False) -> int:
    info, cols, timestamps = load_episode(root, episode)
    state_names = info["features"]["observation.state"]["names"]
    age_names = info["features"]["observation.age"]["names"]
    glove_idx = {s: _indices(state_names, [f"{s}.glove.{j}" for j in GLOVE_JOINTS]) for s in SIDES}
    pose_idx = {s: _indices(state_names, [f"{s}.wrist.{f}" for f in POSE_FIELDS]) for s in SIDES}
    age_of = {name.removeprefix("age."): i for i, name in enumerate(age_names)}
    valid_names = info["features"].get("observation.valid", {}).get("names", [])
    valid_idx = {s: valid_names.index(f"{s}.tracker.valid") if f"{s}.tracker.valid" in valid_names else None
                 for s in SIDES}
    ages = cols["observation.age"]
    fresh = {key: (ages[:, i] >= 0) & (ages[:, i] < STALE_S) for key, i in age_of.items()}
    glove_sides = [s for s in SIDES if glove_idx[s] and fresh[f"glove/{s}/joints"].any()]
    pose_sides = [s for s in SIDES if pose_idx[s] and fresh[f"tracker/{s}/pose"].any()]
    videos = video_replay.episode_videos(root, info, episode)
    keys = [GLOVE_JOINTS_STREAM.key(s) for s in glove_sides] + [TRACKER_POSE.key(s) for s in pose_sides] + \
        [CAMERA_COLOR.key(v.name) for v in videos]
    session = open_session(zenoh_cfg)           # before our own `replay/both` token exists
    try:
        others = live_producers(session, keys)
    finally:
        session.close()
    with Node(NodeIdentity("replay", "both"), zenoh_cfg) as node:
        if others and not force:
            raise ConfigError("a live producer already publishes what this replay would: " + "; ".join(others)
                              + ". Stop it first (or --force to publish anyway)")
        for line in others:
            print(f"cdf replay: --force: taking over from a live producer ({line}); single-producer "
                  "consumers follow the replay until it ends, then the live producer again", flush=True)
        glove_pub = {s: node.publisher(GLOVE_JOINTS_STREAM, s, takeover=force) for s in glove_sides}
        pose_pub = {s: node.publisher(TRACKER_POSE, s, takeover=force) for s in pose_sides}
        video_replay.start(node, videos)
        print(f"cdf replay: episode {episode}, {len(timestamps)} frames at {info['fps']} fps"
              f"{', cameras ' + ', '.join(v.name for v in videos) if videos else ''}", flush=True)
        t0 = time.monotonic()
        for frame, ts in enumerate(timestamps):
            delay = t0 + ts / speed - time.monotonic()
            if delay > 0 and node.stop.wait(delay):
                break
            state = cols["observation.state"][frame]
            now = time.time_ns()
            for s, pub in glove_pub.items():
                if fresh[f"glove/{s}/joints"][frame]:
                    pub.put(GloveJoints(angles=[float(state[i]) for i in glove_idx[s]], calib_hash="replay",
                                        src_ns=now, replay=True))
            valid = cols.get("observation.valid")
            for s, pub in pose_pub.items():
                if fresh[f"tracker/{s}/pose"][frame]:
                    p = [float(state[i]) for i in pose_idx[s]]
                    q = np.asarray(p[3:])
                    q = (q / np.linalg.norm(q)).tolist() if np.linalg.norm(q) > 0.5 else [0.0, 0.0, 0.0, 1.0]
                    pub.put(TrackerPose(position=p[:3], quat=q, lin_vel=[0.0] * 3, ang_vel=[0.0] * 3,
                                        frame="replay", serial="replay", src_ns=now, replay=True,
                                        valid=valid is None or valid_idx[s] is None or valid[frame][valid_idx[s]] > 0.5))
            video_replay.publish_row(videos, frame, now)
        video_replay.close(videos)
        print("cdf replay: done", flush=True)
    return 0
