"""Thread-safe event counters for node status.

A node's counters are bumped from its loop thread and from Zenoh callback
threads while the status thread reads them once a second.  A plain Counter
read by one thread while another inserts a key can fail ("dictionary
changed size during iteration") or tear; `Counters` takes a lock for every
write and hands readers a copy.  `counters[key] += 1` is safe while one
thread writes a given key; use `incr(key)` where several threads bump the
same key.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator


class Counters:
    """A Counter-like mapping of str -> int with locked writes and copy-on-read."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._data: dict[str, int] = {}

    def incr(self, key: str, n: int = 1) -> None:
        """Add n to key atomically."""
        with self._lock:
            self._data[key] = self._data.get(key, 0) + n

    def __getitem__(self, key: str) -> int:
        with self._lock:
            return self._data.get(key, 0)

    def __setitem__(self, key: str, value: int) -> None:
        with self._lock:
            self._data[key] = value

    def get(self, key: str, default: int = 0) -> int:
        with self._lock:
            return self._data.get(key, default)

    def snapshot(self) -> dict[str, int]:
        """A consistent copy of every counter."""
        with self._lock:
            return dict(self._data)

    def items(self):
        return self.snapshot().items()

    def keys(self):
        return self.snapshot().keys()

    def values(self):
        return self.snapshot().values()

    def __iter__(self) -> Iterator[str]:
        return iter(self.snapshot())

    def __len__(self) -> int:
        with self._lock:
            return len(self._data)

    def __contains__(self, key: object) -> bool:
        with self._lock:
            return key in self._data

    def __repr__(self) -> str:
        return f"Counters({self.snapshot()})"
