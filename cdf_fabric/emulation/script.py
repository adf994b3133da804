"""A keyframed operator script that several emulators play on one wall clock.

File (JSON): {"start_ns": wall-clock ns of t = 0 (0: not started yet),
"keyframes": [{"t": s, "left": {"pos": [x, y, z], "quat": [x, y, z, w],
"pose": glove pose name}, "right": {...}}, ...]} with t increasing.  Before
the start and before the first keyframe every side holds the first keyframe;
after the last it holds the last.  Between two keyframes positions are
interpolated linearly, orientations by normalised lerp and the glove pose is
blended, all with a smooth start and stop.

The file is watched (mtime, every 0.2 s): the orchestrator writes it with
start_ns 0 before the emulators start, and rewrites it with the real start
time once everything is up, so the tracker and both gloves play the same
timeline.
"""

from __future__ import annotations

import json
import math
import os
import threading
import time
from dataclasses import dataclass

RELOAD_S = 0.2


@dataclass(frozen=True)
class ScriptSample:
    """One side at one instant: wrist pose and the glove pose blend (pose_a -> pose_b by u)."""

    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    pose_a: str
    pose_b: str
    u: float


def _smooth(u: float) -> float:
    return 0.5 - 0.5 * math.cos(math.pi * min(1.0, max(0.0, u)))


def _nlerp(a, b, u: float) -> tuple[float, ...]:
    if sum(x * y for x, y in zip(a, b, strict=True)) < 0:
        b = [-x for x in b]
    q = [x + (y - x) * u for x, y in zip(a, b, strict=True)]
    n = math.sqrt(sum(x * x for x in q)) or 1.0
    return tuple(x / n for x in q)


def load_script(path: str) -> dict:
    """Read and check a script file (ValueError on a malformed one)."""
    with open(path) as f:
        data = json.load(f)
    frames = data.get("keyframes")
    if not isinstance(frames, list) or not frames:
        raise ValueError(f"{path}: no keyframes")
    times = [float(k["t"]) for k in frames]
    if any(b < a for a, b in zip(times, times[1:], strict=False)):
        raise ValueError(f"{path}: keyframe times must not decrease")
    return data


class OperatorScript:
    """The script in a file, reloaded when the file changes; `sample(side)` at the current wall time."""

    def __init__(self, path: str):
        self.path = path
        self._lock = threading.Lock()
        self._mtime = 0.0
        self._checked = 0.0
        self._data = load_script(path)
        self._mtime = os.stat(path).st_mtime

    def _reload(self) -> None:
        now = time.monotonic()
        if now - self._checked < RELOAD_S:
            return
        self._checked = now
        try:
            mtime = os.stat(self.path).st_mtime
            if mtime != self._mtime:
                self._data, self._mtime = load_script(self.path), mtime
        except (OSError, ValueError, KeyError):
            pass          # a half-written or vanished file: keep playing the last good script

    @property
    def started(self) -> bool:
        return bool(self._data.get("start_ns"))

    def sample(self, side: str, now_ns: int | None = None) -> ScriptSample:
        with self._lock:
            self._reload()
            data = self._data
        frames = data["keyframes"]
        start = int(data.get("start_ns") or 0)
        t = -1.0 if not start else ((now_ns or time.time_ns()) - start) / 1e9
        k = 0
        while k + 1 < len(frames) and float(frames[k + 1]["t"]) <= t:
            k += 1
        a = frames[k][side]
        if k + 1 >= len(frames) or t < float(frames[0]["t"]):
            return ScriptSample(tuple(a["pos"]), tuple(a["quat"]), a["pose"], a["pose"], 0.0)
        b = frames[k + 1][side]
        t0, t1 = float(frames[k]["t"]), float(frames[k + 1]["t"])
        u = _smooth((t - t0) / (t1 - t0)) if t1 > t0 else 1.0
        pos = tuple(x + (y - x) * u for x, y in zip(a["pos"], b["pos"], strict=True))
        return ScriptSample(pos, _nlerp(a["quat"], b["quat"], u), a["pose"], b["pose"], u)


def write_script(path: str, keyframes: list[dict], start_ns: int = 0) -> None:
    """Write (atomically) a script file."""
    tmp = f"{path}.tmp"
    with open(tmp, "w") as f:
        json.dump({"start_ns": int(start_ns), "keyframes": keyframes}, f)
    os.replace(tmp, path)
