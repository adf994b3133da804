"""Recording the emulated rig to LeRobot v3.0, control, Ctrl-C safety, and replay."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from cdf_fabric.streams import GLOVE_JOINTS, HAND_COMMAND, TRACKER_POSE
from episode_recorder.lerobot_writer import Feature, LeRobotWriter

from .conftest import endpoint, free_port, wait_for_line
from .helpers.fabric import Collector
from .helpers.glove import start_glove_emulator
from .helpers.recorder import EventLog
from .helpers.wait import wait_until

REF = Path(__file__).resolve().parents[2] / "shared" / "reference" / "lerobot-v3-sample"



def ref_dir() -> Path:
    for candidate in (REF, Path(__file__).resolve().parents[1].parent / "shared" / "reference" / "lerobot-v3-sample"):
        if candidate.exists():
            return candidate
    pytest.skip("shared/reference/lerobot-v3-sample not beside the repository")


def test_writer_matches_lerobot_reference_layout(tmp_path):
    ref = ref_dir()
    w = LeRobotWriter(tmp_path, 30, [Feature("observation.state", tuple("abcd")), Feature("action", ("x", "y"))])
    rng = np.random.default_rng(0)
    for _ in range(2):
        w.add_episode({"observation.state": rng.random((10, 4)), "action": rng.random((10, 2))}, "stack cups")
    for rel in ("data/chunk-000/file-000.parquet", "meta/episodes/chunk-000/file-000.parquet", "meta/tasks.parquet"):
        ours, theirs = pq.read_schema(tmp_path / rel), pq.read_schema(ref / rel)
        assert ours.remove_metadata().equals(theirs.remove_metadata()), rel
    assert json.loads((tmp_path / "meta/info.json").read_text()) == json.loads((ref / "meta/info.json").read_text())
    ours = json.loads((tmp_path / "meta/stats.json").read_text())
    theirs = json.loads((ref / "meta/stats.json").read_text())
    assert set(ours) == set(theirs) and all(set(ours[k]) == set(theirs[k]) for k in ours)
    hf = json.loads(pq.read_schema(tmp_path / "data/chunk-000/file-000.parquet").metadata[b"huggingface"])
    ref_hf = json.loads(pq.read_schema(ref / "data/chunk-000/file-000.parquet").metadata[b"huggingface"])
    assert hf["info"] == ref_hf["info"]
    episodes = pq.read_table(tmp_path / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [(e["dataset_from_index"], e["dataset_to_index"]) for e in episodes] == [(0, 10), (10, 20)]


def test_writer_refuses_nan_and_resumes(tmp_path):
    feats = [Feature("observation.state", ("a", "b"))]
    w = LeRobotWriter(tmp_path, 30, feats)
    with pytest.raises(ValueError):
        w.add_episode({"observation.state": np.array([[np.nan, 0.0]])}, "t")
    w.add_episode({"observation.state": np.zeros((5, 2))}, "t")
    again = LeRobotWriter(tmp_path, 30, feats)
    again.add_episode({"observation.state": np.ones((3, 2))}, "other task")
    info = json.loads((tmp_path / "meta/info.json").read_text())
    assert info["total_episodes"] == 2 and info["total_frames"] == 8 and info["total_tasks"] == 2


def test_data_files_roll_over_and_stats_aggregate(tmp_path):
    feats = [Feature("observation.state", ("a", "b", "c"))]
    w = LeRobotWriter(tmp_path, 30, feats, data_files_size_in_mb=0.001)   # ~1 kB: one file per episode
    rng = np.random.default_rng(3)
    chunks = [rng.normal(i, 1.0 + i, (40, 3)) for i in range(3)]
    for c in chunks:
        w.add_episode({"observation.state": c}, "t")
    files = sorted(p.name for p in (tmp_path / "data" / "chunk-000").glob("*.parquet"))
    assert files == ["file-000.parquet", "file-001.parquet", "file-002.parquet"]
    episodes = pq.read_table(tmp_path / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [e["data/file_index"] for e in episodes] == [0, 1, 2]
    assert [e["dataset_from_index"] for e in episodes] == [0, 40, 80]
    stats = json.loads((tmp_path / "meta/stats.json").read_text())["observation.state"]
    everything = np.concatenate(chunks)
    assert np.allclose(stats["mean"], everything.mean(axis=0)) and np.allclose(stats["std"], everything.std(axis=0))
    assert stats["count"] == [120] and np.allclose(stats["min"], everything.min(axis=0))
    resumed = LeRobotWriter(tmp_path, 30, feats, data_files_size_in_mb=0.001)
    assert resumed.file_index == 2 and resumed.total_frames == 120


def _rig(procs, router, tmp_path, *tracker_args):
    _, link = start_glove_emulator(procs, tmp_path)
    glove = procs.cdf("glove", "--side", "left", "--port", link, "--connect", router)
    hand = procs.cdf("hand", "shadow-sim", "--side", "left", "--connect", router)
    tracker = procs.cdf("tracker", "--connect", router, *tracker_args)
    for p in (glove, hand, tracker):
        wait_for_line(p, "running")


def _data(root: Path):
    table = pq.read_table(root / "data/chunk-000/file-000.parquet")
    return {name: np.asarray(table.column(name).to_pylist()) for name in table.column_names}


def test_record_duration_episode(procs, router, tmp_path):
    _rig(procs, router, tmp_path)
    out = tmp_path / "ds"
    rec = procs.cdf("record", "--out", str(out), "--fps", "30", "--duration", "4", "--hands", "shadow-sim",
                    "--task", "pick cube", "--connect", router)
    assert rec.wait(30) == 0, rec.stderr.read()
    d = _data(out)
    assert len(d["timestamp"]) == 4 * 30, "4 s of wall time, every slot"
    assert np.allclose(np.diff(d["timestamp"]), 1 / 30, atol=1e-4) and np.all(np.diff(d["index"]) == 1)
    for name in ("observation.state", "action", "observation.force", "observation.haptics", "observation.age"):
        assert np.all(np.isfinite(d[name])), name
    info = json.loads((out / "meta/info.json").read_text())
    age_names = info["features"]["observation.age"]["names"]
    ages = d["observation.age"]
    for stream in ("glove/left/joints", "hand/left/command", "tracker/left/pose", "tracker/right/pose"):
        col = ages[:, age_names.index(f"age.{stream}")]
        # live streams: seen in every frame once first seen (a loaded machine may deliver a stream's first
        # sample a few slots into the episode), and fresh (the median; it may stall one publisher)
        seen = np.flatnonzero(col >= 0)
        assert seen.size and seen[0] < 15 and np.all(col[seen[0]:] >= 0), f"{stream} ages {col[:20]}"
        assert np.median(col[seen[0]:]) < 0.1, f"{stream} ages median {np.median(col[seen[0]:]):.3f}"
    assert np.all(ages[:, age_names.index("age.glove/right/joints")] == -1), "never seen: -1"
    names = info["features"]["observation.state"]["names"]
    mcp = d["observation.state"][:, names.index("left.glove.index_mcp")]
    assert np.ptp(mcp) > 0.1, "the recorded glove must move"
    tasks = pq.read_table(out / "meta/tasks.parquet").to_pylist()
    assert tasks == [{"task_index": 0, "__index_level_0__": "pick cube"}]
    sidecar = json.loads((out / "meta/cdf_episodes.json").read_text())
    assert sidecar[0]["simulated_streams"] == ["hand/left/state"], "shadow-sim's state is marked, not a measurement"


def test_control_queryable_and_ctrl_c_keep_episodes_intact(procs, router, tmp_path, zsession):
    _rig(procs, router, tmp_path)
    out = tmp_path / "ds"
    rec = procs.cdf("record", "--out", str(out), "--hands", "shadow-sim", "--connect", router)
    wait_for_line(rec, "ready")

    def control(action):
        s = zsession(router)
        return [r.ok.payload.to_bytes().decode() for r in s.get(f"recorder/control?action={action}", timeout=3)
                if r.ok is not None]

    events = EventLog(zsession(router))
    assert control("start")[0].startswith("recording")
    wait_until(lambda: "recording (" in control("status")[0] and "(0 frames" not in control("status")[0])
    time.sleep(1.0)
    assert control("stop")[0].startswith("stopped episode 0: ")
    assert events.wait(1)[0]["event"] == "saved"
    first = _data(out)
    assert control("start")[0].startswith("recording")
    time.sleep(1.0)
    rec.send_signal(signal.SIGINT)                  # Ctrl-C in the middle of episode 1
    assert rec.wait(10) == 0
    d = _data(out)
    assert set(d["episode_index"]) == {0, 1}
    n0 = int(np.sum(first["episode_index"] == 0))
    assert np.array_equal(d["observation.state"][:n0], first["observation.state"]), "episode 0 unchanged"
    sidecar = json.loads((out / "meta/cdf_episodes.json").read_text())
    assert [e["partial"] for e in sidecar] == [False, True]
    info = json.loads((out / "meta/info.json").read_text())
    assert info["total_episodes"] == 2 and info["total_frames"] == len(d["index"])


def test_replay_reproduces_recorded_commands(procs, router, tmp_path, zsession):
    _rig(procs, router, tmp_path, "--dropout-every", "1")
    out = tmp_path / "ds"
    rec = procs.cdf("record", "--out", str(out), "--duration", "3", "--hands", "shadow-sim", "--connect", router)
    assert rec.wait(30) == 0
    info = json.loads((out / "meta/info.json").read_text())
    d = _data(out)
    action_names = info["features"]["action"]["names"]
    recorded = d["action"][:, [action_names.index(f"left.hand.{j}") for j in ("FFJ3", "FFJ1")]]
    valid_names = info["features"]["observation.valid"]["names"]
    recorded_valid = d["observation.valid"][:, valid_names.index("left.tracker.valid")]
    assert 0 < recorded_valid.mean() < 1, "tracking was lost part of the time"
    # the live glove bridge still publishes glove/left/joints here: a replay refuses to fight it
    cmd = [sys.executable, "-m", "cdf_cli", "replay", str(out)]
    run = subprocess.run([*cmd, "--connect", router], capture_output=True, text=True, timeout=30)
    assert run.returncode == 2 and "glove/left/joints: node glove/left is live" in run.stderr, run.stderr
    assert "Traceback" not in run.stderr
    # second fabric: no glove at all, only the replay driving a fresh shadow-sim hand bridge
    ep2 = endpoint(free_port())
    wait_for_line(procs.cdf("router", "--listen", ep2), "listening")
    hand = procs.cdf("hand", "shadow-sim", "--side", "left", "--connect", ep2)
    wait_for_line(hand, "running")
    commands = Collector(zsession(ep2), "hand/left/command", HAND_COMMAND)
    poses = Collector(zsession(ep2), "tracker/left/pose", TRACKER_POSE)
    joints = Collector(zsession(ep2), "glove/left/joints", GLOVE_JOINTS)
    run = subprocess.run([*cmd, "--connect", ep2], capture_output=True, text=True, timeout=30)
    assert run.returncode == 0, run.stderr
    assert joints.items and all(m.replay for _, m in joints.items + poses.items), "every message says replay"
    replayed_valid = np.array([m.valid for _, m in poses.items])
    assert abs(replayed_valid.mean() - recorded_valid.mean()) < 0.1, "recorded validity is kept"
    replayed = np.array([[m.target[3], m.target[5]] for _, m in commands.items if len(m.target) == 24])
    assert len(replayed) > 100
    # same trajectory: compare the ranges and the closest-point distance of each recorded frame
    dist = [np.min(np.max(np.abs(replayed - r), axis=1)) for r in recorded[10:]]
    assert np.degrees(np.median(dist)) < 2.0 and np.degrees(np.percentile(dist, 95)) < 6.0



def test_lerobot_own_loader_reads_our_dataset(tmp_path):
    """Runs LeRobot's LeRobotDataset on a dataset with the rig layout, when CDF_LEROBOT_PYTHON names a
    Python that has it (scripts/check_lerobot.sh sets one up: ~6 GB, too heavy for every CI run)."""
    import os

    python = os.environ.get("CDF_LEROBOT_PYTHON")
    if not python:
        pytest.skip("set CDF_LEROBOT_PYTHON to a Python with lerobot-dataset (scripts/check_lerobot.sh)")
    from episode_recorder.layout import features_of, layout

    feats = features_of(layout("ry-h2", 6))
    w = LeRobotWriter(tmp_path, 30, feats, robot_type="cdf-glove+ry-h2", data_files_size_in_mb=0.01)  # 2 files
    rng = np.random.default_rng(1)
    for n, task in ((40, "stack cups"), (25, "transfer film roll")):
        w.add_episode({f.name: rng.random((n, len(f.names))) for f in feats}, task)
    code = ("from ledataset.datasets.lerobot_dataset import LeRobotDataset as D\n"
            f"d = D('local/cdf', root={str(tmp_path)!r})\n"
            "x = d[50]\n"
            "print(len(d), d.meta.total_episodes, int(x['episode_index']), x['task'], tuple(x['action'].shape))\n")
    run = subprocess.run([python, "-c", code], capture_output=True, text=True, timeout=300,
                         env={**os.environ, "HF_HUB_OFFLINE": "1"})
    assert run.returncode == 0, run.stderr[-2000:]
    # 65 frames, 2 episodes; frame 50 belongs to episode 1 with its task; action = 2 x 6 hand + 2 x 7 wrist
    assert "65 2 1 transfer film roll (26,)" in run.stdout, run.stdout
