"""SIGTERM stops a process whose main thread waits on the stop event (no deadlock in the handler).

A handler that calls Event.set() itself can run while the main thread holds the Event's lock
(inside Event.wait()) and then blocks forever: the nodes and emulators that "ignored SIGTERM"
at a test's teardown. The loop below spends most of its time inside that lock.
"""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LOOP = """
import sys, threading
sys.path.insert(0, {repo!r})
stop = threading.Event()
{install}
print("up", flush=True)
while not stop.wait(0):
    pass
"""
SAFE = "from cdf_fabric.stop_signals import stop_on_signals; stop_on_signals(stop)"


def stopped_within(install: str, processes: int = 12, timeout_s: float = 10.0) -> int:
    """How many of `processes` loops exit 0 within timeout_s of SIGTERM."""
    code = LOOP.format(repo=str(REPO), install=install)
    procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
             for _ in range(processes)]
    ok = 0
    try:
        for p in procs:
            assert p.stdout.readline().strip() == "up"
        for p in procs:
            p.send_signal(signal.SIGTERM)
        for p in procs:
            try:
                ok += p.wait(timeout_s) == 0
            except subprocess.TimeoutExpired:
                pass
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    return ok


def test_sigterm_stops_a_loop_waiting_on_the_stop_event():
    assert stopped_within(SAFE) == 12
