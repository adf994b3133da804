"""The recorder's control surface: `recorder/control` queries and the client behind `cdf record start|stop|status`.

Every query gets exactly one text reply; a refusal or a failure starts with
`error: ` and says why. A stop is answered at once; the episode's write
completes later and is reported on `recorder/event`.
"""

from __future__ import annotations

import logging
import queue
import sys
import threading
from collections.abc import Callable

import zenoh

from cdf_fabric.control import ask_session
from cdf_fabric.messages import RecorderEvent
from cdf_fabric.pubsub import Subscription
from cdf_fabric.session import ZenohConfig, open_session
from cdf_fabric.streams import RECORDER_EVENT

log = logging.getLogger(__name__)
CONTROL_KEY = "recorder/control"
EVENT_KEY = RECORDER_EVENT.template
MAX_TEXT = 256                  # the wire's string limit
ACTIONS = ("start", "stop", "status")


def event_message(event: dict) -> RecorderEvent:
    """The `recorder/event` message of one writer outcome (a dict from the saver)."""
    return RecorderEvent(event=event["event"], episode=event.get("episode", -1), frames=event.get("frames", 0),
                         partial=bool(event.get("partial", False)), late_slots=event.get("late_slots", 0),
                         reason=str(event.get("reason", ""))[:MAX_TEXT], path=str(event.get("path", ""))[:MAX_TEXT])


class ControlWorker:
    """Answers control queries on its own thread, off the Zenoh callback (a start checks the disk).

    `submit` is the queryable's handler: it only queues the query.
    """

    def __init__(self, answer: Callable[[str], str]):
        self.answer = answer
        self._queries: queue.SimpleQueue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, name="recorder-control", daemon=True)
        self._thread.start()

    def submit(self, query: zenoh.Query) -> None:
        self._queries.put(query)

    def close(self, timeout_s: float = 2.0) -> None:
        self._queries.put(None)
        self._thread.join(timeout_s)

    def _run(self) -> None:
        while (query := self._queries.get()) is not None:
            try:
                query.reply(CONTROL_KEY, self.answer(str(query.parameters)).encode())
            except Exception as exc:  # noqa: BLE001 - the querier may be gone
                log.warning("control reply not sent: %s", exc)
            finally:
                query.drop()


def query_control(session: zenoh.Session, action: str, task: str | None = None,
                  timeout_s: float = 5.0) -> list[str]:
    """Send one control query; returns the text of every reply (one per running recorder)."""
    if action not in ACTIONS:
        raise ValueError(f"action must be one of {ACTIONS}")
    return ask_session(session, CONTROL_KEY, {"action": action, **({"task": task} if task else {})}, timeout_s)


def request(zenoh_cfg: ZenohConfig, action: str, task: str | None = None, timeout_s: float = 5.0,
            wait_s: float = 0.0) -> tuple[list[str], RecorderEvent | None]:
    """One control query: every recorder's answer and, for an accepted stop, the write's outcome
    (the first `recorder/event` within wait_s; None when none came)."""
    session = open_session(zenoh_cfg)
    events: queue.SimpleQueue = queue.SimpleQueue()
    try:
        sub = Subscription(session, EVENT_KEY, lambda msg, key, recv_ns: events.put(msg), spec=RECORDER_EVENT)
        replies = query_control(session, action, task, timeout_s)
        event = None
        if action == "stop" and replies and wait_s > 0 and not any(t.startswith("error:") for t in replies):
            try:
                event = events.get(timeout=wait_s)
            except queue.Empty:
                pass
        sub.close()
        return replies, event
    finally:
        session.close()


def run_control(zenoh_cfg: ZenohConfig, action: str, task: str | None, timeout_s: float,
                wait_s: float = 0.0) -> int:
    """`cdf record start|stop|status`: print each recorder's answer (and, for a stop, the write's outcome).

    Exit 0 when every answer is positive, 1 when none came, one refused, or a write failed.
    """
    replies, event = request(zenoh_cfg, action, task, timeout_s, wait_s)
    if not replies:
        print(f"cdf record {action}: no recorder answered on {CONTROL_KEY} within {timeout_s:g} s "
              "(is `cdf record --out DIR` running in this namespace?)", file=sys.stderr)
        return 1
    for text in replies:
        print(text, flush=True)
    code = 1 if any(t.startswith("error:") for t in replies) else 0
    if action == "stop" and code == 0 and wait_s > 0:
        code = _report_write(event, wait_s)
    return code


def _report_write(event: RecorderEvent | None, wait_s: float) -> int:
    if event is None:
        print(f"the episode is still being written after {wait_s:g} s; watch {EVENT_KEY} or `cdf record status`",
              flush=True)
        return 0
    if event.event == "saved":
        print(f"saved episode {event.episode} ({event.frames} frames{', partial' if event.partial else ''})",
              flush=True)
        return 0
    print(f"error: episode not saved ({event.event}): {event.reason or event.path}", flush=True)
    return 1
