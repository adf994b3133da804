"""Hand test helpers: an emulated Ruiyan hand process and the motor reports it prints."""

from __future__ import annotations

import json
import threading
import time

import numpy as np

from ..conftest import wait_for_line
from .glove import start_glove_emulator
from .wait import wait_until


def start_hand_emulator(procs, tmp_path, hand="ry-h2", *extra):
    link = str(tmp_path / f"hand-{hand}")
    proc = procs.cdf("emulate", "hand", hand, "--link", link, "--report-s", "0.1", *extra)
    wait_for_line(proc, "ready")
    return proc, link


class Reports:
    """Motor snapshots the hand emulator prints (--report-s), with arrival time (monotonic s)."""

    def __init__(self, proc):
        self.timed: list[tuple[float, dict]] = []
        threading.Thread(target=self._read, args=(proc,), daemon=True).start()

    def _read(self, proc):
        try:
            for line in proc.stdout:
                if line.startswith("{"):
                    self.timed.append((time.monotonic(), json.loads(line)["motors"]))
        except (ValueError, OSError):
            pass

    @property
    def items(self) -> list[dict]:
        return [m for _, m in list(self.timed)]

    def latest(self, after: float | None = None, timeout: float = 10.0) -> dict:
        """The newest report, waiting for one received after monotonic time `after` (default: any)."""
        since = -1.0 if after is None else after
        wait_until(lambda: self.timed and self.timed[-1][0] > since, timeout, "a hand emulator report")
        return self.timed[-1][1]

    def positions(self, after: float | None = None) -> np.ndarray:
        last = self.latest(after)
        return np.array([last[str(m)][0] for m in sorted(map(int, last))])


def rig(procs, router, tmp_path, pose="grasp", hand="ry-h2", hand_extra=(), bridge_extra=()):
    """Glove emulator + glove bridge + hand emulator + hand bridge (left side); (glove, bridge, hand emulator)."""
    _, glove_link = start_glove_emulator(procs, tmp_path, "--pose", pose, "--noise", "0", "--drift", "0")
    hand_emu, hand_link = start_hand_emulator(procs, tmp_path, hand, *hand_extra)
    glove = procs.cdf("glove", "--side", "left", "--port", glove_link, "--connect", router)
    wait_for_line(glove, "running")
    bridge = procs.cdf("hand", hand, "--side", "left", "--port", hand_link, "--connect", router, *bridge_extra)
    wait_for_line(bridge, "running")
    return glove, bridge, hand_emu
