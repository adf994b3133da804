"""Emulated camera: a moving scene with the frame index and capture time burned into the pixels.

Frames come on the source's own clock (frame k is captured at open + k / fps),
like a sensor's, and wait in a driver-side buffer of `buffer_frames` frames
(V4L2 keeps a ring of capture buffers, librealsense a frame queue): a reader
that falls behind by less than that gets every frame, late, with its real
capture time; one further behind finds the oldest frames overwritten, and
those indices are simply missing, as with a real camera.  Depth (optional) is a
tilted plane with a moving bump, in millimetres (depth_scale 0.001 m); its
first two pixels carry the frame index (high, low 16 bits), losslessly.

Fault injection: `unplug_at_s` seconds after the first open the camera goes
away for `unplug_for_s` seconds (then every `unplug_every_s`, if set): read
raises CameraUnplugged and open keeps failing until it is back.
"""

from __future__ import annotations

import math
import time

import numpy as np

from cdf_fabric.errors import DeviceTimeout

from ..burnin import burn_stamp, stamp_height
from . import CameraSource, CameraUnplugged, Frame, Intrinsics, SourceInfo


def _background(width: int, height: int) -> np.ndarray:
    """A wide, textured RGB background (twice the width) that scrolls sideways."""
    y, x = np.mgrid[0:height, 0:2 * width].astype(np.float32)
    period = max(width / 4, 8.0)
    r = 128 + 100 * np.sin(2 * math.pi * x / period)
    g = 60 + 150 * (y / max(height - 1, 1))
    b = 128 + 100 * np.cos(2 * math.pi * (x + y) / (period * 1.5))
    return np.clip(np.stack([r, g, b], axis=-1), 0, 255).astype(np.uint8)


class EmulatedCamera(CameraSource):
    name = "emulated"

    def __init__(self, width: int, height: int, fps: float, depth: bool, serial: str = "emulated",
                 unplug_at_s: float | None = None, unplug_for_s: float = 1.0, unplug_every_s: float = 0.0,
                 buffer_frames: int = 16, clock=time.monotonic):
        stamp_height(width, height)          # fails early if the image cannot hold the stamp
        self.width, self.height, self.fps, self.depth = width, height, float(fps), depth
        self.serial = serial
        self.unplug_at_s, self.unplug_for_s, self.unplug_every_s = unplug_at_s, unplug_for_s, unplug_every_s
        self.clock = clock
        self.buffer_frames = max(1, int(buffer_frames))
        self._bg = _background(width, height)
        self._t0: float | None = None        # clock of frame 0, set at the first open
        self._wall0_ns = 0
        self._open = False
        self._last_index = -1
        self._floor = 0
        yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
        self._plane = (600 + 400 * yy / max(height - 1, 1)).astype(np.float32)   # mm: 0.6 m top .. 1 m bottom
        self._yy, self._xx = yy, xx

    def _unplugged(self, t: float) -> bool:
        if self.unplug_at_s is None or self._t0 is None:
            return False
        since = t - self._t0 - self.unplug_at_s
        if since < 0:
            return False
        if self.unplug_every_s > 0:
            since %= self.unplug_every_s
        elif since >= self.unplug_for_s:
            return False
        return since < self.unplug_for_s

    def open(self) -> SourceInfo:
        now = self.clock()
        if self._t0 is None:
            self._t0 = now
            self._wall0_ns = time.time_ns()      # frame k is captured at wall time _wall0_ns + k / fps
        if self._unplugged(now):
            raise CameraUnplugged(f"emulated camera {self.serial} is unplugged")
        self._open = True
        self._floor = math.ceil((now - self._t0) * self.fps - 1e-9)     # nothing is buffered from before the open
        f = self.width * 0.9  # about a 70 degree horizontal field of view, like a D455 color sensor
        return SourceInfo(model="emulated", serial=self.serial, width=self.width, height=self.height,
                          fps=self.fps, intrinsics=Intrinsics(f, f, (self.width - 1) / 2, (self.height - 1) / 2),
                          depth=self.depth, depth_scale_m=0.001 if self.depth else 0.0)

    def close(self) -> None:
        self._open = False

    def read(self, timeout_s: float) -> Frame:
        if not self._open or self._t0 is None:
            raise CameraUnplugged("emulated camera is not open")
        now = self.clock()
        newest = math.floor((now - self._t0) * self.fps + 1e-9)          # the last frame captured by now
        index = max(self._last_index + 1, newest - self.buffer_frames + 1, self._floor)  # older: overwritten
        due = self._t0 + index / self.fps
        if due - now > timeout_s:
            raise DeviceTimeout(f"no frame within {timeout_s} s")
        if due > now:
            time.sleep(due - now)
        now = self.clock()
        if self._unplugged(now):
            self._open = False
            raise CameraUnplugged(f"emulated camera {self.serial} was unplugged")
        src_ns = self._wall0_ns + round((due - self._t0) * 1e9)        # its capture time, not the read's
        self._last_index = index
        return Frame(index=index, color=self._color(index, src_ns), depth=self._depth(index) if self.depth else None,
                     device_ns=int(round(index * 1e9 / self.fps)), src_ns=src_ns)

    def _color(self, index: int, src_ns: int) -> np.ndarray:
        w, h = self.width, self.height
        off = (index * max(w // 160, 1)) % w
        img = self._bg[:, off:off + w].copy()
        side = max(h // 6, 4)
        top = stamp_height(w, h)
        cx = int((w - side) * (0.5 + 0.45 * math.sin(index / 20)))
        cy = int(top + (h - top - side) * (0.5 + 0.45 * math.cos(index / 31)))
        img[cy:cy + side, cx:cx + side] = (250, 220, 30)
        burn_stamp(img, index, src_ns)
        return img

    def _depth(self, index: int) -> np.ndarray:
        bx = self.width * (0.5 + 0.4 * math.sin(index / 25))
        by = self.height * (0.5 + 0.4 * math.cos(index / 40))
        r2 = ((self._xx - bx) ** 2 + (self._yy - by) ** 2) / (self.height / 5) ** 2
        depth = (self._plane - 250 * np.exp(-r2)).astype(np.uint16)
        depth[0, 0], depth[0, 1] = (index >> 16) & 0xFFFF, index & 0xFFFF
        return depth
