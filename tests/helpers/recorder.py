"""Recorder test helpers: the `recorder/event` messages a test sees."""

from __future__ import annotations

from cdf_fabric.pubsub import Subscription
from cdf_fabric.streams import RECORDER_EVENT

from .wait import wait_until


class EventLog:
    """Every `recorder/event` message (as dicts), in arrival order."""

    def __init__(self, session):
        self.items: list[dict] = []
        self.sub = Subscription(session, "recorder/event", lambda m, k, t: self.items.append(m.to_dict()),
                                spec=RECORDER_EVENT)

    def wait(self, n: int, timeout: float = 20.0) -> list[dict]:
        wait_until(lambda: len(self.items) >= n, timeout, f"{n} recorder events (have {self.items})")
        return self.items
