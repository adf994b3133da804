"""`cdf echo KEY_EXPR`: print every decoded payload as one JSON line."""

from __future__ import annotations

import json
import sys
import threading
from typing import TextIO

from ..errors import MessageError
from ..node import Node, NodeIdentity
from ..schema import Message
from ..session import ZenohConfig


def _short(value: object) -> str:
    """Binary fields (an encoded image) print as their size, not as megabytes of text."""
    if isinstance(value, bytes):
        return f"<{len(value)} bytes>"
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


def _line(key: str, msg: Message, recv_ns: int) -> str:
    """One sample as JSON; `recv_ns` is when this process received it (wall clock, like the header's stamps)."""
    return json.dumps({"key": key, "schema": msg.SCHEMA, "recv_ns": recv_ns, "msg": msg.to_dict()},
                      separators=(",", ":"), default=_short)


def run_echo(zenoh_cfg: ZenohConfig, key_expr: str, count: int | None = None,
             duration_s: float | None = None, out: TextIO = sys.stdout) -> int:
    """Print samples under key_expr until Ctrl-C, `count` valid samples, or `duration_s`."""
    lock = threading.Lock()
    seen = 0
    with Node(NodeIdentity("echo", "both"), zenoh_cfg) as node:
        def on_msg(msg: Message, key: str, recv_ns: int) -> None:
            nonlocal seen
            with lock:
                if count is not None and seen >= count:
                    return          # samples still arriving while the node shuts down
                out.write(_line(key, msg, recv_ns) + "\n")
                out.flush()
                seen += 1
                if count is not None and seen >= count:
                    node.stop.set()

        def on_invalid(key: str, err: MessageError) -> None:
            with lock:
                out.write(json.dumps({"key": key, "error": err.reason, "detail": err.detail}) + "\n")
                out.flush()

        sub = node.subscribe(key_expr, on_msg)
        sub.on_invalid = on_invalid
        node.wait(duration_s)
    return 0
