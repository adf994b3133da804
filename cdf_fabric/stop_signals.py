"""SIGINT / SIGTERM -> a `threading.Event`, without a deadlock.

A Python signal handler runs in the main thread between two bytecodes, and that
may be while the main thread holds the Event's own lock (inside `Event.wait()`,
which every loop here waits on).  `Event.set()` from the handler then blocks on
that lock forever: the process ignores SIGTERM until it is killed (seen as
nodes and emulators that did not stop in 20 s).  So the handler only puts the
signal on a `queue.SimpleQueue` (reentrant: made for signal handlers) and a
watcher thread sets the event.
"""

from __future__ import annotations

import queue
import signal
import threading
from collections.abc import Callable

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopSignals:
    """Installs handlers that stop `stop`; `on_signal(signum)` runs first, in the watcher thread."""

    def __init__(self, stop: threading.Event, on_signal: Callable[[int], None] | None = None,
                 signals: tuple[int, ...] = STOP_SIGNALS):
        self.stop, self.on_signal, self.signals = stop, on_signal, signals
        self._queue: queue.SimpleQueue[int | None] = queue.SimpleQueue()
        self._old: dict[int, object] = {}

    def install(self) -> StopSignals:
        """Install the handlers (main thread only) and start the watcher."""
        threading.Thread(target=self._watch, name="stop-signals", daemon=True).start()
        for sig in self.signals:
            self._old[sig] = signal.signal(sig, self._handler)
        return self

    def restore(self) -> None:
        """Put the previous handlers back and end the watcher."""
        for sig, handler in self._old.items():
            signal.signal(sig, handler)
        self._old.clear()
        self._queue.put(None)

    def _handler(self, signum: int, frame: object) -> None:
        self._queue.put(signum)          # nothing else here: no lock may be taken in a handler

    def _watch(self) -> None:
        while (signum := self._queue.get()) is not None:
            if self.on_signal is not None:
                try:
                    self.on_signal(signum)
                except Exception:        # the stop must happen whatever the callback does
                    pass
            self.stop.set()


def stop_on_signals(stop: threading.Event) -> StopSignals:
    """SIGINT and SIGTERM set `stop` (for a process's main program; never undone)."""
    return StopSignals(stop).install()
