"""Child process supervision: prefixed logs, restart with backoff, ordered clean stop.

Children are separate `cdf` processes started with subprocess (never fork
after a Zenoh session exists).  Output lines are prefixed with the child's
name.  A child that crashes is restarted after a backoff that doubles up to
`max_backoff_s` (reset once it has run for 10 s); `stop()` sends SIGTERM in
reverse start order, waits, and kills what is left, so no orphan remains.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import TextIO


@dataclass
class ChildSpec:
    name: str
    argv: list[str]
    restart: bool = True
    ready: str = ""              # wait for this text on stdout before starting the next child
    env: dict[str, str] = field(default_factory=dict)


@dataclass
class Child:
    spec: ChildSpec
    proc: subprocess.Popen | None = None
    started: float = 0.0
    restarts: int = 0
    backoff_s: float = 0.5
    exit_codes: list[int] = field(default_factory=list)
    ready: threading.Event = field(default_factory=threading.Event)


def cdf_argv(*args: str) -> list[str]:
    return [sys.executable, "-m", "cdf_cli", *args]


class Supervisor:
    def __init__(self, out: TextIO = sys.stdout, max_backoff_s: float = 10.0, quiet: bool = False):
        self.children: list[Child] = []
        self.out = out
        self.quiet = quiet
        self.max_backoff_s = max_backoff_s
        self.stopping = threading.Event()
        self._lock = threading.Lock()
        self._watch: threading.Thread | None = None
        self.lines: dict[str, list[str]] = {}

    def _print(self, name: str, line: str) -> None:
        self.lines.setdefault(name, []).append(line)
        if len(self.lines[name]) > 200:
            del self.lines[name][:100]
        if not self.quiet:
            with self._lock:
                self.out.write(f"[{name}] {line}")
                self.out.flush()

    def _spawn(self, child: Child) -> None:
        env = dict(os.environ, PYTHONUNBUFFERED="1", **child.spec.env)
        child.ready.clear()
        child.proc = subprocess.Popen(child.spec.argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                      env=env, stdin=subprocess.DEVNULL)
        child.started = time.monotonic()

        def pump(proc: subprocess.Popen) -> None:
            for line in proc.stdout:
                if child.spec.ready and child.spec.ready in line:
                    child.ready.set()
                self._print(child.spec.name, line)

        threading.Thread(target=pump, args=(child.proc,), daemon=True).start()

    def start(self, spec: ChildSpec, ready_timeout_s: float = 20.0) -> Child:
        child = Child(spec)
        self.children.append(child)
        self._spawn(child)
        if spec.ready and not child.ready.wait(ready_timeout_s):
            raise RuntimeError(f"{spec.name} did not become ready in {ready_timeout_s:.0f} s: "
                               + "".join(self.lines.get(spec.name, [])[-5:]))
        if self._watch is None:
            self._watch = threading.Thread(target=self._watchdog, daemon=True)
            self._watch.start()
        return child

    def _watchdog(self) -> None:
        while not self.stopping.wait(0.2):
            for child in list(self.children):
                proc = child.proc
                if proc is None or proc.poll() is None:
                    continue
                code = proc.returncode
                child.exit_codes.append(code)
                child.proc = None
                if self.stopping.is_set() or not child.spec.restart:
                    continue
                ran = time.monotonic() - child.started
                if ran > 10.0:
                    child.backoff_s = 0.5
                self._print(child.spec.name, f"exited with code {code} after {ran:.1f} s; restarting in "
                                             f"{child.backoff_s:.1f} s\n")
                delay = child.backoff_s
                child.backoff_s = min(self.max_backoff_s, child.backoff_s * 2)
                child.restarts += 1
                threading.Timer(delay, self._restart, args=(child,)).start()

    def _restart(self, child: Child) -> None:
        if not self.stopping.is_set():
            self._spawn(child)

    def stop(self, timeout_s: float = 5.0) -> dict[str, int]:
        """SIGTERM children in reverse start order, then SIGKILL stragglers; returns the final exit codes."""
        self.stopping.set()
        codes: dict[str, int] = {}
        for child in reversed(self.children):
            proc = child.proc
            if proc is None:
                codes[child.spec.name] = child.exit_codes[-1] if child.exit_codes else 0
                continue
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
                try:
                    proc.wait(timeout_s)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
                    self._print(child.spec.name, "did not stop in time: killed\n")
            codes[child.spec.name] = proc.returncode
        return codes
