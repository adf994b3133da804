"""libsurvive source (extra `pysurvive`): no SteamVR needed. Objects are identified by their name."""

from __future__ import annotations

import sys
import time

import numpy as np

from cdf_fabric.errors import import_extra

from . import PoseSource, TrackerSample


def _import_pysurvive():
    return import_extra("pysurvive", "the libsurvive source", "pysurvive")


class SurviveSource(PoseSource):
    name = "survive"

    def __init__(self) -> None:
        self.pysurvive = _import_pysurvive()
        self.ctx = None
        self.latest: dict[str, TrackerSample] = {}

    def open(self) -> None:
        self.ctx = self.pysurvive.SimpleContext(sys.argv[:1])

    def close(self) -> None:
        self.ctx = None

    def poll(self) -> list[TrackerSample]:
        if self.ctx is None or not self.ctx.Running():
            for sample in self.latest.values():
                sample.valid = False
            return list(self.latest.values())
        while True:
            updated = self.ctx.NextUpdated()
            if not updated:
                break
            name = updated.Name()
            name = name.decode() if isinstance(name, bytes) else str(name)
            pose, _timecode = updated.Pose()
            w, x, y, z = (float(pose.Rot[i]) for i in range(4))   # libsurvive: w first
            self.latest[name] = TrackerSample(serial=name, position=np.array([float(pose.Pos[i]) for i in range(3)]),
                                              quat=np.array([x, y, z, w]), valid=True, t_ns=time.time_ns())
        return list(self.latest.values())
