"""`cdf replay` for cameras: the episode's video frames back on camera/NAME/color, one per row.

Frame k of an episode's video (at from_timestamp + k / fps) is republished
with row k, re-encoded as JPEG, so a monitor or a policy under test sees the
images with the joints they were recorded with.  `frame_index` is the row
index and `src_ns` the replay's own time (replayed images are not fresh
captures).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import av
import pyarrow.parquet as pq

from cdf_fabric.imagecodec import encode_jpeg
from cdf_fabric.messages import CameraImage
from cdf_fabric.node import Node
from cdf_fabric.pubsub import Publisher
from cdf_fabric.streams import CAMERA_COLOR

from .lerobot_writer import EPISODES_FILE

IMAGE_PREFIX = "observation.images."


@dataclass
class ReplayVideo:
    name: str
    path: Path
    from_s: float
    frames: Iterator | None = None
    pub: Publisher | None = None
    sent: int = 0


def episode_videos(root: str | Path, info: dict, episode: int) -> list[ReplayVideo]:
    """The video features of one episode (empty for a dataset without cameras)."""
    keys = [k for k, f in info["features"].items() if f.get("dtype") == "video" and k.startswith(IMAGE_PREFIX)]
    if not keys:
        return []
    root = Path(root)
    row = next(e for e in pq.read_table(root / EPISODES_FILE).to_pylist() if e["episode_index"] == episode)
    out = []
    for key in keys:
        path = root / info["video_path"].format(video_key=key, chunk_index=row[f"videos/{key}/chunk_index"],
                                                file_index=row[f"videos/{key}/file_index"])
        out.append(ReplayVideo(key.removeprefix(IMAGE_PREFIX), path, float(row[f"videos/{key}/from_timestamp"])))
    return out


def _frames(path: Path, from_s: float) -> Iterator:
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        for frame in container.decode(stream):
            if frame.pts is not None and float(frame.pts * stream.time_base) < from_s - 1e-4:
                continue
            yield frame.to_ndarray(format="rgb24")


def start(node: Node, videos: list[ReplayVideo]) -> None:
    for v in videos:
        v.frames = _frames(v.path, v.from_s)
        v.pub = node.publisher(CAMERA_COLOR, v.name)


def publish_row(videos: list[ReplayVideo], row: int, now_ns: int, quality: int = 85) -> None:
    """Publish each camera's frame of this row (a video that ended early publishes nothing more)."""
    for v in videos:
        img = next(v.frames, None)
        if img is None:
            continue
        h, w = img.shape[:2]
        v.pub.put(CameraImage(frame_index=row, device_ns=0, width=w, height=h, encoding="jpeg",
                              data=encode_jpeg(img, quality), src_ns=now_ns))
        v.sent += 1


def close(videos: list[ReplayVideo]) -> None:
    for v in videos:
        if v.frames is not None:
            v.frames.close()
