"""The recorder's cameras: one video feature per camera, one video frame per parquet row.

For each camera NAME the dataset gets `observation.images.NAME` (dtype video,
LeRobot v3 layout: `videos/observation.images.NAME/chunk-CCC/file-FFF.mp4`,
one file per episode, `from_timestamp` 0) and three float columns in
`observation.cameras`: `NAME.frame_index` (the camera's own frame counter),
`NAME.capture_t` (the frame's host capture time, seconds after the episode's
first slot, wall clock) and `NAME.age` (sample time minus capture time, s;
-1 while no frame has arrived).  Every row hands one frame to that camera's
`VideoEncoder` (encoded on its own thread), so the video has exactly one
frame per row and frame k is at k / fps, the row's `timestamp`.

Which frame: frames are queued as they arrive and each row takes the next
one in order (a jitter buffer of JITTER_FRAMES): a camera at the recording
rate has every frame in the video exactly once, in order, even though its
clock and the recorder's drift against each other.  With no new frame the
row repeats the previous one; when more than JITTER_FRAMES wait (a camera
faster than the recording rate) the oldest are skipped.

QA per episode and camera (in meta/cdf_episodes.json): rows, `received`,
`lost` (frame-counter gaps on arrival: lost by the camera or the link),
`skipped`, `repeated`, `missing` (rows before the first frame), `late` (the
frame used was older than 1.5 periods), capture -> recorder latency (median
and p99, ms) and the encoder's counts.

Depth (optional) is kept losslessly beside the episode, as received (16-bit
PNG): `cdf_depth/NAME/chunk-CCC/file-FFF.parquet` (the numbers of the
episode's color video file), one row per new depth frame:
`frame_index` (the dataset row it belongs to), `camera_frame_index`,
`capture_ns`, `png`.  LeRobot ignores the folder.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from cdf_fabric.errors import ConfigError, MessageError
from cdf_fabric.messages import CameraInfo
from cdf_fabric.node import Node
from cdf_fabric.pubsub import Latest
from cdf_fabric.schema import decode
from cdf_fabric.streams import CAMERA_COLOR, CAMERA_DEPTH, CAMERA_INFO

from .lerobot_writer import VIDEO_PATH, Feature
from .video import VideoEncoder, video_info

log = logging.getLogger(__name__)
CHUNKS_SIZE = 1000
DEPTH_DIR = "cdf_depth"
CAMERA_FEATURE = "observation.cameras"
CAMERA_FIELDS = ("frame_index", "capture_t", "age")
JITTER_FRAMES = 2


class FrameQueue:
    """Subscription handler: color frames in arrival order, with loss and latency counts."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.frames: deque = deque()
        self.last_index: int | None = None
        self.received = 0
        self.lost = 0
        self.latency_ms: list[float] = []
        self.size: tuple[int, int] | None = None

    def __call__(self, msg, key: str, recv_ns: int) -> None:
        with self.lock:
            if self.last_index is not None and msg.frame_index > self.last_index + 1:
                self.lost += msg.frame_index - self.last_index - 1
            self.last_index = msg.frame_index
            self.received += 1
            self.size = (msg.width, msg.height)
            self.frames.append(msg)
            if len(self.frames) > 64:          # nobody is taking frames (no episode): keep the newest only
                self.frames.popleft()
            if len(self.latency_ms) < 100_000:
                self.latency_ms.append((recv_ns - msg.src_ns) / 1e6)

    def reset(self) -> None:
        """At an episode start: keep only the newest frame, zero the counts."""
        with self.lock:
            while len(self.frames) > 1:
                self.frames.popleft()
            self.received = self.lost = 0
            self.latency_ms = []

    def take(self) -> tuple[object | None, int]:
        """The next frame for a row (None: nothing new) and how many were skipped to get it."""
        with self.lock:
            skipped = 0
            while len(self.frames) > JITTER_FRAMES:
                self.frames.popleft()
                skipped += 1
            return (self.frames.popleft() if self.frames else None), skipped


def image_key(name: str) -> str:
    return f"observation.images.{name}"


def camera_features(cams: EpisodeCameras) -> list[Feature]:
    """The dataset features of the cameras: their row columns and one video feature each."""
    out = [Feature(CAMERA_FEATURE, cams.row_names())]
    for n in cams.names:
        w, h = cams.sizes[n]
        out.append(Feature(image_key(n), ("height", "width", "channels"), "video", (h, w, 3),
                           video_info(w, h, cams.fps, cams.codec)))
    return out


@dataclass
class CameraQA:
    rows: int = 0
    received: int = 0
    lost: int = 0
    skipped: int = 0
    repeated: int = 0
    missing: int = 0
    late: int = 0
    latency_ms: dict = field(default_factory=dict)
    encoder: dict = field(default_factory=dict)


@dataclass
class _Running:
    encoder: VideoEncoder
    file_index: int
    qa: CameraQA = field(default_factory=CameraQA)
    last: object | None = None
    depth: list[tuple[int, int, int, bytes]] = field(default_factory=list)


class EpisodeCameras:
    """Latest frames of the recorded cameras and the videos of the running episode."""

    def __init__(self, node: Node, names: list[str], fps: int, root: str | Path, codec: str = "h264",
                 depth: bool = False, sizes: dict[str, tuple[int, int]] | None = None):
        self.names, self.fps, self.root, self.codec, self.depth = list(names), int(fps), Path(root), codec, depth
        self.color = {n: FrameQueue() for n in self.names}
        self.depth_cells = {n: Latest() for n in self.names} if depth else {}
        for n in self.names:
            node.subscribe(CAMERA_COLOR.key(n), self.color[n], spec=CAMERA_COLOR)
            if depth:
                node.subscribe(CAMERA_DEPTH.key(n), self.depth_cells[n], spec=CAMERA_DEPTH)
        self.sizes: dict[str, tuple[int, int]] = dict(sizes or {})
        self.next_file: dict[str, int] = {n: 0 for n in self.names}
        self.running: dict[str, _Running] = {}
        self.t0_ns = 0
        self.lock = threading.Lock()

    # schema ---------------------------------------------------------------------------
    def row_names(self) -> tuple[str, ...]:
        return tuple(f"{n}.{f}" for n in self.names for f in CAMERA_FIELDS)

    def missing_sizes(self) -> list[str]:
        """Cameras whose image size is still unknown (no frame seen yet)."""
        for n in self.names:
            if n not in self.sizes and self.color[n].size is not None:
                self.sizes[n] = self.color[n].size
        return [n for n in self.names if n not in self.sizes]

    def query_sizes(self, node: Node, timeout_s: float = 15.0) -> None:
        """Learn each camera's image size (camera/NAME/info, or its first frame); ConfigError if one never answers."""
        deadline = time.monotonic() + timeout_s
        session = node.zenoh_session()
        while self.missing_sizes() and time.monotonic() < deadline and not node.stop.is_set():
            for n in self.missing_sizes():
                for reply in session.get(CAMERA_INFO.key(n), timeout=1.0):
                    if reply.ok is None:
                        continue
                    try:
                        info = decode(CameraInfo, reply.ok.payload.to_bytes())
                    except MessageError as err:
                        node.drops.drop(CAMERA_INFO.key(n), err.reason, str(err))
                        continue
                    self.sizes[n] = (info.width, info.height)
            if self.missing_sizes():
                node.stop.wait(0.2)
        if self.missing_sizes():
            raise ConfigError(f"camera(s) {', '.join(self.missing_sizes())} did not answer on camera/NAME/info "
                              f"within {timeout_s:g} s: start `cdf camera --name NAME` first, or drop them "
                              "from --cameras")

    def resume(self, episodes: list[dict]) -> None:
        """Continue file numbering after the episodes already in the dataset."""
        for n in self.names:
            col = f"videos/{image_key(n)}/file_index"
            chunk = f"videos/{image_key(n)}/chunk_index"
            used = [e[chunk] * CHUNKS_SIZE + e[col] for e in episodes if e.get(col) is not None]
            self.next_file[n] = max(used, default=-1) + 1

    # an episode -------------------------------------------------------------------------
    def begin(self, t0_ns: int) -> None:
        """Open one encoder per camera for a new episode whose first slot is at wall time t0_ns."""
        if self.missing_sizes():
            raise RuntimeError(f"cameras not seen yet: {', '.join(self.missing_sizes())}")
        with self.lock:
            self.t0_ns = t0_ns
            for n in self.names:
                index = self.next_file[n]
                self.next_file[n] += 1
                w, h = self.sizes[n]
                path = self.root / self._video_path(n, index)
                self.color[n].reset()
                self.running[n] = _Running(VideoEncoder(path, w, h, self.fps, codec=self.codec), index)

    def _video_path(self, name: str, index: int) -> str:
        return VIDEO_PATH.format(video_key=image_key(name), chunk_index=index // CHUNKS_SIZE,
                                 file_index=index % CHUNKS_SIZE)

    def sample(self, row: int, now_ns: int) -> np.ndarray:
        """One row: hand each camera's next frame to its encoder; the row's camera columns."""
        values = []
        late_s = 1.5 / self.fps
        with self.lock:
            for n in self.names:
                run = self.running[n]
                run.qa.rows += 1
                msg, skipped = self.color[n].take()
                run.qa.skipped += skipped
                if msg is not None:
                    run.encoder.submit(msg.data)
                    run.last = msg
                else:
                    run.encoder.submit(None)
                    if run.last is None:
                        run.qa.missing += 1
                    else:
                        run.qa.repeated += 1
                msg = run.last
                if msg is None:
                    values += [-1.0, -1.0, -1.0]
                    continue
                age = (now_ns - msg.src_ns) / 1e9
                run.qa.late += age > late_s
                values += [float(msg.frame_index), (msg.src_ns - self.t0_ns) / 1e9, age]
                if self.depth:
                    d = self.depth_cells[n].get()
                    if d is not None and (not run.depth or run.depth[-1][1] != d.msg.frame_index):
                        run.depth.append((row, d.msg.frame_index, d.msg.src_ns, d.msg.data))
        return np.asarray(values, dtype=np.float64)

    def end(self, rows: int) -> tuple[dict, dict]:
        """Finish the episode's videos: (episode metadata columns, QA). Blocks until encoded."""
        with self.lock:
            running, self.running = self.running, {}
        meta, qa = {}, {}
        t_start = time.monotonic()
        for n, run in running.items():
            stats = run.encoder.close()
            if stats.frames != rows:        # cannot happen: one submit per row; guard the alignment anyway
                raise RuntimeError(f"camera {n}: {stats.frames} video frames for {rows} rows")
            run.qa.encoder = {"frames": stats.frames, "bad_images": stats.bad_images, "overflow": stats.overflow,
                              "cpu_s": round(stats.cpu_s, 3), "max_queue": stats.max_queue}
            key = image_key(n)
            meta[f"videos/{key}/chunk_index"] = run.file_index // CHUNKS_SIZE
            meta[f"videos/{key}/file_index"] = run.file_index % CHUNKS_SIZE
            meta[f"videos/{key}/from_timestamp"] = 0.0
            meta[f"videos/{key}/to_timestamp"] = rows / self.fps
            for k, v in (stats.image_stats or {}).items():
                meta[f"stats/{key}/{k}"] = v
            q = self.color[n]
            with q.lock:
                run.qa.received, run.qa.lost = q.received, q.lost
                lat = np.asarray(q.latency_ms) if q.latency_ms else np.zeros(1)
            run.qa.latency_ms = {"median": round(float(np.median(lat)), 2), "p99": round(float(np.percentile(lat, 99)), 2)}
            qa[n] = vars(run.qa)
            if run.depth:
                self._write_depth(n, run.file_index, run.depth)
        if running:
            log.info("episode videos finished %.2f s after the last row", time.monotonic() - t_start)
        return meta, qa

    def abort(self) -> None:
        with self.lock:
            running, self.running = self.running, {}
        for run in running.values():
            run.encoder.abort()

    def _write_depth(self, name: str, index: int, rows: list[tuple[int, int, int, bytes]]) -> None:
        path = self.root / DEPTH_DIR / name / f"chunk-{index // CHUNKS_SIZE:03d}" / f"file-{index % CHUNKS_SIZE:03d}.parquet"
        path.parent.mkdir(parents=True, exist_ok=True)
        table = pa.table({"frame_index": pa.array([r[0] for r in rows], pa.int64()),
                          "camera_frame_index": pa.array([r[1] for r in rows], pa.int64()),
                          "capture_ns": pa.array([r[2] for r in rows], pa.int64()),
                          "png": pa.array([r[3] for r in rows], pa.binary())},
                         metadata={"cdf": json.dumps({"encoding": "png16", "camera": name})})
        tmp = path.with_name(path.name + ".tmp")
        pq.write_table(table, tmp)
        tmp.replace(path)
