"""Typed publishers and validating subscribers over a Zenoh session.

A `Publisher` stamps each message with its sequence number and publish time
and uses the QoS of its stream.  A `Subscription` decodes every sample,
counts what it drops (per key and reason) and hands only valid messages to
application code.  `Latest` keeps the newest valid message with its arrival
time, for fixed-rate loops that need "the current value, unless stale".
"""

from __future__ import annotations

import itertools
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import zenoh

from .errors import MessageError
from .flood import DEFAULT_LIMIT, MAX_SOURCE_BYTES, FloodGuard, FloodLimit
from .lag import QueueingDelay
from .producers import TAKEOVER_MARK, ProducerGate, producer_token_key
from .schema import Message, decode
from .streams import StreamSpec, stream_for_key

_PUBLISHER_NUMBERS = itertools.count(1)


class Publisher:
    """Publishes one stream's messages on one key, with the stream's QoS.

    Its producer id (`pid`: the session id and a per-process number) goes in
    every header, and it holds the liveliness token producer/<key>/<pid>
    while it lives, for single-producer consumers (cdf_fabric.producers).
    A `takeover` publisher's id carries the takeover mark: those consumers
    bind to it in place of the live producer while it lives.
    """

    def __init__(self, session: zenoh.Session, spec: StreamSpec, key: str, takeover: bool = False):
        self.spec = spec
        self.key = key
        self.pid = f"{TAKEOVER_MARK if takeover else ''}{session.info.zid()}-{next(_PUBLISHER_NUMBERS)}"
        self._token = session.liveliness().declare_token(producer_token_key(key, self.pid))
        self._pub = session.declare_publisher(
            key, priority=spec.priority, congestion_control=spec.congestion, express=spec.express,
            reliability=zenoh.Reliability.RELIABLE if spec.reliable else zenoh.Reliability.BEST_EFFORT)
        self._seq = 0
        self._lock = threading.Lock()
        self._source = self.pid.encode()     # the attachment: subscribers' flood guards read it undecoded
        self.sent = 0

    def put(self, msg: Message) -> Message:
        """Stamp seq and pub_ns (and src_ns if unset), validate, publish. Returns the stamped message."""
        if not isinstance(msg, self.spec.schema):
            raise TypeError(f"{self.key} carries {self.spec.schema.__name__}, not {type(msg).__name__}")
        with self._lock:
            msg.seq = self._seq
            msg.pid = self.pid
            self._seq += 1
            msg.pub_ns = time.time_ns()
            if msg.src_ns == 0:
                msg.src_ns = msg.pub_ns
            payload = msg.encode()
            self._pub.put(payload, attachment=self._source)
            self.sent += 1
        return msg

    def close(self) -> None:
        for declared in (self._pub, self._token):
            try:
                declared.undeclare()
            except Exception:  # session already closed: nothing left to undeclare
                pass


Handler = Callable[[Message, str, int], None]


class DropCounter:
    """Thread-safe counts of dropped samples, by key and by reason."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.by_key: Counter[str] = Counter()
        self.by_reason: Counter[str] = Counter()
        self.last_error: str = ""

    def drop(self, key: str, reason: str, detail: str) -> None:
        with self._lock:
            self.by_key[key] += 1
            self.by_reason[reason] += 1
            self.last_error = f"{key}: {detail}"

    @property
    def total(self) -> int:
        with self._lock:
            return sum(self.by_key.values())

    def snapshot(self) -> dict[str, int]:
        """Counters for the status message: drop_<reason> and drops total."""
        with self._lock:
            out = {f"drop_{reason}": n for reason, n in self.by_reason.items()}
            out["drops"] = sum(self.by_key.values())
            return out


def strip_namespace(key: str, namespace: str) -> str:
    """Remove the rig namespace from a key seen by a session without that namespace."""
    if namespace and key.startswith(namespace + "/"):
        return key[len(namespace) + 1:]
    return key


def _source(sample: zenoh.Sample) -> bytes | None:
    """The producer id a sample is attached with (b"" without one; None if too long to be one of ours)."""
    attachment = sample.attachment
    if attachment is None:
        return b""
    if len(attachment) > MAX_SOURCE_BYTES:
        return None
    return attachment.to_bytes()


class Subscription:
    """Subscribes a key expression, decodes by stream, drops and counts invalid samples.

    `spec` fixes the expected schema; without it the schema is looked up per
    key in the stream registry (for wildcard tools such as echo and doctor)
    and keys outside the contract are counted as `unknown_key` drops.
    With `single_producer=True` (a concrete key) only the bound live producer
    is delivered; the others are counted (cdf_fabric.producers).
    Samples beyond their source's flood budget on a key (cdf_fabric.flood) are
    dropped before decoding and counted as `flood`; `flood=None` turns the guard off.
    The handler runs on Zenoh's callback thread: keep it short.
    """

    def __init__(self, session: zenoh.Session, key_expr: str, handler: Handler,
                 spec: StreamSpec | None = None, drops: DropCounter | None = None,
                 on_invalid: Callable[[str, MessageError], None] | None = None,
                 single_producer: bool = False, conflict_hold_s: float = 1.0,
                 flood: FloodLimit | None = DEFAULT_LIMIT):
        self.key_expr = key_expr
        self.spec = spec
        self.handler = handler
        self.drops = drops or DropCounter()
        self.on_invalid = on_invalid
        self.received = 0
        self.delivered = 0
        self.gate = ProducerGate(session, key_expr, conflict_hold_s, allow_takeover=spec is not None and spec.takeover) \
            if single_producer else None
        trusted = (lambda source: self.gate.is_alive(source.decode("utf-8", "replace"))) if self.gate else None
        self.flood = FloodGuard(flood, trusted=trusted) if flood is not None else None
        # built once: in a flood this drop path runs for every sample
        self._flood_detail = f"more than {flood.rate_hz:g} samples/s from one source on this key" \
            if flood is not None else ""
        self._sub = session.declare_subscriber(key_expr, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        recv_ns = time.time_ns()
        key = str(sample.key_expr)
        self.received += 1
        if self.flood is not None and not self.flood.admit(key, _source(sample)):
            self.drops.drop(key, "flood", self._flood_detail)
            return
        spec = self.spec or stream_for_key(key)
        try:
            if spec is None:
                raise MessageError("unknown_key", f"{key} is not a stream of the contract")
            msg = decode(spec.schema, sample.payload.to_bytes())
        except MessageError as err:
            self.drops.drop(key, err.reason, str(err))
            if self.on_invalid is not None:
                self.on_invalid(key, err)
            return
        if self.gate is not None:
            refused = self.gate.admit(msg)
            if refused is not None:
                self.drops.drop(key, refused, f"producer {msg.pid!r}, bound to {self.gate.bound!r}")
                return
        self.delivered += 1
        try:
            self.handler(msg, key, recv_ns)
        except Exception as exc:  # a faulty handler must not kill Zenoh's thread; count it
            self.drops.drop(key, "handler_error", f"{type(exc).__name__}: {exc}")

    def close(self) -> None:
        try:
            self._sub.undeclare()
        except Exception:  # session already closed
            pass
        if self.gate is not None:
            self.gate.close()


@dataclass
class Stamped:
    """A message with its key and arrival times (wall ns and monotonic s)."""

    msg: Message
    key: str
    recv_ns: int
    recv_mono: float


class Latest:
    """The newest valid message of a subscription, with its age.

    With `max_queue_s`, a sample that waited longer than that in a queue on
    the way (cdf_fabric.lag: its lag beyond the stream's fastest recent
    sample, no clock sync needed) counts as stale: `get()` returns None for
    it, as for a sample older than `max_age_s`.  `late` counts such samples,
    `newest_late` says whether the newest was one, and `queued_s` is the
    newest sample's queueing delay.
    """

    def __init__(self, max_queue_s: float | None = None) -> None:
        self._lock = threading.Lock()
        self._value: Stamped | None = None
        self._value_late = False
        self.count = 0
        self.max_queue_s = max_queue_s
        self._queueing = QueueingDelay(max_queue_s) if max_queue_s is not None else None
        self.late = 0
        self.queued_s = 0.0

    def __call__(self, msg: Message, key: str, recv_ns: int) -> None:
        stamped = Stamped(msg, key, recv_ns, time.monotonic())
        with self._lock:
            late = False
            if self._queueing is not None:
                self.queued_s = self._queueing.observe(msg.pid, msg.seq, msg.pub_ns, recv_ns, stamped.recv_mono)
                late = self.queued_s > self.max_queue_s
                self.late += late
            self._value, self._value_late = stamped, late
            self.count += 1

    @property
    def newest_late(self) -> bool:
        """Whether the newest sample waited longer than `max_queue_s` on the way."""
        with self._lock:
            return self._value_late

    def get(self, max_age_s: float | None = None) -> Stamped | None:
        """The newest value, or None if there is none, it is older than max_age_s or it came late."""
        with self._lock:
            value, late = self._value, self._value_late
        if value is None or late:
            return None
        if max_age_s is not None and time.monotonic() - value.recv_mono > max_age_s:
            return None
        return value

    def age_s(self) -> float | None:
        with self._lock:
            value = self._value
        return None if value is None else time.monotonic() - value.recv_mono
