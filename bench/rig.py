"""Helpers for benchmarks that start real rig processes (router, emulators, bridges) on loopback."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time

REPO = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, REPO)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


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
