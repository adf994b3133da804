"""Liveness heartbeat files: one 20-byte file per node, written by its loop thread.

A node proves that its own loop (not merely some thread of the process) is
alive by writing the wall-clock time into `<dir>/<device>.<side>.hb`:

    1765700000123456789\\n        (time.time_ns() as 19 ASCII digits + newline)

The file is written in place through an mmap, at most every 10 ms, so a beat
costs a clock read most of the time and a 20-byte copy otherwise.  Readers
are the glove guardian (which makes the glove safe when the bridge stops
beating), the launch supervisor (which restarts a hung node) and container
health checks, which need no Python:

    test $(( $(date +%s%N) - $(cat FILE) )) -lt 3000000000

`<dir>` is `$CDF_HEARTBEAT_DIR`, else `$XDG_RUNTIME_DIR/cdf`, else
`/tmp/cdf-<uid>`.  A rig namespace, if set, prefixes the file name as
`<namespace with / replaced by _>__`.  The file is left in place when the
node stops: its age then keeps growing, which is what a reader must see.
"""

from __future__ import annotations

import mmap
import os
import time
from pathlib import Path
from typing import Protocol

HEARTBEAT_SIZE = 20                 # 19 digits + "\n"
MIN_INTERVAL_NS = 10_000_000        # at most one write per 10 ms
ENV_DIR = "CDF_HEARTBEAT_DIR"


class _Identity(Protocol):
    device: str
    side: str


def heartbeat_dir() -> Path:
    """The directory heartbeat files live in (not created here)."""
    explicit = os.environ.get(ENV_DIR)
    if explicit:
        return Path(explicit)
    runtime = os.environ.get("XDG_RUNTIME_DIR")
    if runtime:
        return Path(runtime) / "cdf"
    return Path(f"/tmp/cdf-{os.getuid()}")


def heartbeat_path(identity: _Identity, namespace: str = "", dir: str | Path | None = None) -> Path:
    """Heartbeat file of a node (`identity` has `.device` and `.side`, e.g. a NodeIdentity)."""
    base = Path(dir) if dir is not None else heartbeat_dir()
    prefix = f"{namespace.strip('/').replace('/', '_')}__" if namespace.strip("/") else ""
    return base / f"{prefix}{identity.device}.{identity.side}.hb"


def format_beat(t_ns: int) -> bytes:
    """The 20 bytes of one beat."""
    return b"%019d\n" % t_ns


class Heartbeat:
    """Writer of one heartbeat file; `beat()` from the loop that must prove it is alive."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            os.ftruncate(fd, HEARTBEAT_SIZE)
            self._map: mmap.mmap | None = mmap.mmap(fd, HEARTBEAT_SIZE)
        finally:
            os.close(fd)          # the mapping keeps the file open
        self._last = 0
        self.beat(force=True)

    def beat(self, force: bool = False) -> None:
        """Write the current time unless the last write was under 10 ms ago."""
        if self._map is None:
            return
        now = time.monotonic_ns()
        if not force and now - self._last < MIN_INTERVAL_NS:
            return
        self._last = now
        self._map[:HEARTBEAT_SIZE] = format_beat(time.time_ns())

    def close(self) -> None:
        """Unmap the file (it stays on disk, its last beat ageing). Idempotent."""
        if self._map is not None:
            self._map.close()
            self._map = None


def read_beat_ns(path: str | Path) -> int | None:
    """The time of the last beat (ns, wall clock), or None if missing or unreadable."""
    try:
        data = Path(path).read_bytes()
    except OSError:
        return None
    text = data.strip()
    if len(data) != HEARTBEAT_SIZE or not text.isdigit():
        return None
    return int(text)


def read_age_s(path: str | Path) -> float | None:
    """Seconds since the last beat, or None if the file is missing or unreadable."""
    t = read_beat_ns(path)
    if t is None:
        return None
    return (time.time_ns() - t) / 1e9
