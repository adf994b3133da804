"""Heartbeat files: format, ageing, the shell health check, and who beats (the node's loop)."""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest

from cdf_fabric import heartbeat as hbmod
from cdf_fabric.heartbeat import Heartbeat, format_beat, heartbeat_dir, heartbeat_path, read_age_s
from cdf_fabric.node import Node, NodeIdentity
from cdf_fabric.session import ZenohConfig

from .conftest import wait_for_line
from .helpers.wait import wait_until

SHELL_CHECK = 'test $(( $(date +%s%N) - $(cat "$1") )) -lt 3000000000'


def test_file_is_twenty_bytes_of_wall_clock_ns(tmp_path: Path) -> None:
    hb = Heartbeat(tmp_path / "sub" / "glove.left.hb")      # the directory is created
    data = (tmp_path / "sub" / "glove.left.hb").read_bytes()
    assert len(data) == 20 and data.endswith(b"\n") and data[:19].isdigit()
    assert abs(int(data) - time.time_ns()) < 5e9
    hb.close()
    hb.close()


def test_age_grows_when_beats_stop_and_resets_on_beat(tmp_path: Path) -> None:
    path = tmp_path / "x.both.hb"
    hb = Heartbeat(path)
    first = read_age_s(path)
    assert first is not None and first >= 0
    wait_until(lambda: read_age_s(path) > first + 0.1, what="age to grow")
    hb.beat()
    assert read_age_s(path) < first + 0.1
    hb.close()
    # closed: the file stays, and keeps ageing
    aged = read_age_s(path)
    wait_until(lambda: read_age_s(path) > aged + 0.02, what="age to grow after close")


def test_beats_are_rate_limited_to_one_per_10_ms(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    clock = {"mono": 1_000_000_000, "wall": 1_765_000_000_000_000_000}
    monkeypatch.setattr(hbmod.time, "monotonic_ns", lambda: clock["mono"])
    monkeypatch.setattr(hbmod.time, "time_ns", lambda: clock["wall"])
    path = tmp_path / "r.both.hb"
    hb = Heartbeat(path)
    assert int(path.read_bytes()) == clock["wall"]
    clock["mono"] += 9_000_000
    clock["wall"] += 9_000_000
    hb.beat()
    assert int(path.read_bytes()) == clock["wall"] - 9_000_000      # under 10 ms: not written
    clock["mono"] += 1_000_000
    hb.beat()
    assert int(path.read_bytes()) == clock["wall"]
    hb.close()


def test_unreadable_files_read_as_none(tmp_path: Path) -> None:
    assert read_age_s(tmp_path / "missing.hb") is None
    (tmp_path / "bad.hb").write_bytes(b"not a number at all\n")
    assert read_age_s(tmp_path / "bad.hb") is None
    (tmp_path / "short.hb").write_bytes(b"12\n")
    assert read_age_s(tmp_path / "short.hb") is None


def test_shell_one_liner_reads_the_file(tmp_path: Path) -> None:
    fresh = tmp_path / "fresh.hb"
    hb = Heartbeat(fresh)
    stale = tmp_path / "stale.hb"
    stale.write_bytes(format_beat(time.time_ns() - 10_000_000_000))
    assert subprocess.run(["sh", "-c", SHELL_CHECK, "sh", str(fresh)]).returncode == 0
    assert subprocess.run(["sh", "-c", SHELL_CHECK, "sh", str(stale)]).returncode == 1
    hb.close()


def test_path_and_directory_rules(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    ident = NodeIdentity("glove", "left")
    assert heartbeat_path(ident, "", tmp_path) == tmp_path / "glove.left.hb"
    assert heartbeat_path(ident, "lab1/rig2", tmp_path) == tmp_path / "lab1_rig2__glove.left.hb"
    monkeypatch.setenv("CDF_HEARTBEAT_DIR", str(tmp_path / "explicit"))
    assert heartbeat_dir() == tmp_path / "explicit"
    monkeypatch.delenv("CDF_HEARTBEAT_DIR")
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path / "run"))
    assert heartbeat_dir() == tmp_path / "run" / "cdf"
    monkeypatch.delenv("XDG_RUNTIME_DIR")
    assert heartbeat_dir() == Path(f"/tmp/cdf-{os.getuid()}")


def test_node_loop_beats_and_a_hung_loop_stops_beating(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The status thread keeps running while the loop is stuck: only the loop may beat."""
    monkeypatch.setenv("CDF_HEARTBEAT_DIR", str(tmp_path))
    stuck = threading.Event()
    release = threading.Event()
    cycles = {"n": 0}

    def step() -> None:
        cycles["n"] += 1
        if cycles["n"] == 20:
            stuck.set()
            release.wait(10)

    node = Node(NodeIdentity("looper", "left"), ZenohConfig(mode="peer"), status_period_s=0.05,
                handle_signals=False)
    with node:
        path = heartbeat_path(node.identity, "")
        worker = threading.Thread(target=node.run_loop, args=(200.0, step))
        worker.start()
        try:
            assert wait_until(stuck.is_set, what="loop to reach its stuck cycle")
            wait_until(lambda: read_age_s(path) > 0.3, what="heartbeat to age while the loop is stuck")
            assert node._status_thread is not None and node._status_thread.is_alive()
            release.set()
            wait_until(lambda: read_age_s(path) < 0.1, what="heartbeat to resume")
        finally:
            release.set()
            node.stop.set()
            worker.join(5)


def test_event_driven_node_beats_while_waiting(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CDF_HEARTBEAT_DIR", str(tmp_path))
    with Node(NodeIdentity("waiter", "both"), ZenohConfig(mode="peer", namespace="lab/r1"),
              handle_signals=False) as node:
        path = tmp_path / "lab_r1__waiter.both.hb"
        before = path.read_bytes()
        node.wait(0.3)
        assert path.read_bytes() != before
        assert read_age_s(path) < 0.2


def test_sigstopped_process_stops_beating(procs, router, tmp_path: Path) -> None:
    env = {"CDF_HEARTBEAT_DIR": str(tmp_path)}
    talker = procs.helper("talker", "--side", "right", "--hz", "100", "--connect", router, env=env)
    wait_for_line(talker, "talker ready")
    path = tmp_path / "talker.right.hb"
    wait_until(lambda: (age := read_age_s(path)) is not None and age < 0.1, what="talker heartbeat")
    os.kill(talker.pid, signal.SIGSTOP)
    try:
        wait_until(lambda: read_age_s(path) > 0.5, what="a stopped process's heartbeat to age")
        assert subprocess.run(["sh", "-c", SHELL_CHECK, "sh", str(path)]).returncode == 0   # < 3 s: still healthy
    finally:
        os.kill(talker.pid, signal.SIGCONT)
    wait_until(lambda: read_age_s(path) < 0.1, what="heartbeat to resume after SIGCONT")
