"""Helpers for benchmarks that start real rig processes (router, emulators, bridges) on loopback."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable

import psutil

REPO = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, REPO)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_demo(seconds: float, tmp: str, *extra: str) -> tuple[subprocess.Popen, str, str]:
    """`cdf demo` for `seconds` on a free loopback port, saving tmp/demo.rrd and a JSON summary
    (output discarded); returns (process, its router endpoint, the summary file)."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    summary = os.path.join(tmp, f"summary-{time.monotonic_ns()}.json")
    argv = [sys.executable, "-m", "cdf_cli", "demo", "--duration", str(seconds), "--listen", ep,
            "--save", os.path.join(tmp, "demo.rrd"), "--summary", summary, *extra]
    return subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=REPO), ep, summary


class ChildCpu:
    """CPU time of every descendant of a process, sampled once a second on a thread.

    Per child (named by `name(cmdline)`): CPU seconds and wall seconds since it was first
    seen, so start-up before the first sample is left out.  Children with the same name
    (both sides' emulators) are summed under "NAME (xN)".  `stop()` returns them.
    """

    def __init__(self, pid: int, name: Callable[[list[str]], str]):
        self._parent = psutil.Process(pid)
        self._name = name
        self._seen: dict[int, tuple[str, psutil.Process, float, float]] = {}
        self.usage: dict[str, tuple[float, float]] = {}       # name -> (cpu seconds, wall seconds)
        self._last: dict[int, tuple[str, float, float, float]] = {}  # pid -> (name, cpu s, first seen, last seen)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    @staticmethod
    def _cpu(p: psutil.Process) -> float:
        t = p.cpu_times()
        return t.user + t.system

    def _run(self) -> None:
        while not self._stop.wait(1.0):
            try:
                children = self._parent.children(recursive=True)
            except psutil.Error:
                return                                           # the parent is gone
            for p in children:
                if p.pid not in self._seen:
                    with contextlib.suppress(psutil.Error):
                        self._seen[p.pid] = (self._name(p.cmdline()) or str(p.pid), p, self._cpu(p), time.monotonic())
            now = time.monotonic()
            for pid, (name, p, cpu0, t0) in list(self._seen.items()):
                with contextlib.suppress(psutil.Error):
                    self._last[pid] = (name, self._cpu(p) - cpu0, t0, now)   # an exited process keeps its last
            groups: dict[str, list[tuple[float, float, float]]] = {}
            for name, cpu, t0, t1 in self._last.values():
                groups.setdefault(name, []).append((cpu, t0, t1))
            # same-named processes (both sides' emulators, a restarted node) add up over the span they covered
            self.usage = {(f"{name} (x{len(g)})" if len(g) > 1 else name):
                          (sum(c for c, _, _ in g), max(t1 for _, _, t1 in g) - min(t0 for _, t0, _ in g))
                          for name, g in groups.items()}

    def stop(self) -> dict[str, tuple[float, float]]:
        """Stop sampling; per child name (cpu seconds, wall seconds)."""
        self._stop.set()
        self._thread.join()
        return dict(self.usage)


class Rig:
    """Starts `cdf` processes, waits for their ready line, stops them all (reverse order)."""

    def __init__(self) -> None:
        self.procs: list[subprocess.Popen] = []
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"

    def start(self, *args: str, ready: str = "", quiet: bool = True, drain: bool = True) -> subprocess.Popen:
        """Start `cdf ARGS`; wait for `ready` on stdout; drain stdout unless the caller reads it."""
        proc = subprocess.Popen([sys.executable, "-m", "cdf_cli", *args], stdout=subprocess.PIPE,
                                stderr=subprocess.DEVNULL if quiet else None, text=True, cwd=REPO)
        self.procs.append(proc)
        if ready:
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline:
                line = proc.stdout.readline()
                if ready in line:
                    break
                if not line and proc.poll() is not None:
                    raise RuntimeError(f"{args} exited {proc.returncode}")
        if drain:
            threading.Thread(target=lambda: [None for _ in proc.stdout], daemon=True).start()
        return proc

    def router(self) -> None:
        self.start("router", "--listen", self.endpoint, ready="listening")

    def stop(self, proc: subprocess.Popen) -> None:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(5)
            except subprocess.TimeoutExpired:
                proc.kill()

    def close(self) -> None:
        for proc in reversed(self.procs):
            self.stop(proc)
