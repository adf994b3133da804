"""The recorder's cameras: one video feature per camera, one video frame per parquet row.

For each camera NAME the dataset gets `observation.images.NAME` (dtype video,
LeRobot v3.0 layout: `videos/observation.images.NAME/chunk-CCC/file-FFF.mp4`,
several episodes per file at their own `from_timestamp`..`to_timestamp`, as
LeRobot writes them: video_files.py) and three float columns in
`observation.cameras`: `NAME.frame_index` (the camera's own frame counter),
`NAME.capture_t` (the frame's host capture time, seconds after the episode's
first slot, wall clock) and `NAME.age` (the row's sample time minus the
frame's capture time, s: negative when the frame was captured just after the
joints were sampled).  A row without any frame yet has -1 in all three.

Which frame: each frame goes to the row slot of its capture time
(frame_slots.py), so a camera at the recording rate has every frame in the
video exactly once, in order, at the row of its capture time, even when it
arrives late; the video lags the rows by LAG_S (frames later than that are
counted `late`).  Every row hands one frame to that camera's `VideoEncoder`
(encoded on its own thread): the row's own frame, or a repeat of the previous
one (`repeated`; `missing` before the first), so the video has exactly one
frame per row and frame k is at from_timestamp + k / fps.

QA per episode and camera (in meta/cdf_episodes.json): rows, `received`,
`lost` (frame-counter gaps on arrival: lost by the camera or the link),
`late`, `skipped` (a second frame for one slot: a camera faster than the
recording rate), `repeated`, `missing`, capture -> recorder latency (median
and p99, ms) and the encoder's counts.

Depth (optional) is kept losslessly beside the episode, as received (16-bit
PNG): `cdf_depth/NAME/chunk-CCC/file-FFF.parquet` (one file per episode,
numbered by episode), one row per new depth frame:
`frame_index` (the dataset row it belongs to), `camera_frame_index`,
`capture_ns`, `png`.  LeRobot ignores the folder.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Callable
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

from .frame_slots import FrameSlots
from .lerobot_writer import VIDEO_PATH, Feature
from .video import VideoEncoder, video_info
from .video_files import CHUNKS_SIZE, append_video, next_file

log = logging.getLogger(__name__)
DEPTH_DIR = "cdf_depth"
CAMERA_FEATURE = "observation.cameras"
CAMERA_FIELDS = ("frame_index", "capture_t", "age")
LAG_S = 1.0              # the video lags the rows by this much: frames arriving later are `late`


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
    late: int = 0
    skipped: int = 0
    repeated: int = 0
    missing: int = 0
    latency_ms: dict = field(default_factory=dict)
    encoder: dict = field(default_factory=dict)


@dataclass
class _Running:
    encoder: VideoEncoder
    path: Path                                   # the episode's own MP4, appended to the chunk file at the end
    qa: CameraQA = field(default_factory=CameraQA)
    last: object | None = None
    columns: list[tuple[float, float, float]] = field(default_factory=list)
    depth: list[tuple[int, int, int, bytes]] = field(default_factory=list)


class EpisodeCameras:
    """Frames of the recorded cameras and the videos of the running episode."""

    def __init__(self, node: Node, names: list[str], fps: int, root: str | Path, codec: str = "h264",
                 depth: bool = False, sizes: dict[str, tuple[int, int]] | None = None, lag_s: float = LAG_S):
        self.names, self.fps, self.root, self.codec, self.depth = list(names), int(fps), Path(root), codec, depth
        self.lag = max(1, round(lag_s * self.fps))
        self.color = {n: FrameSlots(self.fps, self.lag) for n in self.names}
        self.depth_cells = {n: Latest() for n in self.names} if depth else {}
        for n in self.names:
            node.subscribe(CAMERA_COLOR.key(n), self.color[n], spec=CAMERA_COLOR)
            if depth:
                node.subscribe(CAMERA_DEPTH.key(n), self.depth_cells[n], spec=CAMERA_DEPTH)
        self.sizes: dict[str, tuple[int, int]] = dict(sizes or {})
        self.current: dict[str, tuple[int, int] | None] = {n: None for n in self.names}   # (chunk, file) in use
        self.episodes_seen = 0
        self.running: dict[str, _Running] = {}
        self.row_ns: list[int] = []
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
        """Continue in the video files of the episodes already in the dataset."""
        self.episodes_seen = len(episodes)
        for n in self.names:
            chunk, file = f"videos/{image_key(n)}/chunk_index", f"videos/{image_key(n)}/file_index"
            used = [(e[chunk], e[file]) for e in episodes if e.get(file) is not None]
            self.current[n] = max(used) if used else None

    # an episode -------------------------------------------------------------------------
    def begin(self, t0_ns: int) -> None:
        """Open one encoder per camera for a new episode whose first slot is at wall time t0_ns."""
        if self.missing_sizes():
            raise RuntimeError(f"cameras not seen yet: {', '.join(self.missing_sizes())}")
        with self.lock:
            self.t0_ns = t0_ns
            self.row_ns = []
            for n in self.names:
                w, h = self.sizes[n]
                path = self.root / "videos" / image_key(n) / ".episode.mp4"
                self.color[n].begin(t0_ns)
                self.running[n] = _Running(VideoEncoder(path, w, h, self.fps, codec=self.codec), path)

    def _video_path(self, name: str, chunk: int, file: int) -> Path:
        return self.root / VIDEO_PATH.format(video_key=image_key(name), chunk_index=chunk, file_index=file)

    def sample(self, row: int, now_ns: int) -> None:
        """Row `row` was sampled at wall time now_ns: close each camera's slot `row - lag`."""
        with self.lock:
            self.row_ns.append(now_ns)
            if row >= self.lag:
                for n in self.names:
                    self._close(n, row - self.lag)

    def _close(self, n: str, slot: int) -> None:
        """Hand slot's frame (or a repeat) to the encoder and fill the slot's row columns."""
        run = self.running[n]
        run.qa.rows += 1
        msg = self.color[n].close_slot(slot)
        if msg is None and run.last is None:
            msg = self.color[n].before      # the newest image from before the episode's first slot
        run.encoder.submit(msg.data if msg is not None else None)
        if msg is not None:
            run.last = msg
        elif run.last is None:
            run.qa.missing += 1
        else:
            run.qa.repeated += 1
        msg = run.last
        if msg is None:
            run.columns.append((-1.0, -1.0, -1.0))
            return
        run.columns.append((float(msg.frame_index), (msg.src_ns - self.t0_ns) / 1e9,
                            (self.row_ns[slot] - msg.src_ns) / 1e9))
        if self.depth:
            d = self.depth_cells[n].get()
            if d is not None and (not run.depth or run.depth[-1][1] != d.msg.frame_index):
                run.depth.append((slot, d.msg.frame_index, d.msg.src_ns, d.msg.data))

    def end(self, rows: int) -> tuple[np.ndarray, Callable[[], tuple[dict, dict]]]:
        """End the episode's rows: (the rows' camera columns, a call that finishes the videos).

        Waits up to the lag for the last slots' frames.  The returned call (the writer's
        thread makes it) waits until the videos are encoded and appended to their chunk
        files and returns (episode metadata columns, QA).
        """
        deadline = time.monotonic() + self.lag / self.fps
        for n in list(self.running):
            self.color[n].wait_for(rows - 1, max(0.0, deadline - time.monotonic()))
        with self.lock:
            for n in self.running:
                for slot in range(max(0, rows - self.lag), rows):
                    self._close(n, slot)
                self.color[n].end()
            running, self.running = self.running, {}
            for n, run in running.items():
                q = self.color[n]
                run.qa.received, run.qa.lost, run.qa.late, run.qa.skipped = q.received, q.lost, q.late, q.skipped
                lat = np.asarray(q.latency_ms) if q.latency_ms else np.zeros(1)
                run.qa.latency_ms = {"median": round(float(np.median(lat)), 2),
                                     "p99": round(float(np.percentile(lat, 99)), 2)}
        columns = np.asarray([[v for n in self.names for v in running[n].columns[r]] for r in range(rows)],
                             dtype=np.float64).reshape(rows, len(self.row_names()))
        episode = self.episodes_seen
        self.episodes_seen += 1
        return columns, lambda: self._finish(running, rows, episode)

    def _finish(self, running: dict[str, _Running], rows: int, episode: int) -> tuple[dict, dict]:
        """Drain the encoders, append the videos to their chunk files: (episode metadata, QA)."""
        meta, qa = {}, {}
        t_start = time.monotonic()
        for n, run in running.items():
            stats = run.encoder.close()
            if stats.frames != rows:        # cannot happen: one submit per row; guard the alignment anyway
                raise RuntimeError(f"camera {n}: {stats.frames} video frames for {rows} rows")
            run.qa.encoder = {"frames": stats.frames, "bad_images": stats.bad_images, "overflow": stats.overflow,
                              "cpu_s": round(stats.cpu_s, 3), "max_queue": stats.max_queue}
            key = image_key(n)
            cur = self.current[n]
            chunk, file = next_file(*(cur or (0, 0)), self._video_path(n, *cur) if cur else None,
                                    run.path.stat().st_size)
            from_s = append_video(run.path, self._video_path(n, chunk, file), self.fps)
            self.current[n] = (chunk, file)
            meta[f"videos/{key}/chunk_index"] = chunk
            meta[f"videos/{key}/file_index"] = file
            meta[f"videos/{key}/from_timestamp"] = from_s
            meta[f"videos/{key}/to_timestamp"] = from_s + rows / self.fps
            for k, v in (stats.image_stats or {}).items():
                meta[f"stats/{key}/{k}"] = v
            qa[n] = vars(run.qa)
            if run.depth:
                self._write_depth(n, episode, run.depth)
        if running:
            log.info("episode videos finished %.2f s after the episode's end", time.monotonic() - t_start)
        return meta, qa

    def abort(self) -> None:
        with self.lock:
            running, self.running = self.running, {}
        for n, run in running.items():
            self.color[n].end()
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
