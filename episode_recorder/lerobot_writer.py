"""LeRobot v3.0 dataset writer (the layout of LeRobot's own writer, v3.0).

Frames go to data/chunk-000/file-NNN.parquet; a new file starts when the
current one would pass `data_files_size_in_mb` (100 MB, as LeRobot's writer
does), so appending an episode rewrites at most one data file.  Episode
metadata lives in meta/episodes/chunk-000/file-000.parquet.  Every episode is
committed as one all-or-nothing set of files (`commit.py`, a roll-back
journal): a crash, a full disk or a read-only directory at any moment leaves
the dataset exactly as it was before that episode, and earlier episodes are
never lost.  Dataset-wide stats are aggregated from the per-episode stats
(count-weighted means and quantiles, pooled variance), so nothing is re-read.
Episodes that ended early (Ctrl-C, a full disk) are kept and listed as partial
in meta/cdf_episodes.json, a sidecar the LeRobot loader ignores, with each
episode's QA (late slots, stream ages).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from cdf_fabric.errors import ConfigError

from .commit import commit, recover

CODEBASE_VERSION = "v3.0"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
BOOKKEEPING = ("timestamp", "frame_index", "episode_index", "index", "task_index")


def data_file(index: int) -> str:
    return f"data/chunk-000/file-{index:03d}.parquet"


EPISODES_FILE = "meta/episodes/chunk-000/file-000.parquet"
TASKS_FILE = "meta/tasks.parquet"
STATS_FILE = "meta/stats.json"
INFO_FILE = "meta/info.json"
SIDECAR_FILE = "meta/cdf_episodes.json"
QUANTILES = (("q01", 0.01), ("q10", 0.10), ("q50", 0.50), ("q90", 0.90), ("q99", 0.99))


@dataclass(frozen=True)
class Feature:
    """A vector feature of the dataset; `dtype` picks its row in COLUMN_TYPES."""

    name: str
    names: tuple[str, ...]
    dtype: str = "float32"
    dims: tuple[int, ...] | None = None      # shape when it is not (len(names),): a video's (h, w, 3)
    info: dict | None = None                 # a video's `info` block in info.json

    @property
    def shape(self) -> tuple[int, ...]:
        return self.dims if self.dims is not None else (len(self.names),)


# dtype -> (arrow type of one value, huggingface "dtype", numpy type); a feature kind that is not a parquet
# column (a video, stored in its own files) is simply not in this table and has no column.
COLUMN_TYPES = {"float32": (pa.float32(), "float32", np.float32)}


def _stats(values: np.ndarray) -> dict[str, list]:
    """LeRobot per-feature stats over axis 0 (values: frames x dims)."""
    v = values.astype(np.float64)
    out = {"min": v.min(axis=0).tolist(), "max": v.max(axis=0).tolist(), "mean": v.mean(axis=0).tolist(),
           "std": v.std(axis=0).tolist(), "count": [int(len(v))]}
    for name, q in QUANTILES:
        out[name] = np.quantile(v, q, axis=0).tolist()
    return out


def aggregate(per_episode: list[dict[str, list]]) -> dict[str, list]:
    """Dataset stats from per-episode stats: count-weighted means and quantiles, pooled variance."""
    counts = np.array([e["count"][0] for e in per_episode], dtype=np.float64)
    total = counts.sum()
    w = counts[:, None] / total
    means = np.array([e["mean"] for e in per_episode], dtype=np.float64)
    mean = (w * means).sum(axis=0)
    var = (w * (np.array([e["std"] for e in per_episode], dtype=np.float64) ** 2 + (means - mean) ** 2)).sum(axis=0)
    out = {"min": np.min([e["min"] for e in per_episode], axis=0).tolist(),
           "max": np.max([e["max"] for e in per_episode], axis=0).tolist(),
           "mean": mean.tolist(), "std": np.sqrt(var).tolist(), "count": [int(total)]}
    for name, _ in QUANTILES:
        out[name] = (w * np.array([e[name] for e in per_episode], dtype=np.float64)).sum(axis=0).tolist()
    return out


class LeRobotWriter:
    """Appends episodes to a LeRobot v3.0 dataset directory (created or resumed)."""

    def __init__(self, root: str | Path, fps: int, features: list[Feature], robot_type: str | None = None,
                 data_files_size_in_mb: float = 100.0):
        self.root = Path(root)
        self.fps = fps
        self.features = features
        self.robot_type = robot_type
        self.file_limit_bytes = data_files_size_in_mb * 1024 * 1024
        self.episodes: list[dict] = []
        self.tasks: list[str] = []
        self.sidecar: list[dict] = []
        self.data: pa.Table | None = None     # the current (last) data file
        self.file_index = 0
        if (self.root / INFO_FILE).exists():
            self._resume()

    # schema ------------------------------------------------------------------
    def columns(self) -> list[Feature]:
        """The features stored as parquet columns (in file order)."""
        return [f for f in self.features if f.dtype in COLUMN_TYPES]

    def info_features(self) -> dict:
        out = {f.name: {"dtype": f.dtype, "shape": list(f.shape), "names": list(f.names),
                        **({"info": f.info} if f.info is not None else {})} for f in self.features}
        out["timestamp"] = {"dtype": "float32", "shape": [1], "names": None}
        for name in BOOKKEEPING[1:]:
            out[name] = {"dtype": "int64", "shape": [1], "names": None}
        return out

    def arrow_schema(self) -> pa.Schema:
        cols = self.columns()
        fields = [pa.field(f.name, pa.list_(COLUMN_TYPES[f.dtype][0], len(f.names))) for f in cols]
        fields.append(pa.field("timestamp", pa.float32()))
        fields += [pa.field(name, pa.int64()) for name in BOOKKEEPING[1:]]
        hf = {f.name: {"feature": {"dtype": COLUMN_TYPES[f.dtype][1], "_type": "Value"}, "length": len(f.names),
                       "_type": "List"} for f in cols}
        hf["timestamp"] = {"dtype": "float32", "_type": "Value"}
        for name in BOOKKEEPING[1:]:
            hf[name] = {"dtype": "int64", "_type": "Value"}
        return pa.schema(fields, metadata={"huggingface": json.dumps({"info": {"features": hf}})})

    def _resume(self) -> None:
        try:
            recover(self.root)
        except OSError as exc:
            raise ConfigError(f"{self.root}: an interrupted episode write cannot be rolled back: {exc}") from exc
        info = json.loads((self.root / INFO_FILE).read_text())
        if info.get("codebase_version") != CODEBASE_VERSION or info.get("fps") != self.fps:
            raise ConfigError(f"{self.root} holds a dataset with another version or fps "
                              f"({info.get('codebase_version')}, {info.get('fps')} fps); use a new --out")
        if info.get("features") != self.info_features():
            raise ConfigError(f"{self.root} holds a dataset with other features (another rig / hand type); "
                              "use a new --out")
        self.episodes = pq.read_table(self.root / EPISODES_FILE).to_pylist()
        self.file_index = max((e["data/file_index"] for e in self.episodes), default=0)
        data = pq.read_table(self.root / data_file(self.file_index))
        # rows no episode points at (left by writers before the commit journal) are dropped
        # in memory; the next episode rewrites this file without them
        mine = [e for e in self.episodes if e["data/file_index"] == self.file_index]
        first = min((e["dataset_from_index"] for e in mine), default=0)
        keep = np.asarray(data.column("index").to_pylist())
        keep = (keep >= first) & (keep < self.total_frames)
        self.data = data if keep.all() else data.filter(pa.array(keep))
        tasks = pq.read_table(self.root / TASKS_FILE).to_pylist()
        self.tasks = [row["__index_level_0__"] for row in sorted(tasks, key=lambda r: r["task_index"])]
        sidecar = self.root / SIDECAR_FILE
        self.sidecar = [e for e in (json.loads(sidecar.read_text()) if sidecar.exists() else [])
                        if e.get("episode_index", -1) < len(self.episodes)]

    @property
    def total_frames(self) -> int:
        return self.episodes[-1]["dataset_to_index"] if self.episodes else 0

    # writing -----------------------------------------------------------------
    def bytes_needed(self, frames: int) -> int:
        """Free space an episode of `frames` frames needs while it is committed (generous: uncompressed)."""
        row = sum(4 * len(f.names) for f in self.columns()) + 4 + 8 * len(BOOKKEEPING[1:])
        current = self.data.nbytes if self.data is not None else 0
        meta = sum(p.stat().st_size for p in (self.root / "meta").rglob("*") if p.is_file()) \
            if (self.root / "meta").is_dir() else 0
        return int(current + 1.5 * frames * row + 2 * meta + 256 * 1024)

    def add_episode(self, columns: dict[str, np.ndarray], task: str, partial: bool = False,
                    extra: dict | None = None, episode_meta: dict | None = None) -> int:
        """Append one episode (feature name -> frames x dims float array). Returns its index.

        All or nothing: when any file cannot be written (read-only, disk full), the
        OSError propagates and the dataset, on disk and in this object, is exactly
        what it was before the call.
        """
        n = len(next(iter(columns.values())))
        if n == 0:
            raise ValueError("empty episode")
        for f in self.columns():
            arr = columns[f.name]
            if arr.shape != (n, len(f.names)) or not np.all(np.isfinite(arr)):
                raise ValueError(f"feature {f.name}: shape {arr.shape} (want {(n, len(f.names))}) or non-finite values")
        episode = len(self.episodes)
        tasks = self.tasks if task in self.tasks else [*self.tasks, task]
        task_index = tasks.index(task)
        start = self.total_frames
        book = {"timestamp": (np.arange(n) / self.fps).astype(np.float32), "frame_index": np.arange(n),
                "episode_index": np.full(n, episode), "index": np.arange(start, start + n),
                "task_index": np.full(n, task_index)}
        arrays = [pa.FixedSizeListArray.from_arrays(
            pa.array(columns[f.name].astype(COLUMN_TYPES[f.dtype][2]).ravel()), len(f.names)) for f in self.columns()]
        arrays.append(pa.array(book["timestamp"], pa.float32()))
        arrays += [pa.array(book[name].astype(np.int64), pa.int64()) for name in BOOKKEEPING[1:]]
        table = pa.Table.from_arrays(arrays, schema=self.arrow_schema())
        file_index, current = self.file_index, self.data
        if current is not None and current.nbytes + table.nbytes > self.file_limit_bytes:
            file_index, current = file_index + 1, None            # roll over to a new data file
        data = table if current is None else pa.concat_tables([current, table])
        row = {"episode_index": episode, "tasks": [task], "length": n, "data/chunk_index": 0,
               "data/file_index": file_index,
               "dataset_from_index": start, "dataset_to_index": start + n}
        for f in self.columns():
            for k, v in _stats(columns[f.name]).items():
                row[f"stats/{f.name}/{k}"] = v
        for name in BOOKKEEPING:
            for k, v in _stats(book[name].reshape(-1, 1)).items():
                row[f"stats/{name}/{k}"] = [int(x) for x in v] if name != "timestamp" and k in ("min", "max", "count") \
                    else v
        row.update(episode_meta or {})           # video files and image stats (episode_recorder/cameras.py)
        row["meta/episodes/chunk_index"] = 0
        row["meta/episodes/file_index"] = 0
        episodes = [*self.episodes, row]
        sidecar = [*self.sidecar, {"episode_index": episode, "partial": partial, **(extra or {})}]
        commit(self.root, {
            data_file(file_index): _table_bytes(data),
            EPISODES_FILE: _table_bytes(pa.Table.from_pylist(episodes)),
            TASKS_FILE: _table_bytes(_tasks_table(tasks)),
            STATS_FILE: json.dumps(self._stats_of(episodes), indent=4).encode(),
            INFO_FILE: json.dumps(self._info(episodes, tasks), indent=4).encode(),
            SIDECAR_FILE: json.dumps(sidecar, indent=1).encode(),
        })
        self.data, self.file_index, self.episodes, self.sidecar, self.tasks = data, file_index, episodes, sidecar, tasks
        return episode

    def _stats_of(self, episodes: list[dict]) -> dict:
        stats = {}
        for name in [f.name for f in self.columns()] + list(BOOKKEEPING):
            stats[name] = aggregate([{k.rsplit("/", 1)[1]: v for k, v in e.items()
                                      if k.startswith(f"stats/{name}/")} for e in episodes])
        for name in [f.name for f in self.features if f.dtype == "video"]:
            per = [{k.rsplit("/", 1)[1]: np.ravel(v).tolist() for k, v in e.items() if k.startswith(f"stats/{name}/")}
                   for e in episodes]
            per = [p for p in per if p]
            if per:   # per channel, as LeRobot keeps image stats: [3, 1, 1]
                stats[name] = {k: v if k == "count" else [[[x]] for x in v] for k, v in aggregate(per).items()}
            if name in BOOKKEEPING[1:]:
                for k in ("min", "max"):
                    stats[name][k] = [int(x) for x in stats[name][k]]
        return stats

    def _info(self, episodes: list[dict], tasks: list[str]) -> dict:
        return {"codebase_version": CODEBASE_VERSION, "robot_type": self.robot_type,
                "total_episodes": len(episodes), "total_frames": episodes[-1]["dataset_to_index"] if episodes else 0,
                "total_tasks": len(tasks), "chunks_size": 1000,
                "data_files_size_in_mb": int(round(self.file_limit_bytes / (1024 * 1024))) or 1,
                "video_files_size_in_mb": 200, "fps": self.fps, "splits": {"train": f"0:{len(episodes)}"},
                "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
                "video_path": VIDEO_PATH if any(f.dtype == "video" for f in self.features) else None,
                "features": self.info_features()}


def _table_bytes(table: pa.Table) -> bytes:
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    return sink.getvalue().to_pybytes()


def _tasks_table(tasks: list[str]) -> pa.Table:
    """meta/tasks.parquet as LeRobot's writer lays it out (pandas index of task strings)."""
    pandas_meta = {"index_columns": ["__index_level_0__"],
                   "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode",
                                       "numpy_type": "object", "metadata": {"encoding": "UTF-8"}}],
                   "columns": [{"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
                                "numpy_type": "int64", "metadata": None},
                               {"name": None, "field_name": "__index_level_0__", "pandas_type": "unicode",
                                "numpy_type": "object", "metadata": None}],
                   "attributes": {}, "creator": {"library": "pyarrow", "version": pa.__version__}}
    schema = pa.schema([pa.field("task_index", pa.int64()), pa.field("__index_level_0__", pa.large_string())],
                       metadata={"pandas": json.dumps(pandas_meta)})
    return pa.Table.from_arrays([pa.array(range(len(tasks)), pa.int64()), pa.array(tasks, pa.large_string())],
                                schema=schema)
