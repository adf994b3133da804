"""Single producer per command stream: bind to the live producer, refuse the others.

Every `Publisher` stamps its producer id (`pid`, its Zenoh session id) in the
header and declares the liveliness token `producer/<key>/<pid>` while it
lives.  A subscription opened with `single_producer=True` puts a
`ProducerGate` in front of its handler:

- it binds to the first producer whose token is alive, and refuses samples
  of any other producer (`foreign_producer`) or of a producer without a live
  token (`unknown_producer`), counted per key and reason;
- when the bound producer's token goes away (clean exit, crash, lease
  expiry) it unbinds, so a restarted service (new session, new pid) is bound
  again by its first sample;
- on a stream that allows it (`StreamSpec.takeover`: glove joints and wrist
  poses, what a replay publishes; never the haptics commands that torque a
  glove), a producer whose id starts with the takeover mark (`cdf replay
  --force`, an explicit operator action) is bound as soon as its token appears, in
  place of the bound producer, whose samples are then refused; when the
  takeover token goes away the gate unbinds and the live producer is bound
  again by its next sample;
- when two sequence streams interleave under the bound pid (a copied
  producer id), it cannot tell which is real: it delivers nothing until
  `conflict_hold_s` after the last interleaved sample (`interleaved`), so the
  consumer's own staleness rule holds the hand or releases the glove, and it
  logs the conflict.

This is defence in depth against a clumsy or careless client on an open
demo fabric, not authentication: an id can be copied from the wire and a
token declared by anyone.  Authentication is TLS with client certificates
plus Zenoh access control (`cdf certs`, docs/deploy.md).
"""

from __future__ import annotations

import logging
import threading
import time

import zenoh

from .schema import Message

log = logging.getLogger(__name__)

PRODUCER_PREFIX = "producer"
TAKEOVER_MARK = "takeover-"      # producer ids that take a bound stream over (cdf replay --force)
WARN_EVERY_S = 5.0


def producer_token_key(key: str, pid: str) -> str:
    """The liveliness token a publisher of `key` with producer id `pid` declares."""
    return f"{PRODUCER_PREFIX}/{key}/{pid}"


class ProducerGate:
    """Admits the samples of one live producer of one key (see the module docstring)."""

    def __init__(self, session: zenoh.Session, key: str, conflict_hold_s: float = 1.0,
                 allow_takeover: bool = False):
        if any(c in key for c in "*$?#"):
            raise ValueError(f"a single-producer subscription needs a concrete key, not {key!r}")
        self.key = key
        self.conflict_hold_s = conflict_hold_s
        self.allow_takeover = allow_takeover
        self.bound: str | None = None
        self.binds = 0
        self.conflicts = 0
        self._alive: set[str] = set()
        self._last_seq = -1
        self._conflict_until = 0.0
        self._warned: dict[str, float] = {}
        self._lock = threading.Lock()
        prefix = producer_token_key(key, "")
        self._prefix_len = len(prefix)
        self._sub = session.liveliness().declare_subscriber(prefix + "*", self._on_token, history=True)

    def _on_token(self, sample: zenoh.Sample) -> None:
        pid = str(sample.key_expr)[self._prefix_len:]
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self._alive.add(pid)
                if not (self.allow_takeover and pid.startswith(TAKEOVER_MARK)) or pid == self.bound:
                    return
                previous, self.bound, self._last_seq, self._conflict_until = self.bound, pid, -1, 0.0
                self.binds += 1
            else:
                self._alive.discard(pid)
                if pid != self.bound:
                    return
                self.bound, previous = None, None
        if sample.kind == zenoh.SampleKind.PUT:
            log.warning("%s: taken over by producer %s (cdf replay --force); %s is refused until it ends",
                        self.key, pid, previous or "any other producer")
        else:
            log.warning("%s: producer %s is gone; the next live producer will be bound", self.key, pid)

    def is_alive(self, pid: str) -> bool:
        """Whether `pid` holds a live producer token on this key (cheap: for the flood guard's placing)."""
        with self._lock:
            return pid in self._alive

    def admit(self, msg: Message) -> str | None:
        """None to deliver `msg`, else the drop reason (counted by the caller)."""
        pid, seq, now = msg.pid, msg.seq, time.monotonic()
        with self._lock:
            if pid not in self._alive:
                reason = "unknown_producer"
            elif self.bound is None:
                self.bound, self._last_seq, self._conflict_until = pid, seq, 0.0
                self.binds += 1
                reason = "bound"
            elif pid != self.bound:
                reason = "foreign_producer"
            elif seq <= self._last_seq:
                starts = now >= self._conflict_until
                self._conflict_until = now + self.conflict_hold_s
                self._last_seq = seq
                self.conflicts += starts
                reason = "interleaved_start" if starts else "interleaved"
            else:
                self._last_seq = seq
                reason = "interleaved" if now < self._conflict_until else None
        if reason == "bound":
            log.info("%s: bound to producer %s", self.key, pid)
            return None
        if reason == "interleaved_start":
            log.warning("%s: two sequence streams interleave under producer id %s: holding (nothing "
                        "delivered) until %.1f s after the last one", self.key, pid, self.conflict_hold_s)
            return "interleaved"
        if reason == "foreign_producer" or reason == "unknown_producer":
            self._warn(pid, reason)
        return reason

    def _warn(self, pid: str, reason: str) -> None:
        now = time.monotonic()
        if now - self._warned.get(pid, -WARN_EVERY_S) >= WARN_EVERY_S:
            if len(self._warned) > 64:    # many forged ids: keep the memory bounded
                self._warned.clear()
            self._warned[pid] = now
            log.warning("%s: refused samples of producer %r (%s; bound to %r)", self.key, pid, reason, self.bound)

    def close(self) -> None:
        try:
            self._sub.undeclare()
        except Exception:  # session already closed
            pass
