"""Glove guardian: a tiny process that makes the glove safe when its bridge dies or hangs.

The bridge starts it (`start_guardian`) right after its own torque-off at
start, so every way of running a bridge (`cdf glove`, `cdf launch`, compose)
has one.  It runs in its own session (a terminal's Ctrl-C or Ctrl-Z does not
reach it) and talks to the bridge over one pipe, its stdin:

- `arm`: the bridge is about to torque a servo or play an LRA; from now on
  a heartbeat older than the timeout means the bridge is hung;
- `disarm`: the glove is safe again (torque off and LRAs off acknowledged),
  or the bridge is shutting down on purpose: a late heartbeat is harmless;
- `safe`: the bridge left the glove safe itself; the guardian exits at once.

End of file on the pipe without `safe` means the bridge is dead (the kernel
closes a killed process's pipe at once).  A heartbeat older than the timeout
while armed, with every thread of the bridge stopped (SIGSTOP, a debugger),
means hung; so does a heartbeat older than GRACE_S whatever the threads do
(deadlocked, stuck in a call, spinning, or a machine so loaded that the loop
cannot run).  A bridge that is only waiting, in a sleep or for a reply from a
board that is itself late, is not killed within GRACE_S: killing it would not
make the glove safer than its own timeouts do, and a restart costs seconds.  Then the guardian SIGKILLs the bridge (through a pidfd,
so never another process) and waits for its pipe to close.  Only then, with
the bridge certainly gone and its exclusive lock on the port released, it
opens the port with the bridge's own settings (so the line is never
re-bauded and no reply is ever split between two readers), writes torque off
and LRAs off, reports on stderr and exits.  A restarted bridge starts its own
guardian; its first writes are torque off and LRAs off too.

While the bridge lives the guardian never opens the port and never writes.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import signal
import subprocess
import sys
import time
from dataclasses import asdict
from pathlib import Path

from cdf_fabric.errors import DeviceError
from cdf_fabric.heartbeat import read_age_s, read_beat_ns
from cdf_fabric.priority import GLOVE_NICE, raise_priority

from .board import BoardConfig, GloveBoard

POLL_S = 0.005
KILL_WAIT_S = 2.0          # a SIGKILLed process is gone within milliseconds; this is a backstop
OPEN_WAIT_S = 1.0
# A bridge whose heartbeat is late but which is not stopped (waiting for a late board reply, starved
# by the scheduler, or stuck) gets this long before it counts as hung.
GRACE_S = 1.0
SAFE_ATTEMPTS = 5           # each already retries per transaction; a lost safe state is not an option


class GuardianHandle:
    """The bridge's end of the guardian pipe; every method is safe to call after the guardian is gone."""

    def __init__(self, proc: subprocess.Popen):
        self.proc = proc

    @property
    def pid(self) -> int:
        return self.proc.pid

    def wait_ready(self, timeout_s: float = 20.0) -> None:
        """Wait until the guardian watches; DeviceError (and no guardian left behind) if it does not start."""
        stdout = self.proc.stdout
        if stdout is None or stdout.closed:
            return
        ready, _, _ = select.select([stdout], [], [], timeout_s)
        line = stdout.readline() if ready else b""
        stdout.close()
        if not line.startswith(b"guardian ready"):
            self.proc.kill()
            self.proc.wait()
            raise DeviceError(f"the glove guardian did not start ({line.decode(errors='replace').strip() or 'no reply'})")

    def _say(self, word: str) -> None:
        try:
            assert self.proc.stdin is not None
            self.proc.stdin.write(f"{word}\n".encode())
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError, ValueError):
            pass

    def arm(self) -> None:
        self._say("arm")

    def disarm(self) -> None:
        self._say("disarm")

    def release(self, safe: bool) -> None:
        """End of the bridge: `safe` if it wrote torque off + LRAs off itself (the guardian then writes nothing)."""
        if safe:
            self._say("safe")
        try:
            assert self.proc.stdin is not None
            self.proc.stdin.close()
        except OSError:
            pass
        try:
            self.proc.wait(timeout=3.0)
        except subprocess.TimeoutExpired:
            pass   # it exits on its own once it has written; never block the bridge's exit on it


def start_guardian(board: BoardConfig, heartbeat: Path, timeout_s: float) -> GuardianHandle:
    """Start the guardian of this process (call `wait_ready` before torquing anything)."""
    cmd = [sys.executable, "-m", "glove_bridge.guardian", "--bridge-pid", str(os.getpid()),
           "--board", json.dumps(asdict(board)), "--heartbeat", str(heartbeat), "--timeout-s", str(timeout_s)]
    return GuardianHandle(subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                           start_new_session=True))


def _log(msg: str) -> None:
    print(f"cdf glove guardian: {msg}", file=sys.stderr, flush=True)


def make_safe(cfg: BoardConfig, heartbeat: Path) -> bool:
    """Open the port (retrying while the dead bridge's lock goes away) and write torque off + LRAs off."""
    dead_ns = time.time_ns()
    deadline = time.monotonic() + OPEN_WAIT_S
    board = GloveBoard(cfg)
    while True:
        try:
            board.open()
            break
        except DeviceError as exc:
            beat = read_beat_ns(heartbeat)
            if beat is not None and beat > dead_ns:     # beaten since ours died: a restarted bridge
                _log("a new bridge holds the port and beats: handing over without writing")
                return True
            if time.monotonic() >= deadline:
                _log(f"cannot open the port to make the glove safe: {exc}")
                return False
            time.sleep(POLL_S)
    try:
        return any(board.safe_state() for _ in range(SAFE_ATTEMPTS))   # stops at the first acknowledged pair
    finally:
        board.close()


def stopped(pid: int) -> bool:
    """True if every thread of pid is stopped (state T or t: SIGSTOP, a debugger) or the process is a zombie."""
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return True
    states = []
    for tid in tasks:
        try:
            with open(f"/proc/{pid}/task/{tid}/stat", "rb") as f:
                states.append(f.read().rsplit(b")", 1)[1].split()[0])
        except (OSError, IndexError):
            continue
    return all(state in (b"T", b"t", b"Z") for state in states)


def guard(bridge_pid: int, cfg: BoardConfig, heartbeat: Path, timeout_s: float,
          grace_s: float = GRACE_S) -> int:
    """Watch the bridge until it ends; make the glove safe unless it did so itself."""
    try:
        pidfd = os.pidfd_open(bridge_pid)
    except ProcessLookupError:
        pidfd = -1
    if pidfd < 0 or os.getppid() != bridge_pid:       # the bridge died before we watched it
        if pidfd >= 0:
            os.close(pidfd)
        return 0 if make_safe(cfg, heartbeat) else 1
    print("guardian ready", flush=True)
    os.close(1)                          # the bridge stopped reading; later messages go to stderr
    stdin = sys.stdin.fileno()
    armed, buffer, why = False, b"", ""
    while True:
        ready, _, _ = select.select([stdin], [], [], POLL_S)
        if ready:
            chunk = os.read(stdin, 256)
            if not chunk:
                why = "dead"
                break
            buffer += chunk
            *words, buffer = buffer.split(b"\n")
            for word in words:
                if word == b"arm":
                    armed = True
                elif word == b"disarm":
                    armed = False
                elif word == b"safe":
                    return 0
        if armed:
            age = read_age_s(heartbeat)
            if age is None or (age > timeout_s and (age > grace_s or stopped(bridge_pid))):
                why = f"hung (heartbeat {'missing' if age is None else f'{age * 1000:.0f} ms old'})"
                signal.pidfd_send_signal(pidfd, signal.SIGKILL)
                deadline = time.monotonic() + KILL_WAIT_S     # dead = its end of the pipe closed
                while time.monotonic() < deadline:
                    if select.select([stdin], [], [], POLL_S)[0] and not os.read(stdin, 256):
                        break
                break
    os.close(pidfd)
    ok = make_safe(cfg, heartbeat)
    _log(f"bridge pid {bridge_pid} {why}{', killed it' if why.startswith('hung') else ''}: "
         f"torque off + LRAs off {'written' if ok else 'NOT acknowledged'}")
    return 0 if ok else 1


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m glove_bridge.guardian", description=__doc__.split("\n")[0])
    p.add_argument("--bridge-pid", type=int, required=True)
    p.add_argument("--board", required=True, help="the bridge's BoardConfig as JSON (identical port settings)")
    p.add_argument("--heartbeat", required=True, type=Path)
    p.add_argument("--timeout-s", type=float, default=0.1)
    args = p.parse_args(argv)
    # Its lifetime is the bridge's: whoever stops the process tree stops the bridge, and the
    # guardian exits right after it (having written the safe state if the bridge could not).
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGTSTP):
        signal.signal(sig, signal.SIG_IGN)
    raise_priority(GLOVE_NICE)    # it inherits the bridge's; asked again in case it was started otherwise
    return guard(args.bridge_pid, BoardConfig(**json.loads(args.board)), args.heartbeat, args.timeout_s)


if __name__ == "__main__":
    sys.exit(main())
