"""Emulated trackers: synthetic wrist trajectories or replay of a recording, with dropouts and invalid poses.

Replay files are JSON lines: {"t": seconds, "serial": str, "position": [x, y, z], "quat": [x, y, z, w],
"valid": bool}.  A keyframed operator script (cdf_fabric.emulation.script) plays
the wrist poses of its "left" and "right" tracks on the first and second
serial.  `invalid_pct` makes a share of samples garbage (NaN position or a zero quaternion),
which the node must never publish.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from cdf_fabric.emulation.script import OperatorScript
from cdf_fabric.transforms import axis_angle_matrix, matrix_to_quat

from . import PoseSource, TrackerSample

DEFAULT_SERIALS = ("EMU-LEFT-0001", "EMU-RIGHT-0001")


class EmulatedSource(PoseSource):
    name = "emulated"

    def __init__(self, serials: tuple[str, ...] = DEFAULT_SERIALS, replay: str | None = None,
                 dropout_every_s: float = 0.0, dropout_s: float = 0.3, invalid_pct: float = 0.0, seed: int = 5,
                 script: str | None = None):
        self.serials = serials
        self.dropout_every_s = dropout_every_s
        self.dropout_s = dropout_s
        self.invalid_pct = invalid_pct
        self.rng = np.random.default_rng(seed)
        self.t0 = time.monotonic()
        self.recording = self._load(replay) if replay else None
        self.script = OperatorScript(script) if script else None

    @staticmethod
    def _load(path: str) -> dict[str, list[dict]]:
        tracks: dict[str, list[dict]] = {}
        for line in Path(path).read_text().splitlines():
            if line.strip():
                row = json.loads(line)
                tracks.setdefault(row["serial"], []).append(row)
        for rows in tracks.values():
            rows.sort(key=lambda r: r["t"])
        return tracks

    def _synthetic(self, index: int, t: float) -> tuple[np.ndarray, np.ndarray]:
        side = -1.0 if index == 0 else 1.0
        reach = 0.5 - 0.5 * math.cos(2 * math.pi * t / 6.0)          # reach out and back every 6 s
        position = np.array([0.25 * side + 0.05 * math.sin(2 * math.pi * t / 4.0), 0.30 + 0.25 * reach,
                             1.00 + 0.08 * math.sin(2 * math.pi * t / 5.0)])
        r = axis_angle_matrix(np.array([0.0, 1.0, 0.0]), 0.3 * math.sin(2 * math.pi * t / 3.0) * side) \
            @ axis_angle_matrix(np.array([1.0, 0.0, 0.0]), 0.2 * reach)
        return position, matrix_to_quat(r)

    def _replayed(self, serial: str, t: float) -> tuple[np.ndarray, np.ndarray, bool]:
        rows = self.recording.get(serial, []) if self.recording else []
        if not rows:
            return np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), False
        span = rows[-1]["t"] - rows[0]["t"] or 1.0
        tt = rows[0]["t"] + (t % span)
        row = min(rows, key=lambda r: abs(r["t"] - tt))
        return np.asarray(row["position"], dtype=float), np.asarray(row["quat"], dtype=float), bool(row["valid"])

    def poll(self) -> list[TrackerSample]:
        t = time.monotonic() - self.t0
        now = time.time_ns()
        out = []
        serials = list(self.recording) if self.recording else list(self.serials)
        for i, serial in enumerate(serials):
            if self.recording:
                position, quat, valid = self._replayed(serial, t)
            elif self.script is not None:
                sample = self.script.sample(("left", "right")[min(i, 1)], now)
                position, quat, valid = np.asarray(sample.pos), np.asarray(sample.quat), True
            else:
                position, quat = self._synthetic(i, t)
                valid = True
            if self.dropout_every_s and (t % self.dropout_every_s) > self.dropout_every_s - self.dropout_s:
                valid = False
            if self.invalid_pct and self.rng.uniform(0, 100) < self.invalid_pct:
                if self.rng.uniform() < 0.5:
                    position = np.array([math.nan, 0.0, 0.0])
                else:
                    quat = np.zeros(4)
            out.append(TrackerSample(serial=serial, position=position, quat=quat, valid=valid, t_ns=now))
        return out
