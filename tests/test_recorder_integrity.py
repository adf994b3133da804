"""A failed episode write leaves the dataset exactly as it was (issue 13 item 6).

Failures are injected at every single file-system step of a commit, then made
real: a full tmpfs and a read-only remount (root only; skipped elsewhere).
"""

from __future__ import annotations

import errno
import os
import subprocess
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from episode_recorder import commit as commit_mod
from episode_recorder.lerobot_writer import Feature, LeRobotWriter, data_file

FEATS = [Feature("observation.state", ("a", "b", "c")), Feature("action", ("x",))]


def snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def episode(n: int, seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {"observation.state": rng.random((n, 3)), "action": rng.random((n, 1))}


def check_consistent(root: Path) -> None:
    """Every index once, episodes' ranges point at their own rows, totals agree."""
    w = LeRobotWriter(root, 30, FEATS)
    rows = [pq.read_table(root / data_file(i)).to_pylist() for i in range(w.file_index + 1)]
    rows = [r for file in rows for r in file]
    assert [r["index"] for r in rows] == list(range(w.total_frames))
    for e in w.episodes:
        mine = [r for r in rows if r["episode_index"] == e["episode_index"]]
        assert [r["index"] for r in mine] == list(range(e["dataset_from_index"], e["dataset_to_index"]))
    assert len(w.sidecar) == len(w.episodes)


class Injected(OSError):
    pass


def inject(monkeypatch, fail_at: int) -> list[int]:
    """Make the fail_at-th file-system step of a commit raise ENOSPC. Returns the step counter."""
    calls = [0]

    def wrap(fn):
        def step(*args):
            calls[0] += 1
            if calls[0] == fail_at:
                raise Injected(errno.ENOSPC, "No space left on device (injected)")
            return fn(*args)
        return step

    monkeypatch.setattr(commit_mod, "_write", wrap(commit_mod._write))
    monkeypatch.setattr(commit_mod, "_replace", wrap(commit_mod._replace))
    monkeypatch.setattr(commit_mod, "_link", wrap(commit_mod._link))
    return calls


@pytest.mark.parametrize("rollover", [False, True])
def test_failure_at_every_step_leaves_dataset_unchanged(tmp_path, monkeypatch, rollover):
    monkeypatch.setattr(commit_mod, "_fsync", lambda fd: None)     # durability is not what this test is about
    size = 0.0005 if rollover else 100.0          # rollover: the failing episode starts a new data file
    fail_at = 1
    while True:
        root = tmp_path / f"ds{fail_at}"
        w = LeRobotWriter(root, 30, FEATS, data_files_size_in_mb=size)
        w.add_episode(episode(40, 0), "first")
        w.add_episode(episode(30, 1), "second")
        before, frames = snapshot(root), w.total_frames
        with monkeypatch.context() as m:
            calls = inject(m, fail_at)
            try:
                w.add_episode(episode(90, 2), "a new task")
                succeeded = True
            except Injected:
                succeeded = False
        if succeeded:
            assert calls[0] < fail_at
            break
        assert snapshot(root) == before, f"failure at step {fail_at} changed the dataset"
        assert w.total_frames == frames and w.tasks == ["first", "second"] and len(w.sidecar) == 2
        # the same writer and a resumed one both continue where the dataset really ends
        assert w.add_episode(episode(20, 3), "third") == 2
        check_consistent(root)
        fail_at += 1
    assert fail_at > 8, "every step of the commit was exercised"


def test_crash_mid_commit_is_rolled_back_on_resume(tmp_path, monkeypatch):
    monkeypatch.setattr(commit_mod, "_fsync", lambda fd: None)
    for fail_at in range(8, 21):                  # every step after the journal is in place (6 files)
        root = tmp_path / f"ds{fail_at}"
        w = LeRobotWriter(root, 30, FEATS)
        w.add_episode(episode(40, 0), "first")
        before = snapshot(root)
        with monkeypatch.context() as m:
            inject(m, fail_at)
            m.setattr(commit_mod, "recover", lambda root: False)    # the process died: no rollback ran
            with pytest.raises(Injected):
                w.add_episode(episode(90, 2), "second")
        resumed = LeRobotWriter(root, 30, FEATS)
        assert snapshot(root) == before, f"crash at step {fail_at} not rolled back"
        assert resumed.add_episode(episode(10, 3), "third") == 1
        check_consistent(root)


def test_orphan_rows_of_an_old_writer_are_not_reused(tmp_path):
    import pyarrow as pa

    w = LeRobotWriter(tmp_path, 30, FEATS)
    w.add_episode(episode(40, 0), "first")
    table = pq.read_table(tmp_path / data_file(0))
    orphans = table.slice(0, 25).set_column(table.schema.get_field_index("index"), "index",
                                            pa.array(range(40, 65), pa.int64()))
    pq.write_table(pa.concat_tables([table, orphans]), tmp_path / data_file(0))   # what main left behind
    LeRobotWriter(tmp_path, 30, FEATS).add_episode(episode(30, 1), "second")
    check_consistent(tmp_path)


def _mount_tmpfs(path: Path, size: str) -> None:
    if os.geteuid() != 0:
        pytest.skip("a real full / read-only file system needs root to mount a tmpfs")
    path.mkdir()
    run = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True)
    if run.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {run.stderr.decode().strip()}")


@pytest.fixture
def small_fs(tmp_path):
    mnt = tmp_path / "mnt"
    _mount_tmpfs(mnt, "1m")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], check=False)


def test_real_disk_full_and_read_only_leave_dataset_unchanged(small_fs):
    root = small_fs / "ds"
    w = LeRobotWriter(root, 30, FEATS)
    for i in range(3):
        w.add_episode(episode(100, i), "t")
    before, frames = snapshot(root), w.total_frames
    with pytest.raises(OSError) as exc:
        w.add_episode(episode(60000, 9), "too big")        # ~1.4 MB of floats on a 1 MB disk
    assert exc.value.errno == errno.ENOSPC
    assert snapshot(root) == before and w.total_frames == frames
    subprocess.run(["mount", "-o", "remount,ro", str(small_fs)], check=True)
    with pytest.raises(OSError) as exc:
        w.add_episode(episode(10, 10), "t")
    assert exc.value.errno == errno.EROFS
    assert snapshot(root) == before
    subprocess.run(["mount", "-o", "remount,rw", str(small_fs)], check=True)
    assert w.add_episode(episode(10, 11), "t") == 3
    check_consistent(root)


def test_an_episode_still_encoding_at_shutdown_is_spilled_not_lost(tmp_path, monkeypatch):
    import tempfile
    import threading

    from episode_recorder.saver import Job, Saver

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    writer = LeRobotWriter(tmp_path / "ds", 30, [Feature("observation.state", ("a", "b"))])
    release, events = threading.Event(), []
    saver = Saver(writer, events.append)

    def videos():
        release.wait(10)            # the encoders are still draining when the recorder has to stop
        return {}, {}

    saver.submit(Job({"observation.state": np.ones((5, 2))}, "task", False, videos=videos))
    spilled = saver.close(timeout_s=0.5)
    release.set()
    assert len(spilled) == 1 and Path(spilled[0]).exists(), events
    assert np.load(spilled[0])["observation__state"].shape == (5, 2)
