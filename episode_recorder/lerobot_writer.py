"""LeRobot v3.0 dataset writer (layout of shared/reference/lerobot-v3.md).

Frames go to data/chunk-000/file-NNN.parquet; a new file starts when the
current one would pass `data_files_size_in_mb` (100 MB, as LeRobot's writer
does), so appending an episode rewrites at most one data file.  Episode
metadata lives in meta/episodes/chunk-000/file-000.parquet.  Each finished
episode writes files to a temporary name and renames them into place, and the
JSON metadata the same way, so a crash at any moment leaves the previous,
complete dataset on disk: earlier episodes are never lost.  Dataset-wide
stats are aggregated from the per-episode stats (count-weighted means and
quantiles, pooled variance), so nothing is re-read.
Episodes that ended early (Ctrl-C, a vanished stream) are kept and listed
as partial in meta/cdf_episodes.json, a sidecar the LeRobot loader ignores.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from cdf_fabric.errors import ConfigError

CODEBASE_VERSION = "v3.0"
BOOKKEEPING = ("timestamp", "frame_index", "episode_index", "index", "task_index")
def data_file(index: int) -> str:
    return f"data/chunk-000/file-{index:03d}.parquet"
EPISODES_FILE = "meta/episodes/chunk-000/file-000.parquet"
QUANTILES = (("q01", 0.01), ("q10", 0.10), ("q50", 0.50), ("q90", 0.90), ("q99", 0.99))


@dataclass(frozen=True)
class Feature:
    """A float32 vector feature of the dataset."""

    name: str
    names: tuple[str, ...]

    @property
    def shape(self) -> tuple[int]:
        return (len(self.names),)


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _atomic_write_table(path: Path, table: pa.Table) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)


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
        if (self.root / "meta" / "info.json").exists():
            self._resume()

    # schema ------------------------------------------------------------------
    def info_features(self) -> dict:
        out = {f.name: {"dtype": "float32", "shape": list(f.shape), "names": list(f.names)} for f in self.features}
        out["timestamp"] = {"dtype": "float32", "shape": [1], "names": None}
        for name in BOOKKEEPING[1:]:
            out[name] = {"dtype": "int64", "shape": [1], "names": None}
        return out

    def arrow_schema(self) -> pa.Schema:
        fields = [pa.field(f.name, pa.list_(pa.float32(), len(f.names))) for f in self.features]
        fields.append(pa.field("timestamp", pa.float32()))
        fields += [pa.field(name, pa.int64()) for name in BOOKKEEPING[1:]]
        hf = {f.name: {"feature": {"dtype": "float32", "_type": "Value"}, "length": len(f.names), "_type": "List"}
              for f in self.features}
        hf["timestamp"] = {"dtype": "float32", "_type": "Value"}
        for name in BOOKKEEPING[1:]:
            hf[name] = {"dtype": "int64", "_type": "Value"}
        return pa.schema(fields, metadata={"huggingface": json.dumps({"info": {"features": hf}})})

    def _resume(self) -> None:
        info = json.loads((self.root / "meta" / "info.json").read_text())
        if info.get("codebase_version") != CODEBASE_VERSION or info.get("fps") != self.fps:
            raise ConfigError(f"{self.root} holds a dataset with another version or fps "
                              f"({info.get('codebase_version')}, {info.get('fps')} fps); use a new --out")
        if info.get("features") != self.info_features():
            raise ConfigError(f"{self.root} holds a dataset with other features (another rig / hand type); "
                              "use a new --out")
        self.episodes = pq.read_table(self.root / EPISODES_FILE).to_pylist()
        self.file_index = max((e["data/file_index"] for e in self.episodes), default=0)
        self.data = pq.read_table(self.root / data_file(self.file_index))
        tasks = pq.read_table(self.root / "meta" / "tasks.parquet").to_pylist()
        self.tasks = [row["__index_level_0__"] for row in sorted(tasks, key=lambda r: r["task_index"])]
        sidecar = self.root / "meta" / "cdf_episodes.json"
        self.sidecar = json.loads(sidecar.read_text()) if sidecar.exists() else []

    @property
    def total_frames(self) -> int:
        return self.episodes[-1]["dataset_to_index"] if self.episodes else 0

    # writing -----------------------------------------------------------------
    def add_episode(self, columns: dict[str, np.ndarray], task: str, partial: bool = False,
                    extra: dict | None = None) -> int:
        """Append one episode (feature name -> frames x dims float array). Returns its index."""
        n = len(next(iter(columns.values())))
        if n == 0:
            raise ValueError("empty episode")
        for f in self.features:
            arr = columns[f.name]
            if arr.shape != (n, len(f.names)) or not np.all(np.isfinite(arr)):
                raise ValueError(f"feature {f.name}: shape {arr.shape} (want {(n, len(f.names))}) or non-finite values")
        episode = len(self.episodes)
        if task not in self.tasks:
            self.tasks.append(task)
        task_index = self.tasks.index(task)
        start = self.total_frames
        book = {"timestamp": (np.arange(n) / self.fps).astype(np.float32), "frame_index": np.arange(n),
                "episode_index": np.full(n, episode), "index": np.arange(start, start + n),
                "task_index": np.full(n, task_index)}
        arrays = [pa.FixedSizeListArray.from_arrays(pa.array(columns[f.name].astype(np.float32).ravel()), len(f.names))
                  for f in self.features]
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
        for f in self.features:
            for k, v in _stats(columns[f.name]).items():
                row[f"stats/{f.name}/{k}"] = v
        for name in BOOKKEEPING:
            for k, v in _stats(book[name].reshape(-1, 1)).items():
                row[f"stats/{name}/{k}"] = [int(x) for x in v] if name != "timestamp" and k in ("min", "max", "count") \
                    else v
        row["meta/episodes/chunk_index"] = 0
        row["meta/episodes/file_index"] = 0
        episodes = [*self.episodes, row]
        sidecar = [*self.sidecar, {"episode_index": episode, "partial": partial, **(extra or {})}]
        # data first, then the files that point into it: a crash in between leaves extra rows, never missing ones
        _atomic_write_table(self.root / data_file(file_index), data)
        _atomic_write_table(self.root / EPISODES_FILE, pa.Table.from_pylist(episodes))
        self._write_tasks()
        self.data, self.file_index, self.episodes, self.sidecar = data, file_index, episodes, sidecar
        self._write_stats()
        self._write_info()
        _atomic_write_bytes(self.root / "meta" / "cdf_episodes.json", json.dumps(sidecar, indent=1).encode())
        return episode

    def _write_tasks(self) -> None:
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
        table = pa.Table.from_arrays([pa.array(range(len(self.tasks)), pa.int64()),
                                      pa.array(self.tasks, pa.large_string())], schema=schema)
        _atomic_write_table(self.root / "meta" / "tasks.parquet", table)

    def _write_stats(self) -> None:
        stats = {}
        for name in [f.name for f in self.features] + list(BOOKKEEPING):
            stats[name] = aggregate([{k.rsplit("/", 1)[1]: v for k, v in e.items()
                                      if k.startswith(f"stats/{name}/")} for e in self.episodes])
            if name in BOOKKEEPING[1:]:
                for k in ("min", "max"):
                    stats[name][k] = [int(x) for x in stats[name][k]]
        _atomic_write_bytes(self.root / "meta" / "stats.json", json.dumps(stats, indent=4).encode())

    def _write_info(self) -> None:
        info = {"codebase_version": CODEBASE_VERSION, "robot_type": self.robot_type,
                "total_episodes": len(self.episodes), "total_frames": self.total_frames,
                "total_tasks": len(self.tasks), "chunks_size": 1000,
                "data_files_size_in_mb": int(round(self.file_limit_bytes / (1024 * 1024))) or 1,
                "video_files_size_in_mb": 200, "fps": self.fps, "splits": {"train": f"0:{len(self.episodes)}"},
                "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet", "video_path": None,
                "features": self.info_features()}
        _atomic_write_bytes(self.root / "meta" / "info.json", json.dumps(info, indent=4).encode())
