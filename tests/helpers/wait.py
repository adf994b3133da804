"""Waiting for a condition with a deadline, and reading a child's output lines in the background.

Tests never sleep to synchronise: they wait until what they need is true,
and fail with what they saw if it does not become true in time.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import IO, TypeVar

from cdf_fabric.node import STOP_GRACE_S

T = TypeVar("T")

# How long a test waits for a signalled node to exit: a node that hangs in its stop dumps its stacks and exits 1
# at STOP_GRACE_S (so `wait(STOP_WAIT_S) == 0` still fails on a hang), and a loaded machine's slow but clean
# stop is not a failure.
STOP_WAIT_S = STOP_GRACE_S + 5.0


def wait_until(condition: Callable[[], T], timeout: float = 10.0, what: str = "condition",
               interval: float = 0.01, detail: Callable[[], object] | None = None,
               poll_s: float | None = None, every: Callable[[], object] | None = None) -> T:
    """Poll `condition` until it returns something truthy (returned) or fail after `timeout` seconds.

    `poll_s` is another name for `interval`; `every` is called before each poll (e.g. to keep
    publishing while waiting for the effect).
    """
    if poll_s is not None:
        interval = poll_s
    deadline = time.monotonic() + timeout
    while True:
        if every is not None:
            every()
        value = condition()
        if value:
            return value
        if time.monotonic() >= deadline:
            seen = f"; last seen: {detail()!r}" if detail is not None else ""
            raise AssertionError(f"{what} not reached within {timeout} s{seen}")
        time.sleep(interval)


class Lines:
    """Collects the lines of a text stream (a child's stdout or stderr) on a daemon thread."""

    def __init__(self, stream: IO[str] | None):
        self.items: list[str] = []
        self._lock = threading.Lock()
        if stream is not None:
            threading.Thread(target=self._read, args=(stream,), daemon=True).start()

    def _read(self, stream: IO[str]) -> None:
        try:
            for line in stream:
                with self._lock:
                    self.items.append(line)
        except (ValueError, OSError):   # stream closed by the test's cleanup
            pass

    def snapshot(self) -> list[str]:
        with self._lock:
            return list(self.items)

    def matching(self, needle: str) -> list[str]:
        return [line for line in self.snapshot() if needle in line]

    def wait_for(self, needle: str, timeout: float = 10.0) -> str:
        """The first line containing needle, waiting up to timeout seconds."""
        found = wait_until(lambda: self.matching(needle), timeout, f"a line with {needle!r}",
                           detail=lambda: self.snapshot()[-5:])
        return found[0]


def wait_live(session, node: str, timeout: float = 15.0) -> None:
    """Wait until the liveliness token of `node` ("device/side") is visible on the fabric.

    A node declares its token after installing its signal handlers, so a live
    token also means the node is ready for SIGINT / SIGTERM.
    """
    from cdf_fabric.streams import LIVELINESS_PREFIX

    key = f"{LIVELINESS_PREFIX}/{node}"

    def live() -> bool:
        return any(str(reply.ok.key_expr) == key for reply in session.liveliness().get(key, timeout=1.0)
                   if reply.ok is not None)

    wait_until(live, timeout, f"liveliness of {node}", interval=0.05)
