"""The running recorder: time base, control answers, slow and full disks (issue 13 items 7-8, 12.12, 20.1).

One emulated tracker is the only stream: these tests are about the recorder's
clock and its disk, not about the rig.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from .conftest import wait_for_line
from .helpers.recorder import EventLog
from .helpers.wait import wait_until


def _data(root: Path) -> dict[str, np.ndarray]:
    table = pq.read_table(root / "data/chunk-000/file-000.parquet")
    return {name: np.asarray(table.column(name).to_pylist()) for name in table.column_names}


def _tracker(procs, router):
    wait_for_line(procs.cdf("tracker", "--connect", router), "running")


def _control(session, action: str, timeout: float = 3.0) -> list[str]:
    return [r.ok.payload.to_bytes().decode() for r in session.get(f"recorder/control?action={action}",
                                                                  timeout=timeout) if r.ok is not None]


def _frames_in_status(session) -> int:
    text = _control(session, "status")[0]
    return int(text.split("recording (")[1].split(" ")[0]) if "recording (" in text else -1


def test_a_stalled_recorder_keeps_every_slot_on_the_grid(procs, router, tmp_path):
    _tracker(procs, router)
    out = tmp_path / "ds"
    # 5 s: the stall below lands inside the episode even when this process reads the line late
    rec = procs.cdf("record", "--out", str(out), "--fps", "30", "--duration", "5", "--connect", router)
    wait_for_line(rec, "recording (", timeout=20)
    time.sleep(0.5)
    rec.send_signal(signal.SIGSTOP)                 # the machine stalls for 1 s mid-episode
    time.sleep(1.0)
    rec.send_signal(signal.SIGCONT)
    assert rec.wait(30) == 0, rec.stderr.read()
    d = _data(out)
    assert len(d["timestamp"]) == 150, "5 s of wall time at 30 fps: every slot, none squeezed out"
    assert np.allclose(np.diff(d["timestamp"]), 1 / 30, atol=1e-4), "timestamps on the fps grid (LeRobot's check)"
    sample_t = d["observation.timing"][:, 0]
    late = d["observation.timing"][:, 1]
    assert np.all(np.diff(sample_t) >= 0) and np.max(np.diff(sample_t)) >= 0.9, "the stall is in the sample times"
    assert late.sum() >= 25, f"the ~30 slots of the stall are flagged late ({late.sum()})"
    lag = sample_t - d["timestamp"]
    clear = np.abs(lag - 1 / 30) > 2e-3                       # away from the threshold (float32 rounding)
    assert np.array_equal(late[clear] > 0, lag[clear] > 1 / 30), "late means sampled more than a period late"
    qa = json.loads((out / "meta/cdf_episodes.json").read_text())[0]["qa"]
    assert qa["late_slots"] == int(late.sum()) and qa["slots"] == 150


def test_slow_disk_stalls_no_query_and_no_sampling(procs, router, tmp_path, zsession):
    _tracker(procs, router)
    out = tmp_path / "ds"
    rec = procs.cdf("record", "--out", str(out), "--inject-write-delay", "4", "--connect", router)
    wait_for_line(rec, "ready", timeout=20)
    s = zsession(router)
    events = EventLog(zsession(router))
    assert _control(s, "stop") == ["error: not recording"]
    assert _control(s, "jump")[0].startswith("error: unknown action 'jump'")
    assert _control(s, "start")[0].startswith("recording")
    assert _control(s, "start") == ["error: already recording"]
    wait_until(lambda: _frames_in_status(s) >= 15, what="15 frames")
    stop = _control(s, "stop", timeout=2.0)             # the write takes 4 s: answered at once or not at all
    assert stop and stop[0].startswith("stopped episode 0: "), stop
    status = _control(s, "status", timeout=2.0)[0]
    assert "writing 1" in status and not events.items, status
    assert _control(s, "start", timeout=2.0)[0].startswith("recording"), "a new episode starts while writing"
    first = _frames_in_status(s)
    wait_until(lambda: _frames_in_status(s) >= first + 15, what="sampling goes on during the write")
    assert not events.items, "still writing"
    saved = events.wait(1)[0]
    assert saved["event"] == "saved" and saved["episode"] == 0 and saved["frames"] >= 15
    # the command-line client: status, then a stop that waits for the write's event
    cli = [sys.executable, "-m", "cdf_cli", "record"]
    run = subprocess.run([*cli, "status", "--connect", router], capture_output=True, text=True, timeout=30)
    assert run.returncode == 0 and run.stdout.startswith("recording ("), run.stdout + run.stderr
    run = subprocess.run([*cli, "stop", "--connect", router], capture_output=True, text=True, timeout=30)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "stopped episode 1: " in run.stdout and "saved episode 1 (" in run.stdout, run.stdout
    run = subprocess.run([*cli, "stop", "--connect", router], capture_output=True, text=True, timeout=30)
    assert run.returncode == 1 and "error: not recording" in run.stdout
    rec.send_signal(signal.SIGTERM)
    assert rec.wait(20) == 0
    info = json.loads((out / "meta/info.json").read_text())
    assert info["total_episodes"] == 2


def test_an_unwritable_directory_is_refused_before_recording(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    cases = [blocker / "ds"]
    if os.geteuid() == 0:
        ro = tmp_path / "ro"
        ro.mkdir()
        if subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=1m", "tmpfs", str(ro)]).returncode == 0:
            cases.append(ro / "ds")
    try:
        for out in cases:
            run = subprocess.run([sys.executable, "-m", "cdf_cli", "record", "--out", str(out), "--duration", "1"],
                                 capture_output=True, text=True, timeout=30)
            assert run.returncode == 2, run.stderr
            assert "Traceback" not in run.stderr and f"cannot write episodes to {out}" in run.stderr, run.stderr
    finally:
        if len(cases) > 1:
            subprocess.run(["umount", "-l", str(tmp_path / "ro")], check=False)


@pytest.fixture
def small_disk(tmp_path):
    if os.geteuid() != 0:
        pytest.skip("a real full disk needs root to mount a tmpfs")
    mnt = tmp_path / "disk"
    mnt.mkdir()
    run = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", str(mnt)], capture_output=True)
    if run.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {run.stderr.decode().strip()}")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], check=False)


def _fill(path: Path) -> None:
    with open(path, "wb") as f:
        try:
            while True:
                f.write(b"\0" * 65536)
                f.flush()
        except OSError as exc:
            assert exc.errno == errno.ENOSPC


def test_disk_full_mid_episode_keeps_the_partial_episode(procs, router, small_disk, zsession):
    _tracker(procs, router)
    out = small_disk / "ds"
    rec = procs.cdf("record", "--out", str(out), "--connect", router)
    wait_for_line(rec, "ready", timeout=20)
    s = zsession(router)
    events = EventLog(zsession(router))
    assert _control(s, "start")[0].startswith("recording")
    wait_until(lambda: _frames_in_status(s) >= 10, what="10 frames")
    _control(s, "stop")
    assert events.wait(1)[0]["event"] == "saved"
    episode0 = _data(out)
    assert _control(s, "start")[0].startswith("recording")
    wait_until(lambda: _frames_in_status(s) >= 10, what="10 frames")
    filler = small_disk / "filler"
    _fill(filler)                                          # someone else fills the disk mid-episode
    failed = events.wait(2)[1]
    assert failed["event"] == "failed" and "No space left" in failed["reason"], failed
    refused = _control(s, "start")[0]
    assert refused.startswith("error: cannot record: not enough free space"), refused
    filler.unlink()                                        # room again: the kept frames are written
    saved = events.wait(3)[2]
    assert saved["event"] == "saved" and saved["episode"] == 1 and saved["partial"], saved
    d = _data(out)
    n0 = len(episode0["index"])
    for name, values in episode0.items():
        assert np.array_equal(d[name][:n0], values), f"episode 0 unchanged ({name})"
    assert np.array_equal(d["index"], np.arange(len(d["index"])))
    sidecar = json.loads((out / "meta/cdf_episodes.json").read_text())
    assert [e["partial"] for e in sidecar] == [False, True] and sidecar[1]["end_reason"] == "disk nearly full"
    rec.send_signal(signal.SIGTERM)
    assert rec.wait(20) == 0
