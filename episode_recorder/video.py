"""One camera's episode video: JPEG frames in, an MP4 (H.264 or AV1) out, encoded off the sampling thread.

`VideoEncoder.submit()` never waits: it appends the frame to a queue that an
encoder thread drains (PyAV releases the GIL while libx264 / SVT-AV1 work).
Frame k of the video gets pts k in a 1/fps time base, so its time is exactly
k / fps: the `timestamp` of the parquet row it belongs to.  Every submitted
row becomes exactly one video frame, so the video stays aligned with the
rows whatever happens:

- `submit(None)` (no image yet, or the camera is gone) writes a repeat of the
  previous frame, or a grey frame before the first one;
- if the encoder falls behind by more than `max_queue_bytes`, new frames are
  queued as repeats (counted in `overflow`) instead of growing memory.

The encoder thread runs `nice` steps below the recorder (Linux threads have
their own priority), so on a loaded machine it is the encoder that waits.

JPEGs are decoded with FFmpeg's MJPEG decoder straight to YUV, so the colour
data never goes through RGB on the way to the yuv420p video.  Every
`stats_every`-th new image is also sampled (every 4th pixel, RGB in [0, 1])
for the feature's per-channel stats, as LeRobot keeps them for images.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections import deque
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import av
import numpy as np

log = logging.getLogger(__name__)

# our codec name -> (FFmpeg encoder, the canonical name LeRobot writes in info.json, default options)
CODECS: dict[str, tuple[str, str, dict[str, str]]] = {
    "h264": ("libx264", "h264", {"preset": "ultrafast", "crf": "23", "threads": "1"}),
    "av1": ("libsvtav1", "av1", {"preset": "8", "crf": "30"}),
}
PIX_FMT = "yuv420p"
_REPEAT = b""          # queue marker: repeat the previous frame
QUANTILES = (("q01", 0.01), ("q10", 0.10), ("q50", 0.50), ("q90", 0.90), ("q99", 0.99))


@dataclass
class VideoStats:
    frames: int = 0            # frames written (= rows submitted once closed)
    decoded: int = 0           # JPEGs decoded
    repeats: int = 0           # frames written as a repeat (no new image for that row)
    bad_images: int = 0        # JPEGs that did not decode (written as a repeat)
    overflow: int = 0          # frames turned into repeats because the encoder was behind
    cpu_s: float = 0.0         # encoder thread CPU time (decode + convert + encode + mux)
    max_queue: int = 0         # deepest queue seen (frames)
    image_stats: dict | None = None   # per-channel min, max, mean, std, count, q01..q99 (shape [3, 1, 1])


class VideoEncoder:
    """Encodes one camera's frames of one episode into `path` (written as path.tmp, renamed on close)."""

    def __init__(self, path: str | Path, width: int, height: int, fps: int, codec: str = "h264",
                 crf: int | None = None, preset: str | None = None, gop: int | None = None,
                 max_queue_bytes: int = 64 * 1024 * 1024, stats_every: int = 10, nice: int = 10):
        if codec not in CODECS:
            raise ValueError(f"video codec must be one of {tuple(CODECS)}, got {codec!r}")
        if width % 2 or height % 2:
            raise ValueError(f"yuv420p video needs an even size, got {width}x{height}")
        self.path = Path(path)
        self.width, self.height, self.fps, self.codec = width, height, int(fps), codec
        encoder, self.canonical, options = CODECS[codec]
        options = dict(options)
        if crf is not None:
            options["crf"] = str(crf)
        if preset is not None:
            options["preset"] = str(preset)
        options["g"] = str(gop or max(1, self.fps // 2))
        self.stats = VideoStats()
        self.stats_every = stats_every
        self.nice = nice
        self._samples: list[np.ndarray] = []
        self.max_queue_bytes = max_queue_bytes
        self._queue: deque[bytes | None] = deque()
        self._queued_bytes = 0
        self._cond = threading.Condition()
        self._closing = False
        self._error: BaseException | None = None
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(self.path.name + ".tmp")
        self._container = av.open(str(self._tmp), "w", format="mp4")
        self._stream = self._container.add_stream(encoder, rate=self.fps, options=options)
        self._stream.width, self._stream.height, self._stream.pix_fmt = width, height, PIX_FMT
        self._stream.time_base = Fraction(1, self.fps)
        self._mjpeg = av.CodecContext.create("mjpeg", "r")
        self._thread = threading.Thread(target=self._run, name=f"video:{self.path.name}", daemon=True)
        self._thread.start()

    # producer side (the sampling thread) -------------------------------------------
    def submit(self, jpeg: bytes | None) -> None:
        """Queue the frame of the next row (None = no new image: repeat). Never blocks."""
        with self._cond:
            if self._closing:
                raise RuntimeError("encoder is closed")
            if jpeg is not None and self._queued_bytes + len(jpeg) > self.max_queue_bytes:
                self.stats.overflow += 1
                jpeg = _REPEAT
            self._queue.append(_REPEAT if jpeg is None else jpeg)
            self._queued_bytes += len(jpeg or b"")
            self.stats.max_queue = max(self.stats.max_queue, len(self._queue))
            self._cond.notify()

    def close(self, timeout_s: float | None = None) -> VideoStats:
        """Encode what is queued, finish the MP4 and rename it into place. Returns the stats."""
        with self._cond:
            self._closing = True
            self._cond.notify()
        self._thread.join(timeout_s)
        if self._thread.is_alive():
            raise TimeoutError(f"video encoder for {self.path} did not finish within {timeout_s} s")
        if self._error is not None:
            raise RuntimeError(f"video encoding of {self.path} failed: {self._error}") from self._error
        os.replace(self._tmp, self.path)
        return self.stats

    def abort(self) -> None:
        """Stop without keeping the file (a failed episode)."""
        with self._cond:
            self._closing = True
            self._queue.clear()
            self._cond.notify()
        self._thread.join(5.0)
        self._tmp.unlink(missing_ok=True)

    # encoder thread ----------------------------------------------------------------
    def _next(self) -> bytes | None:
        """The next queued item, or None once closing and drained."""
        with self._cond:
            while not self._queue and not self._closing:
                self._cond.wait()
            if not self._queue:
                return None
            item = self._queue.popleft()
            self._queued_bytes -= len(item)
            return item

    def _run(self) -> None:
        _lower_priority(self.nice)
        cpu0 = time.thread_time()
        last: av.VideoFrame | None = None
        try:
            while (item := self._next()) is not None:
                frame = self._decode(item) if item else None
                if frame is None:
                    self.stats.repeats += 1
                    frame = last if last is not None else self._grey()
                last = frame
                frame.pts = self.stats.frames
                for packet in self._stream.encode(frame):
                    self._container.mux(packet)
                self.stats.frames += 1
                self.stats.cpu_s = time.thread_time() - cpu0
            for packet in self._stream.encode(None):
                self._container.mux(packet)
            self._container.close()
            self.stats.image_stats = _image_stats(self._samples)
        except BaseException as exc:  # reported by close(); the sampling thread must not die with us
            self._error = exc
            try:
                self._container.close()
            except Exception:  # the container is broken already; the error above is what matters
                pass
        self.stats.cpu_s = time.thread_time() - cpu0

    def _decode(self, jpeg: bytes) -> av.VideoFrame | None:
        try:
            frames = self._mjpeg.decode(av.Packet(jpeg))
        except av.FFmpegError as exc:
            log.warning("%s: image does not decode (%s); frame repeated", self.path.name, exc)
            frames = []
        if not frames:
            self.stats.bad_images += 1
            return None
        self.stats.decoded += 1
        frame = frames[-1]
        if self.stats_every and (self.stats.decoded - 1) % self.stats_every == 0:
            self._samples.append(frame.to_ndarray(format="rgb24")[::4, ::4].reshape(-1, 3))
        if frame.width != self.width or frame.height != self.height:
            return frame.reformat(width=self.width, height=self.height, format=PIX_FMT)
        return frame.reformat(format=PIX_FMT)

    def _grey(self) -> av.VideoFrame:
        planes = np.full((self.height * 3 // 2, self.width), 128, np.uint8)
        return av.VideoFrame.from_ndarray(planes, format=PIX_FMT)


def _lower_priority(nice: int) -> None:
    """Give this thread (only) a lower CPU priority: on a loaded machine the control path wins, the encoder queues."""
    if nice <= 0:
        return
    try:
        tid = threading.get_native_id()
        os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + nice))
    except (AttributeError, OSError):  # not Linux, or not allowed: run at the recorder's priority
        pass


def _image_stats(samples: list[np.ndarray]) -> dict | None:
    """LeRobot image stats (values in [0, 1], per channel, shaped [3, 1, 1]) of the sampled pixels."""
    if not samples:
        return None
    px = np.concatenate(samples).astype(np.float32) / 255.0

    def shaped(v: np.ndarray) -> list:
        return [[[float(x)]] for x in v]

    out = {"min": shaped(px.min(axis=0)), "max": shaped(px.max(axis=0)), "mean": shaped(px.mean(axis=0)),
           "std": shaped(px.std(axis=0)), "count": [len(samples)]}
    for name, q in QUANTILES:
        out[name] = shaped(np.quantile(px, q, axis=0))
    return out


def video_info(width: int, height: int, fps: int, codec: str) -> dict:
    """The `info` block of a video feature in LeRobot's info.json."""
    return {"video.height": height, "video.width": width, "video.codec": CODECS[codec][1],
            "video.pix_fmt": PIX_FMT, "video.is_depth_map": False, "video.fps": int(fps),
            "video.channels": 3, "has_audio": False}


def read_video(path: str | Path) -> list[tuple[float, np.ndarray]]:
    """Every frame of a video as (time in s, HxWx3 RGB), in presentation order (for tests and QA)."""
    out = []
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        for frame in container.decode(stream):
            out.append((float(frame.pts * stream.time_base), frame.to_ndarray(format="rgb24")))
    return out
