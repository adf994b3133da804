"""The recorder's write worker: episodes are written here, never in a Zenoh callback.

A stopped episode is queued (`submit`) and the stop is answered at once; this
thread commits it to the dataset and reports the outcome through `on_event`
(published on `recorder/event`). An episode whose write fails (disk full,
read-only) stays in memory, is retried when the disk has room again, and at
shutdown, if it still cannot go into the dataset, is spilled to an `.npz`
file in the temporary directory: frames are dropped only when that fails too,
and then loudly.
"""

from __future__ import annotations

import json
import logging
import shutil
import tempfile
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .lerobot_writer import LeRobotWriter

log = logging.getLogger(__name__)
RETRY_PERIOD_S = 1.0


@dataclass
class Job:
    """One finished episode waiting to be written."""

    columns: dict[str, np.ndarray]
    task: str
    partial: bool
    extra: dict = field(default_factory=dict)
    episode_meta: dict = field(default_factory=dict)     # video files and image stats of the episode
    attempts: int = 0
    # finishes the episode's videos on this thread (encoder drain, chunk files): (episode_meta, camera QA)
    videos: Callable[[], tuple[dict, dict]] | None = None

    @property
    def frames(self) -> int:
        return len(next(iter(self.columns.values())))


def free_bytes(root: Path) -> int:
    """Free space of the file system that holds root (or its nearest existing parent)."""
    path = root
    while not path.exists() and path != path.parent:
        path = path.parent
    return shutil.disk_usage(path).free


class Saver:
    """Writes queued episodes in order on its own thread; failures are kept and retried."""

    def __init__(self, writer: LeRobotWriter, on_event: Callable[[dict], None], write_delay_s: float = 0.0):
        self.writer = writer
        self.on_event = on_event
        self.write_delay_s = write_delay_s      # fault injection: a slow disk
        self._cond = threading.Condition()
        self._queue: deque[Job] = deque()
        self._unsaved: list[Job] = []
        self._busy: Job | None = None
        self._closing = False
        self._thread = threading.Thread(target=self._run, name="recorder-writer", daemon=True)
        self._thread.start()

    # producer side -------------------------------------------------------
    def submit(self, job: Job) -> int:
        """Queue an episode; returns the index it will get if every write before it succeeds."""
        with self._cond:
            index = len(self.writer.episodes) + len(self._queue) + (self._busy is not None)
            self._queue.append(job)
            self._cond.notify()
        return index

    def pending_frames(self) -> int:
        """Frames not yet in the dataset (queued, being written, or unsaved)."""
        with self._cond:
            jobs = [*self._queue, *self._unsaved, *([self._busy] if self._busy else [])]
        return sum(j.frames for j in jobs)

    def summary(self) -> str:
        with self._cond:
            return f"writing {len(self._queue) + (self._busy is not None)}; unsaved {len(self._unsaved)}"

    # worker --------------------------------------------------------------
    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._queue and not self._closing:
                    if self._unsaved and self._room_for(self._unsaved[0]):
                        break
                    self._cond.wait(RETRY_PERIOD_S)
                if self._queue:
                    job = self._queue.popleft()
                elif self._unsaved and not self._closing:
                    job = self._unsaved.pop(0)
                else:
                    return
                self._busy = job
            self._write(job)

    def _room_for(self, job: Job) -> bool:
        try:
            return free_bytes(self.writer.root) >= self.writer.bytes_needed(job.frames)
        except OSError:
            return False

    def _write(self, job: Job) -> bool:
        job.attempts += 1
        try:
            if self.write_delay_s:
                time.sleep(self.write_delay_s)      # the injected slow disk, on this worker only
            if job.videos is not None:
                meta, qa = job.videos()
                job.videos = None
                job.episode_meta.update(meta)
                job.extra["cameras"] = qa
            index = self.writer.add_episode(job.columns, job.task, partial=job.partial, extra=job.extra,
                                            episode_meta=job.episode_meta)
        except Exception as exc:  # noqa: BLE001 - any failure keeps the frames and is reported
            with self._cond:
                self._busy = None
                self._unsaved.append(job)
            log.warning("episode not written (%d frames kept in memory): %s", job.frames, exc)
            self.on_event({"event": "failed", "frames": job.frames, "partial": job.partial,
                           "reason": f"{type(exc).__name__}: {exc}",
                           "kept": "in memory; retried when the disk has room, spilled to a file at exit"})
            return False
        with self._cond:
            self._busy = None
        self.on_event({"event": "saved", "episode": index, "frames": job.frames, "partial": job.partial,
                       "reason": job.extra.get("end_reason", ""), "late_slots": job.extra["qa"]["late_slots"]
                       if "qa" in job.extra else 0})
        return True

    # shutdown ------------------------------------------------------------
    def close(self, timeout_s: float = 30.0) -> list[str]:
        """Write everything queued, retry the unsaved once, spill what still fails. Returns spill paths."""
        with self._cond:
            self._closing = True
            self._cond.notify()
        self._thread.join(timeout_s)
        with self._cond:
            left = [*self._unsaved, *self._queue]
            self._unsaved, self._queue = [], deque()
            busy = self._busy if self._thread.is_alive() else None
        spilled = []
        if busy is not None:         # still being written (its videos encoding) when we must go: keep its rows
            log.error("episode of %d frames still being written after %g s at shutdown; its rows are spilled",
                      busy.frames, timeout_s)
            spilled.append(self._spill(busy))
        for job in left:
            if self._write(job):
                continue
            with self._cond:
                self._unsaved.remove(job)
            spilled.append(self._spill(job))
        return [s for s in spilled if s]

    def _spill(self, job: Job) -> str:
        path = Path(tempfile.gettempdir()) / f"cdf-unsaved-episode-{time.strftime('%Y%m%dT%H%M%S')}-{id(job):x}.npz"
        try:
            with open(path, "wb") as f:
                np.savez(f, **{k.replace(".", "__"): v for k, v in job.columns.items()},
                         meta=np.frombuffer(json.dumps({"task": job.task, "partial": job.partial,
                                                        **job.extra}).encode(), dtype=np.uint8))
        except OSError as exc:
            log.error("episode of %d frames LOST: not written to the dataset nor to %s: %s", job.frames, path, exc)
            self.on_event({"event": "lost", "frames": job.frames, "reason": str(exc)})
            return ""
        self.on_event({"event": "spilled", "frames": job.frames, "path": str(path)})
        return str(path)
