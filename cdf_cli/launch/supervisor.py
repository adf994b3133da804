"""Child process supervision: prefixed logs, fail-fast start, restart of crashed or hung children, clean stop.

Children are separate `cdf` processes started with subprocess (never fork
after a Zenoh session exists).  Output lines are prefixed with the child's
name; what the supervisor itself does (a crash, a hang, a restart, giving
up) is printed at once as a `[supervisor]` line, even when child output is
hidden.

- Start: `start()` waits for the child's ready text; a child that exits
  first is reported at once with its own last error line (`StartupError`),
  not after the ready timeout.
- Crash: a child that exits is restarted after a backoff that doubles from
  `initial_backoff_s` up to `max_backoff_s` (reset once it ran
  `stable_after_s`).
- Hang: a child whose heartbeat file (see cdf_fabric.heartbeat) has not been
  written for `hang_timeout_s` is killed (SIGKILL: a hung loop cannot act on
  SIGTERM) and then restarted like a crash.
- Crash loop: a child that ended `crash_limit` times within `crash_window_s`
  is not restarted again, and the supervisor says why (a restart loop would
  otherwise hide the fault, or clear latched faults again and again).
- Stop: `stop()` sends SIGTERM in reverse start order, waits, and kills what
  is left, so no orphan remains.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from cdf_fabric.errors import ConfigError, FabricError
from cdf_fabric.heartbeat import read_beat_ns


class StartupError(FabricError, RuntimeError):
    """A child failed before it became ready; the message carries the child's own error."""


STOP_PATIENCE_S = 5.0     # a child not exited this long after SIGTERM is killed (unless its spec says longer)


@dataclass(frozen=True)
class SupervisorConfig:
    """How children are kept running (defaults suit a lab rig)."""

    initial_backoff_s: float = 0.5   # first restart delay; doubles per crash
    max_backoff_s: float = 10.0      # cap of the restart delay
    stable_after_s: float = 10.0     # a child that ran this long starts again from initial_backoff_s
    crash_limit: int = 5             # ends within crash_window_s after which a child is given up
    crash_window_s: float = 60.0
    hang_timeout_s: float = 3.0      # heartbeat older than this: the child is hung (killed, restarted)
    ready_timeout_s: float = 20.0    # time a child has to print its ready text (and to beat once)
    poll_s: float = 0.1              # watchdog period

    def __post_init__(self) -> None:
        for name in ("initial_backoff_s", "max_backoff_s", "stable_after_s", "crash_window_s",
                     "hang_timeout_s", "ready_timeout_s", "poll_s"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not value > 0:
                raise ConfigError(f"supervisor {name} must be a positive number of seconds, got {value!r}")
        if not isinstance(self.crash_limit, int) or isinstance(self.crash_limit, bool) or self.crash_limit < 1:
            raise ConfigError(f"supervisor crash_limit must be a whole number >= 1, got {self.crash_limit!r}")


@dataclass
class ChildSpec:
    name: str
    argv: list[str]
    restart: bool = True
    ready: str = ""              # wait for this text on stdout before starting the next child
    env: dict[str, str] = field(default_factory=dict)
    heartbeat: Path | None = None    # the child's heartbeat file, if it is a fabric node
    # None: the supervisor's hang_timeout_s.  Longer for a best-effort child that runs at low CPU
    # priority (the monitor): on a saturated machine it is starved for seconds by design, not hung.
    hang_timeout_s: float | None = None
    stop_timeout_s: float | None = None    # None: stop()'s timeout; longer for the same niced children
    ready_timeout_s: float | None = None   # None: the supervisor's; longer for a niced child that compiles a lot


@dataclass
class Child:
    spec: ChildSpec
    proc: subprocess.Popen | None = None
    started: float = 0.0             # monotonic time of the current run's spawn
    started_ns: int = 0              # wall time of the same (heartbeats are wall clock)
    restarts: int = 0
    hangs: int = 0
    backoff_s: float = 0.5
    exit_codes: list[int] = field(default_factory=list)
    ends: deque[float] = field(default_factory=deque)     # monotonic times of unrequested ends
    restart_at: float | None = None
    kill_reason: str = ""            # why the supervisor killed the current run
    given_up: str = ""               # why it is no longer restarted
    starting: bool = False
    ready: threading.Event = field(default_factory=threading.Event)
    pump: threading.Thread | None = None


def cdf_argv(*args: str) -> list[str]:
    return [sys.executable, "-m", "cdf_cli", *args]


class Supervisor:
    """Starts, watches and stops a set of child processes (see the module docstring)."""

    def __init__(self, out: TextIO = sys.stdout, config: SupervisorConfig | None = None, quiet: bool = False):
        self.cfg = config or SupervisorConfig()
        self.children: list[Child] = []
        self.out = out
        self.quiet = quiet
        self.stopping = threading.Event()
        self._out_lock = threading.Lock()
        self._state = threading.Lock()           # spawning vs stopping
        self._watch: threading.Thread | None = None
        self.lines: dict[str, deque[str]] = {}
        self.events: deque[str] = deque(maxlen=200)

    # output --------------------------------------------------------------
    def _print(self, name: str, line: str) -> None:
        self.lines.setdefault(name, deque(maxlen=100)).append(line)
        if not self.quiet:
            with self._out_lock:
                self.out.write(f"[{name}] {line}")
                self.out.flush()

    def event(self, name: str, text: str) -> None:
        """Report what the supervisor did to a child, at once (also when child output is quiet)."""
        line = f"{name}: {text}"
        self.events.append(line)
        with self._out_lock:
            self.out.write(f"[supervisor] {line}\n")
            self.out.flush()

    def last_error(self, name: str) -> str:
        """The child's most telling recent output line (its error, if it printed one)."""
        lines = [ln.strip() for ln in self.lines.get(name, ()) if ln.strip()]
        for line in reversed(lines):
            if "error" in line.lower() or "exception" in line.lower():
                return line
        return lines[-1] if lines else "(no output)"

    # running -------------------------------------------------------------
    def _spawn(self, child: Child) -> None:
        env = dict(os.environ, PYTHONUNBUFFERED="1", **child.spec.env)
        child.ready.clear()
        child.kill_reason = ""
        child.started_ns = time.time_ns()
        child.proc = subprocess.Popen(child.spec.argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                      env=env, stdin=subprocess.DEVNULL)
        child.started = time.monotonic()

        def pump(proc: subprocess.Popen) -> None:
            for line in proc.stdout:
                if child.spec.ready and child.spec.ready in line:
                    child.ready.set()
                self._print(child.spec.name, line)

        child.pump = threading.Thread(target=pump, args=(child.proc,), daemon=True)
        child.pump.start()

    def start(self, spec: ChildSpec) -> Child:
        """Start a child and wait for its ready text; StartupError at once if it exits first."""
        child = Child(spec, backoff_s=self.cfg.initial_backoff_s, starting=True)
        self.children.append(child)
        with self._state:
            if self.stopping.is_set():
                raise StartupError(f"{spec.name}: not started, the supervisor is stopping")
            self._spawn(child)
        try:
            if spec.ready:
                self._await_ready(child)
        finally:
            child.starting = False
        if self._watch is None:
            self._watch = threading.Thread(target=self._watchdog, name="supervisor", daemon=True)
            self._watch.start()
        return child

    def _ready_timeout_s(self, child: Child) -> float:
        return self.cfg.ready_timeout_s if child.spec.ready_timeout_s is None else child.spec.ready_timeout_s

    def _await_ready(self, child: Child) -> None:
        timeout_s = self._ready_timeout_s(child)
        deadline = time.monotonic() + timeout_s
        proc = child.proc
        while not child.ready.wait(0.05):
            if proc.poll() is not None:
                if child.pump is not None:
                    child.pump.join(2.0)          # collect the child's last words
                if child.ready.is_set():
                    break                         # ready line and exit raced; the watchdog sees the exit
                child.exit_codes.append(proc.returncode)
                child.proc = None
                raise StartupError(f"{child.spec.name} failed at startup (exit code {proc.returncode}): "
                                   f"{self.last_error(child.spec.name)}")
            if time.monotonic() > deadline:
                raise StartupError(f"{child.spec.name} did not become ready in {timeout_s:.0f} s "
                                   f"(last output: {self.last_error(child.spec.name)})")

    def _watchdog(self) -> None:
        last = time.monotonic()
        while not self.stopping.wait(self.cfg.poll_s):
            now = time.monotonic()
            # The watchdog itself got no CPU for a while: the whole machine stalled, so a stale
            # heartbeat now says nothing about one child. Judge hangs again from the next round.
            starved = now - last > self.cfg.poll_s + self.cfg.hang_timeout_s / 2
            last = now
            for child in list(self.children):
                if child.starting or child.given_up:
                    continue
                try:
                    self._check(child, judge_hang=not starved)
                except OSError as exc:    # a failed spawn (e.g. fd exhaustion) is reported, the watch goes on
                    self.event(child.spec.name, f"could not be restarted: {exc}")
                    child.restart_at = time.monotonic() + self.cfg.max_backoff_s

    def _check(self, child: Child, judge_hang: bool = True) -> None:
        proc = child.proc
        if proc is None:
            if child.restart_at is not None and time.monotonic() >= child.restart_at:
                with self._state:
                    if self.stopping.is_set():
                        return
                    child.restart_at = None
                    child.restarts += 1
                    self._spawn(child)
                self.event(child.spec.name, f"restarted (restart {child.restarts})")
            return
        code = proc.poll()
        if code is None:
            reason = self._hung(child) if judge_hang and not child.kill_reason else ""
            if reason:
                child.kill_reason = reason
                child.hangs += 1
                self.event(child.spec.name, f"{reason}: killing it")
                proc.kill()
            return
        self._ended(child, code)

    def _hung(self, child: Child) -> str:
        """Why the running child counts as hung, or '' (only children with a heartbeat file are judged)."""
        path = child.spec.heartbeat
        if path is None:
            return ""
        beat = read_beat_ns(path)
        if beat is None or beat < child.started_ns:
            running = time.monotonic() - child.started
            if running > self._ready_timeout_s(child) + (child.spec.hang_timeout_s or self.cfg.hang_timeout_s):
                return f"no heartbeat in {running:.1f} s since it started (hung)"
            return ""
        age = (time.time_ns() - beat) / 1e9
        if age > (child.spec.hang_timeout_s or self.cfg.hang_timeout_s):
            return f"heartbeat stopped {age:.1f} s ago (hung)"
        return ""

    def _ended(self, child: Child, code: int) -> None:
        child.exit_codes.append(code)
        child.proc = None
        if self.stopping.is_set():
            return
        now = time.monotonic()
        ran = now - child.started
        how = f"killed after {ran:.1f} s ({child.kill_reason})" if child.kill_reason else \
            f"exited with code {code} after {ran:.1f} s ({self.last_error(child.spec.name)})"
        if not child.spec.restart:
            self.event(child.spec.name, f"{how}; not restarted (restart off)")
            child.given_up = "restart off"
            return
        child.ends.append(now)
        while child.ends and now - child.ends[0] > self.cfg.crash_window_s:
            child.ends.popleft()
        if len(child.ends) >= self.cfg.crash_limit:
            child.given_up = (f"ended {len(child.ends)} times in {self.cfg.crash_window_s:.0f} s "
                              f"(crash limit {self.cfg.crash_limit}); last: {how}")
            self.event(child.spec.name, f"{child.given_up}; giving up: not restarting it")
            return
        if ran > self.cfg.stable_after_s:
            child.backoff_s = self.cfg.initial_backoff_s
        delay = child.backoff_s
        child.backoff_s = min(self.cfg.max_backoff_s, child.backoff_s * 2)
        child.restart_at = now + delay
        self.event(child.spec.name, f"{how}; restarting in {delay:.1f} s")

    def given_up(self) -> dict[str, str]:
        """Children no longer restarted, with the reason."""
        return {c.spec.name: c.given_up for c in self.children if c.given_up}

    def stop(self, timeout_s: float = STOP_PATIENCE_S) -> dict[str, int]:
        """SIGTERM children in reverse start order, then SIGKILL stragglers; returns the final exit codes."""
        with self._state:
            self.stopping.set()
        if self._watch is not None and self._watch is not threading.current_thread():
            self._watch.join(2.0)
        codes: dict[str, int] = {}
        for child in reversed(self.children):
            proc = child.proc
            if proc is None:
                codes[child.spec.name] = child.exit_codes[-1] if child.exit_codes else 0
                continue
            if proc.poll() is None:
                proc.send_signal(signal.SIGCONT)      # a stopped child cannot act on SIGTERM
                proc.send_signal(signal.SIGTERM)
                asked = time.monotonic()
                patience = child.spec.stop_timeout_s or timeout_s
                try:
                    proc.wait(patience)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
                    self.event(child.spec.name, f"did not stop within {patience:g} s of SIGTERM: killed "
                                                f"(last output: {self.last_error(child.spec.name)})")
                else:
                    if proc.returncode == -signal.SIGTERM and child.spec.ready and not child.ready.is_set():
                        # killed by the signal's default action before its ready line: a node installs its
                        # handler when it opens the fabric, so it stopped as asked with nothing to clean up.
                        # After ready, -SIGTERM stays a failure (it died in its own shutdown, e.g. a flush).
                        self.event(child.spec.name, "stopped by SIGTERM while still starting")
                        codes[child.spec.name] = 0
                        continue
                    if proc.returncode != 0:
                        if child.pump is not None:
                            child.pump.join(1.0)      # its last words
                        self.event(child.spec.name, f"exit code {proc.returncode} after SIGTERM "
                                                    f"({time.monotonic() - asked:.1f} s; last output: "
                                                    f"{self.last_error(child.spec.name)})")
            codes[child.spec.name] = proc.returncode
        return codes
