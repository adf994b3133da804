"""Episode videos into LeRobot v3.0 chunk files: several episodes per MP4, each at its own time range.

As LeRobot's own writer does, an episode's video is appended to the camera's
current file `videos/KEY/chunk-CCC/file-FFF.mp4` (stream copy, no re-encode)
until that file would reach `video_files_size_in_mb` (200 MB, LeRobot's
default); then a new file starts.  The episode's frames keep their spacing and
start right after the file's last frame, so the episode's `from_timestamp` is
(frames already in the file) / fps exactly and its frame k is at
from_timestamp + k / fps, the row's `timestamp` shifted, as LeRobot's loader
looks it up.  The new file is written beside the old one and renamed over it:
a crash leaves the old file whole, and frames of an episode whose metadata
never got committed stay in the file unreferenced (the next episode starts
after them), so earlier episodes are never touched.
"""

from __future__ import annotations

import os
from fractions import Fraction
from pathlib import Path

import av

VIDEO_FILES_SIZE_IN_MB = 200
CHUNKS_SIZE = 1000


def frame_count(path: Path) -> int:
    """Video frames in an MP4 (its sample table: no decoding)."""
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        if stream.frames:
            return int(stream.frames)
        return sum(1 for p in container.demux(stream) if p.size)


def append_video(episode: Path, target: Path, fps: int) -> float:
    """Move `episode` (an MP4 whose frame k is at k / fps) to the end of `target`; its from_timestamp in s."""
    target.parent.mkdir(parents=True, exist_ok=True)
    if not target.exists():
        os.replace(episode, target)
        return 0.0
    offset_frames = frame_count(target)
    tmp = target.with_name(target.name + ".tmp")
    with av.open(str(target)) as old, av.open(str(episode)) as new, \
            av.open(str(tmp), "w", format="mp4", options={"movflags": "faststart"}) as out:
        src_old, src_new = old.streams.video[0], new.streams.video[0]
        if src_old.codec_context.name != src_new.codec_context.name or \
                (src_old.width, src_old.height) != (src_new.width, src_new.height):
            raise ValueError(f"{episode} ({src_new.codec_context.name} {src_new.width}x{src_new.height}) cannot "
                             f"be appended to {target} ({src_old.codec_context.name} {src_old.width}x{src_old.height})")
        stream = out.add_stream_from_template(template=src_old, opaque=True)
        stream.time_base = src_old.time_base
        tb = src_old.time_base
        for packet in old.demux(src_old):
            if packet.dts is None:
                continue
            packet.stream = stream
            out.mux(packet)
        shift = Fraction(offset_frames, fps)          # the episode's frame 0 is at pts 0 (VideoEncoder)
        for packet in new.demux(src_new):
            if packet.dts is None:
                continue
            pts = packet.pts if packet.pts is not None else packet.dts
            packet.pts = round((shift + pts * src_new.time_base) / tb)
            packet.dts = round((shift + packet.dts * src_new.time_base) / tb)
            if packet.duration:
                packet.duration = round(packet.duration * src_new.time_base / tb)
            packet.stream = stream
            out.mux(packet)
    os.replace(tmp, target)
    episode.unlink(missing_ok=True)
    return offset_frames / fps


def next_file(chunk: int, file: int, current: Path | None, episode_bytes: int,
              limit_mb: float = VIDEO_FILES_SIZE_IN_MB) -> tuple[int, int]:
    """(chunk, file) the next episode goes to: the current one while it stays under the size limit."""
    if current is None:
        return chunk, file
    if current.exists() and current.stat().st_size + episode_bytes < limit_mb * 1024 * 1024:
        return chunk, file
    index = chunk * CHUNKS_SIZE + file + 1
    return index // CHUNKS_SIZE, index % CHUNKS_SIZE
