"""`cdf camera`: one camera -> camera/{name}/color (JPEG), camera/{name}/depth (16-bit PNG), camera/{name}/info.

The loop runs on the camera's own clock: `read()` blocks until the next
frame, which is encoded and published at once (a frame is never queued, so
a slow link drops old frames rather than delaying new ones; the streams'
QoS is the lowest of the contract, drop on congestion), and the process runs
at a lower CPU priority (`nice`, default 10) for the same reason.  An unplugged
camera is reported (health degraded, `unplugged` counter, a log line) and
reopened every `retry_s` until it is back; the node never exits for it.
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass, field

import zenoh

from cdf_fabric.errors import DeviceError, DeviceTimeout
from cdf_fabric.imagecodec import encode_jpeg, encode_png16
from cdf_fabric.messages import CameraImage, CameraInfo
from cdf_fabric.node import Node, NodeIdentity, config_hash
from cdf_fabric.session import ZenohConfig
from cdf_fabric.streams import CAMERA_COLOR, CAMERA_DEPTH, CAMERA_INFO

from .sources import CameraSource, CameraUnplugged, Frame, SourceInfo, make_source

log = logging.getLogger(__name__)


@dataclass
class CameraConfig:
    name: str
    source: str = "emulated"
    serial: str = ""
    device: str = ""
    width: int = 640
    height: int = 480
    fps: float = 30.0
    depth: bool = False
    jpeg_quality: int = 85
    retry_s: float = 1.0
    nice: int = 10              # images yield the CPU to the control path, as they yield the network
    source_options: dict = field(default_factory=dict)


def info_message(cfg: CameraConfig, info: SourceInfo) -> CameraInfo:
    i = info.intrinsics
    return CameraInfo(name=cfg.name, source=cfg.source, model=info.model, serial=info.serial, width=info.width,
                      height=info.height, fps=float(info.fps), fx=float(i.fx), fy=float(i.fy), cx=float(i.cx),
                      cy=float(i.cy), distortion=i.model, coeffs=[float(c) for c in i.coeffs],
                      depth=info.depth, depth_scale=float(info.depth_scale_m), jpeg_quality=cfg.jpeg_quality)


class CameraBridge:
    """Owns the source, the publishers and the info queryable of one camera."""

    def __init__(self, cfg: CameraConfig, node: Node, source: CameraSource):
        self.cfg, self.node, self.source = cfg, node, source
        self.color_pub = node.publisher(CAMERA_COLOR, cfg.name)
        self.depth_pub = node.publisher(CAMERA_DEPTH, cfg.name) if cfg.depth else None
        self.info: CameraInfo | None = None
        self.is_open = False
        self.last_index: int | None = None
        self.encode_s = 0.0
        self._next_retry = 0.0
        node.queryable(CAMERA_INFO.key(cfg.name), self._on_info)
        node.extra_stats = self.stats

    def stats(self) -> dict[str, float]:
        sent = self.color_pub.sent
        return {"fps_target": float(self.cfg.fps), "encode_ms_mean": 1000 * self.encode_s / sent if sent else 0.0}

    def _on_info(self, query: zenoh.Query) -> None:
        info = self.info
        if info is None:
            query.reply_err(b"camera not open yet")
        else:
            query.reply(CAMERA_INFO.key(self.cfg.name), info.encode())

    def close(self) -> None:
        self.source.close()

    # one step ------------------------------------------------------------------
    def step(self) -> None:
        """Open if needed, then read, encode and publish one frame."""
        if not self.is_open and not self._try_open():
            self.node.stop.wait(max(0.0, min(self._next_retry - time.monotonic(), 0.2)))
            return
        try:
            frame = self.source.read(timeout_s=max(1.0, 3.0 / self.cfg.fps))
        except CameraUnplugged as exc:
            self._lost(str(exc))
            return
        except DeviceTimeout as exc:
            self.node.counters["timeouts"] += 1
            log.warning("camera %s: %s", self.cfg.name, exc)
            return
        self.publish(frame)

    def _try_open(self) -> bool:
        now = time.monotonic()
        if now < self._next_retry:
            return False
        self._next_retry = now + self.cfg.retry_s
        try:
            info = self.source.open()
        except CameraUnplugged as exc:
            if self.node.health != "degraded":
                print(f"cdf camera {self.cfg.name}: {exc}; retrying every {self.cfg.retry_s:g} s", flush=True)
            self.node.set_health("degraded")
            self.node.counters["open_failures"] += 1
            return False
        if (info.width, info.height) != (self.cfg.width, self.cfg.height):
            self.source.close()
            raise DeviceError(f"camera gives {info.width}x{info.height}, not {self.cfg.width}x{self.cfg.height}")
        self.info = info_message(self.cfg, info)
        self.is_open = True
        if self.node.counters["unplugged"] or self.node.counters["open_failures"]:
            self.node.counters["reconnects"] += 1
            print(f"cdf camera {self.cfg.name}: camera is back ({info.model} {info.serial})", flush=True)
        self.node.set_health("ok")
        return True

    def _lost(self, why: str) -> None:
        self.is_open = False
        self.node.counters["unplugged"] += 1
        self.node.set_health("degraded")
        self.source.close()
        print(f"cdf camera {self.cfg.name}: {why}; retrying every {self.cfg.retry_s:g} s", flush=True)

    def publish(self, frame: Frame) -> None:
        if self.last_index is not None and frame.index > self.last_index + 1:
            self.node.counters["frames_missed"] += frame.index - self.last_index - 1
        self.last_index = frame.index
        t = time.perf_counter()
        h, w = frame.color.shape[:2]
        color = CameraImage(frame_index=frame.index, device_ns=frame.device_ns, width=w, height=h, encoding="jpeg",
                            data=encode_jpeg(frame.color, self.cfg.jpeg_quality), src_ns=frame.src_ns)
        depth = None
        if self.depth_pub is not None and frame.depth is not None:
            depth = CameraImage(frame_index=frame.index, device_ns=frame.device_ns, width=w, height=h,
                                encoding="png16", data=encode_png16(frame.depth), src_ns=frame.src_ns)
        self.encode_s += time.perf_counter() - t
        self.color_pub.put(color)
        if depth is not None:
            self.depth_pub.put(depth)
        self.node.counters["frames"] += 1


def run_camera(cfg: CameraConfig, zenoh_cfg: ZenohConfig) -> int:
    """Run one camera node until SIGINT / SIGTERM."""
    if cfg.nice:
        os.nice(cfg.nice)
    source = make_source(cfg.source, cfg.width, cfg.height, cfg.fps, cfg.depth, serial=cfg.serial,
                         device=cfg.device, **cfg.source_options)
    digest = config_hash({k: v for k, v in vars(cfg).items()})
    with Node(NodeIdentity("camera", cfg.name), zenoh_cfg, config_digest=digest) as node:
        bridge = CameraBridge(cfg, node, source)
        print(f"cdf camera {cfg.name}: {cfg.source} {cfg.width}x{cfg.height}@{cfg.fps:g}"
              f"{' + depth' if cfg.depth else ''} -> {CAMERA_COLOR.key(cfg.name)}", flush=True)
        try:
            while not node.stop.is_set():
                bridge.step()
                node.beat()
        finally:
            bridge.close()
    return 0
