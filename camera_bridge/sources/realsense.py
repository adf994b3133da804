"""Intel RealSense (D405, D455, ...) through pyrealsense2 (extra `realsense`).

Selects the device by serial, streams RGB8 color and, with depth, Z16 depth
aligned to the color image (rs.align), so both share the color intrinsics.
A device that disappears (wait_for_frames fails and the serial is no longer
listed) is reported as CameraUnplugged; the node reopens it when it is back.
"""

from __future__ import annotations

import time

import numpy as np

from cdf_fabric.errors import DeviceError, DeviceTimeout, import_extra

from . import CameraSource, CameraUnplugged, Frame, Intrinsics, SourceInfo


def _import_rs():
    return import_extra("pyrealsense2", "the RealSense source", "realsense", "see docs/cameras.md")


class RealSenseCamera(CameraSource):
    name = "realsense"

    def __init__(self, width: int, height: int, fps: float, depth: bool, serial: str = ""):
        self.rs = _import_rs()
        self.width, self.height, self.fps, self.depth = width, height, int(round(fps)), depth
        self.serial = serial
        self.pipeline = None
        self.align = None

    def _serials(self) -> list[str]:
        rs = self.rs
        return [d.get_info(rs.camera_info.serial_number) for d in rs.context().query_devices()]

    def open(self) -> SourceInfo:
        rs = self.rs
        serials = self._serials()
        if not serials or (self.serial and self.serial not in serials):
            raise CameraUnplugged(f"RealSense {self.serial or '(any)'} not found; connected: {serials or 'none'}")
        serial = self.serial or serials[0]
        cfg = rs.config()
        cfg.enable_device(serial)
        cfg.enable_stream(rs.stream.color, self.width, self.height, rs.format.rgb8, self.fps)
        if self.depth:
            cfg.enable_stream(rs.stream.depth, self.width, self.height, rs.format.z16, self.fps)
        pipeline = rs.pipeline()
        try:
            profile = pipeline.start(cfg)
        except RuntimeError as exc:  # librealsense reports every failure as RuntimeError
            raise DeviceError(f"RealSense {serial}: {self.width}x{self.height}@{self.fps} not started: {exc}") from exc
        self.pipeline = pipeline
        self.align = rs.align(rs.stream.color) if self.depth else None
        device = profile.get_device()
        intr = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
        scale = device.first_depth_sensor().get_depth_scale() if self.depth else 0.0
        return SourceInfo(model=device.get_info(rs.camera_info.name), serial=serial, width=self.width,
                          height=self.height, fps=float(self.fps),
                          intrinsics=Intrinsics(intr.fx, intr.fy, intr.ppx, intr.ppy, str(intr.model).split(".")[-1],
                                                tuple(float(c) for c in intr.coeffs)),
                          depth=self.depth, depth_scale_m=float(scale))

    def close(self) -> None:
        if self.pipeline is not None:
            try:
                self.pipeline.stop()
            except RuntimeError:  # already stopped by a disconnect
                pass
            self.pipeline = None

    def read(self, timeout_s: float) -> Frame:
        if self.pipeline is None:
            raise CameraUnplugged("RealSense pipeline is not running")
        try:
            frames = self.pipeline.wait_for_frames(int(timeout_s * 1000))
        except RuntimeError as exc:
            if self.serial and self.serial not in self._serials():
                raise CameraUnplugged(f"RealSense {self.serial} was unplugged") from exc
            raise DeviceTimeout(f"RealSense: no frame within {timeout_s} s ({exc})") from exc
        src_ns = time.time_ns()
        if self.align is not None:
            frames = self.align.process(frames)
        color = frames.get_color_frame()
        depth = frames.get_depth_frame() if self.depth else None
        if not color or (self.depth and not depth):
            raise DeviceTimeout("RealSense: frameset without color or depth")
        return Frame(index=int(color.get_frame_number()), color=np.asanyarray(color.get_data()).copy(),
                     depth=np.asanyarray(depth.get_data()).copy() if depth else None,
                     device_ns=int(color.get_timestamp() * 1e6), src_ns=src_ns)
