"""Camera sources behind one interface; each hardware source lives behind an optional extra."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cdf_fabric.errors import DeviceError, MissingExtra  # noqa: F401  (MissingExtra: re-exported for callers)

SOURCES = ("realsense", "uvc", "emulated", "sim")


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of the color image (depth is aligned to it), in pixels.

    `model` names the distortion model of `coeffs` (OpenCV / librealsense
    naming: "brown_conrady", "inverse_brown_conrady", "none"); fx = 0 means
    unknown (a UVC camera that was never calibrated).
    """

    fx: float = 0.0
    fy: float = 0.0
    cx: float = 0.0
    cy: float = 0.0
    model: str = "none"
    coeffs: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class SourceInfo:
    """What a source says about itself once open."""

    model: str
    serial: str
    width: int
    height: int
    fps: float
    intrinsics: Intrinsics = field(default_factory=Intrinsics)
    depth: bool = False
    depth_scale_m: float = 0.0      # metres per depth unit (RealSense: usually 0.001)


@dataclass
class Frame:
    """One captured frame: RGB color, optional depth aligned to it, device and host times."""

    index: int                      # device frame counter (gaps = frames the device or link lost)
    color: np.ndarray               # HxWx3 uint8 RGB
    depth: np.ndarray | None        # HxW uint16 device units, or None
    device_ns: int                  # device clock (ns; 0 when the device has none)
    src_ns: int                     # host wall-clock time when the frame was captured


class CameraUnplugged(DeviceError):
    """The camera is not there (never plugged, or unplugged while running)."""


class CameraSource:
    """Base of every camera source.

    `open()` raises CameraUnplugged when the device is absent; `read()`
    blocks until the next frame (at most `timeout_s`) and raises
    CameraUnplugged when the device went away, DeviceTimeout when no frame came.
    """

    name = "source"

    def open(self) -> SourceInfo:
        raise NotImplementedError

    def read(self, timeout_s: float) -> Frame:
        raise NotImplementedError

    def close(self) -> None: ...


def make_source(kind: str, width: int, height: int, fps: float, depth: bool, serial: str = "",
                device: str = "", **options) -> CameraSource:
    """The source named `kind`; a missing extra is an error naming it, never a silent fallback."""
    if kind == "emulated":
        from .emulated import EmulatedCamera
        return EmulatedCamera(width, height, fps, depth, serial=serial or "emulated", **options)
    if kind == "sim":
        from .sim import SimCamera
        return SimCamera(width, height, fps, depth, **options)
    if kind == "realsense":
        from .realsense import RealSenseCamera
        return RealSenseCamera(width, height, fps, depth, serial=serial)
    if kind == "uvc":
        if depth:
            raise DeviceError("a UVC camera has no depth stream: drop --depth or use --source realsense")
        from .uvc import UVCCamera
        return UVCCamera(width, height, fps, device=device or "/dev/video0")
    raise ValueError(f"unknown camera source {kind!r}: use one of {SOURCES}")
