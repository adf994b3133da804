"""A UVC (USB video class) camera through OpenCV's V4L2 back end (extra `uvc`).

Color only; intrinsics are unknown (fx = 0) unless the camera is calibrated
elsewhere.  A device node that vanishes is reported as CameraUnplugged.
"""

from __future__ import annotations

import os
import time

from cdf_fabric.errors import DeviceTimeout, import_extra

from . import CameraSource, CameraUnplugged, Frame, SourceInfo


def _import_cv2():
    return import_extra("cv2", "the UVC source (OpenCV)", "uvc", "see docs/cameras.md")


class UVCCamera(CameraSource):
    name = "uvc"

    def __init__(self, width: int, height: int, fps: float, device: str = "/dev/video0"):
        self.cv2 = _import_cv2()
        self.width, self.height, self.fps, self.device = width, height, fps, device
        self.cap = None
        self.index = 0

    def open(self) -> SourceInfo:
        cv2 = self.cv2
        if self.device.startswith("/dev/") and not os.path.exists(self.device):
            raise CameraUnplugged(f"{self.device} does not exist")
        cap = cv2.VideoCapture(self.device, cv2.CAP_V4L2)
        if not cap.isOpened():
            cap.release()
            raise CameraUnplugged(f"{self.device} does not open as a V4L2 camera")
        cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter_fourcc(*"MJPG"))
        cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.width)
        cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.height)
        cap.set(cv2.CAP_PROP_FPS, self.fps)
        got = (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
        if got != (self.width, self.height):
            cap.release()
            raise CameraUnplugged(f"{self.device} gives {got[0]}x{got[1]}, not {self.width}x{self.height}")
        self.cap = cap
        return SourceInfo(model="uvc", serial=self.device, width=self.width, height=self.height,
                          fps=float(cap.get(cv2.CAP_PROP_FPS) or self.fps))

    def close(self) -> None:
        if self.cap is not None:
            self.cap.release()
            self.cap = None

    def read(self, timeout_s: float) -> Frame:
        if self.cap is None:
            raise CameraUnplugged(f"{self.device} is not open")
        ok, bgr = self.cap.read()
        src_ns = time.time_ns()
        if not ok or bgr is None:
            if self.device.startswith("/dev/") and not os.path.exists(self.device):
                raise CameraUnplugged(f"{self.device} was unplugged")
            raise DeviceTimeout(f"{self.device}: no frame")
        self.index += 1
        return Frame(index=self.index, color=bgr[..., ::-1].copy(), depth=None,
                     device_ns=int(self.cap.get(self.cv2.CAP_PROP_POS_MSEC) * 1e6), src_ns=src_ns)
