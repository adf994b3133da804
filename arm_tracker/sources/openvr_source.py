"""SteamVR / OpenVR source (extra `openvr`). SteamVR can run without a headset (see docs/tracker.md)."""

from __future__ import annotations

import time

import numpy as np

from cdf_fabric.errors import MissingExtra, import_extra
from cdf_fabric.transforms import matrix_to_quat

from . import PoseSource, TrackerSample


def _import_openvr():
    return import_extra("openvr", "the OpenVR source", "openvr", "and SteamVR running, see docs/tracker.md")


class OpenVRSource(PoseSource):
    name = "openvr"

    def __init__(self) -> None:
        self.openvr = _import_openvr()
        self.system = None
        self._serials: dict[int, str] = {}

    def open(self) -> None:
        ovr = self.openvr
        try:
            self.system = ovr.init(ovr.VRApplication_Other)
        except Exception as exc:  # openvr raises its own error types (OpenVRError and friends)
            raise MissingExtra(f"OpenVR init failed ({exc}): is SteamVR running?") from exc

    def close(self) -> None:
        if self.system is not None:
            self.openvr.shutdown()
            self.system = None

    def _serial(self, index: int) -> str:
        if index not in self._serials:
            self._serials[index] = str(self.system.getStringTrackedDeviceProperty(
                index, self.openvr.Prop_SerialNumber_String))
        return self._serials[index]

    def poll(self) -> list[TrackerSample]:
        ovr = self.openvr
        poses = self.system.getDeviceToAbsoluteTrackingPose(ovr.TrackingUniverseStanding, 0,
                                                            ovr.k_unMaxTrackedDeviceCount)
        now = time.time_ns()
        out = []
        for i in range(ovr.k_unMaxTrackedDeviceCount):
            if self.system.getTrackedDeviceClass(i) != ovr.TrackedDeviceClass_GenericTracker:
                continue
            pose = poses[i]
            m = np.array([[pose.mDeviceToAbsoluteTracking[r][c] for c in range(4)] for r in range(3)])
            valid = bool(pose.bPoseIsValid) and bool(pose.bDeviceIsConnected)
            out.append(TrackerSample(
                serial=self._serial(i), position=m[:, 3].copy(), quat=matrix_to_quat(m[:, :3]), valid=valid,
                t_ns=now, lin_vel=np.array([pose.vVelocity[k] for k in range(3)], dtype=float),
                ang_vel=np.array([pose.vAngularVelocity[k] for k in range(3)], dtype=float)))
        return out
