"""A serial device on a pseudo-terminal: frame cutting, line time, fault injection.

Generic over the device: `respond(frame, now) -> reply | None` does the
protocol, `frame_length(buffer) -> int | None` says when a request is
complete (None: wait for the inter-frame gap).  The PTY's slave side is
symlinked at the requested path, so a driver opens it like any serial port
and cannot tell it from a USB-RS485 adapter.

The line rate is real: the device reads the baud rate the client set on the
slave side, and when it differs from the modelled rate both directions go
through `uart.reframe`, so the device decodes the client's request as its
UART would (garbage, hence almost always silence and never a command) and the
client decodes the device's reply as garbage.
"""

from __future__ import annotations

import ctypes
import logging
import os
import select
import threading
import time
import tty
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .uart import client_baud, reframe

log = logging.getLogger(__name__)
SERVICE_WINDOW = 20_000      # recent requests kept for the service-time summary
MAX_WAKE_LEAD_S = 0.0003     # the wake-ahead (10th percentile of recent sleep overshoots), at most
PR_SET_TIMERSLACK = 29


@dataclass
class LinkConfig:
    """Where the PTY appears, how fast the modelled line is, and which faults to inject.

    drop_pct: % of requests that get no reply; corrupt_pct: % of replies with one
    bit flipped; delay_ms: extra delay before every reply; disconnect_after_s:
    remove the port (as if unplugged) after this many seconds, and bring it
    back after reconnect_after_s more (None: stay gone). `PtyDevice.unplug` does
    the same on demand (a test unplugs once the client is known to be running).
    """

    link: str
    baud: int = 500_000
    gap_s: float = 0.0015
    processing_s: float = 0.00005
    drop_pct: float = 0.0
    corrupt_pct: float = 0.0
    delay_ms: float = 0.0
    disconnect_after_s: float | None = None
    reconnect_after_s: float | None = None
    seed: int = 3
    honour_client_baud: bool = True


@dataclass
class LinkCounters:
    frames: int = 0
    replies: int = 0
    dropped: int = 0
    corrupted: int = 0
    disconnects: int = 0
    baud_mismatch_chunks: int = 0   # request chunks the client sent at a rate other than the device's
    late: int = 0                   # replies whose device work took longer than their line time


class PtyDevice:
    """Serves one emulated device on a PTY until `stop` is set."""

    def __init__(self, cfg: LinkConfig, respond: Callable[[bytes, float], bytes | None],
                 frame_length: Callable[[bytes], int | None],
                 corrupt: Callable[[bytes, np.random.Generator], bytes] | None = None):
        self.cfg = cfg
        self.respond = respond
        self.frame_length = frame_length
        self.corrupt = corrupt or flip_one_bit
        self.stop = threading.Event()
        self.counters = LinkCounters()
        self._rng = np.random.default_rng(cfg.seed)
        self._t0 = time.monotonic()
        self._unplug_asked = False            # set by `unplug` (maybe from a signal handler)
        self._clock = time.monotonic          # injectable for tests of the line-time model
        self._sleep = _sleep_precise
        self._master: int | None = None
        self._slave: int | None = None
        self._client_baud: int | None = None    # set while answering a client at another rate
        # per answered request: the device's own time from the request's last byte to its reply being ready
        # (Python work + wake-up), against the modelled line time it must fit in
        self.service_s: deque[float] = deque(maxlen=SERVICE_WINDOW)
        # per reply that waited for its line time: when it was written minus when the line model says it is
        # due (+ late, - early); the sleep's own overshoot is learned and slept ahead of (`_wake_lead_s`)
        self.reply_error_s: deque[float] = deque(maxlen=SERVICE_WINDOW)
        self._overshoots: deque[float] = deque(maxlen=200)   # recent sleeps' overshoot, for the wake-ahead
        self._sleeps = 0
        self._wake_lead_s = 0.0

    def now(self) -> float:
        return time.monotonic() - self._t0

    # PTY lifecycle ---------------------------------------------------------
    def open(self) -> str:
        master, slave = os.openpty()
        tty.setraw(slave)
        self._master, self._slave = master, slave
        link = Path(self.cfg.link)
        if link.is_symlink() or link.exists():
            link.unlink()
        link.parent.mkdir(parents=True, exist_ok=True)
        link.symlink_to(os.ttyname(slave))
        return os.ttyname(slave)

    def close(self) -> None:
        link = Path(self.cfg.link)
        if link.is_symlink():
            link.unlink()
        for fd in (self._master, self._slave):
            if fd is not None:
                os.close(fd)
        self._master = self._slave = None

    def unplug(self) -> None:
        """Unplug now, then replug after `reconnect_after_s` (None: stay gone, and `serve` returns); safe in a
        signal handler. Ignored while unplugged. The one unplug of the run: a later `disconnect_after_s` is
        not done."""
        if self._master is not None:
            self._unplug_asked = True

    # serving ---------------------------------------------------------------
    def serve(self) -> None:
        """Answer requests until stopped, honouring the disconnect schedule."""
        fine_timer_slack()
        try:
            while not self.stop.is_set():
                until = self.cfg.disconnect_after_s
                self._serve_until(None if until is None else self._t0 + until)
                if self.stop.is_set():
                    break
                self.counters.disconnects += 1
                log.warning("emulated unplug of %s", self.cfg.link)
                self.close()
                if self.cfg.reconnect_after_s is None or self.stop.wait(self.cfg.reconnect_after_s):
                    break
                self.open()
                self._unplug_asked = False           # this unplug's request, or one asked while unplugged: done
                log.warning("emulated replug of %s", self.cfg.link)
                self.cfg.disconnect_after_s = None   # one unplug per run
        finally:
            self.close()

    def _serve_until(self, deadline: float | None) -> None:
        buf = b""
        last_rx = 0.0
        while not self.stop.is_set():
            if self._unplug_asked or (deadline is not None and time.monotonic() >= deadline):
                return
            timeout = self.cfg.gap_s if buf else 0.05
            ready, _, _ = select.select([self._master], [], [], timeout)
            if ready:
                try:
                    chunk = os.read(self._master, 4096)
                except OSError:
                    chunk = b""   # no slave open right now: nothing to read
                    time.sleep(0.01)
                if chunk:
                    buf += self._received(chunk)
                    last_rx = time.monotonic()
            # cut every complete frame; anything else waits for the inter-frame gap
            frames = []
            while buf:
                n = self.frame_length(buf)
                if n is None or len(buf) < n:
                    break
                frames.append(buf[:n])
                buf = buf[n:]
            if buf and time.monotonic() - last_rx >= self.cfg.gap_s:
                frames.append(buf)
                buf = b""
            if frames:
                self._answer(frames, last_rx)

    def _received(self, chunk: bytes) -> bytes:
        """What the device's UART decodes from a chunk the client wrote at its own rate."""
        self._client_baud = None
        if not self.cfg.honour_client_baud or self._slave is None:
            return chunk
        baud = client_baud(self._slave)
        if baud is None or baud == self.cfg.baud:
            return chunk
        self._client_baud = baud
        self.counters.baud_mismatch_chunks += 1
        if self.counters.baud_mismatch_chunks == 1:
            log.warning("client on %s runs at %d baud, the device at %d: both sides see garbage",
                        self.cfg.link, baud, self.cfg.baud)
        return reframe(chunk, baud, self.cfg.baud)

    def _answer(self, frames: list[bytes], rx_at: float) -> None:
        """Reply to requests that arrived together, after the line time of all of them and their replies.

        The line time counts from `rx_at` (monotonic time the last request
        byte was read), not from when the Python work is done: the emulator
        models the line, so its own processing and wake-up delay come out of
        the modelled time instead of adding to it.  One sleep for the whole
        batch: per-frame sleeps would add the OS's sleep overshoot once per
        frame, which the real line does not have.
        """
        wire_bytes = 0
        out = b""
        now = self.now()             # the batch arrived together: one instant for the device model
        for frame in frames:
            self.counters.frames += 1
            wire_bytes += len(frame)
            reply = self.respond(frame, now)
            if reply is None:
                continue
            if self.cfg.drop_pct and self._rng.uniform(0, 100) < self.cfg.drop_pct:
                self.counters.dropped += 1
                continue
            if self.cfg.corrupt_pct and self._rng.uniform(0, 100) < self.cfg.corrupt_pct:
                reply = self.corrupt(reply, self._rng)
                self.counters.corrupted += 1
            wire_bytes += len(reply)
            out += reply
            self.counters.replies += 1
        if not out:
            return
        if self._client_baud is not None:
            out = reframe(out, self.cfg.baud, self._client_baud)
        wait = wire_bytes * 10.0 / self.cfg.baud + self.cfg.processing_s * len(frames) + self.cfg.delay_ms / 1000.0
        service = self._clock() - rx_at
        self.service_s.append(service / len(frames))
        if service > wait:
            self.counters.late += 1
        self._wait_until(rx_at + wait)
        try:
            os.write(self._master, out)
        except OSError as exc:
            log.debug("reply not written: %s", exc)

    def _wait_until(self, due: float) -> None:
        """Sleep until `due` (monotonic), waking ahead by the sleep overshoot that nearly always happens.

        A sleep here overshoots by about 80 us in the median (more on a busy
        machine), which would make every emulated reply late against the line
        it models.  The device keeps the overshoots of its recent sleeps and
        wakes ahead by their 10th percentile (at most MAX_WAKE_LEAD_S): a
        reply is then early only when a sleep overshoots less than 9 in 10 of
        the recent ones, and then by less than that difference; a wait shorter
        than the lead is slept plainly.  `reply_error_s` keeps how far off
        each reply was (+ late).
        """
        lead = self._wake_lead_s
        before = self._clock()
        ahead = due - before
        planned = ahead - lead if ahead > lead else ahead
        self._sleep(planned)
        woke = self._clock()
        self.reply_error_s.append(woke - due)
        if planned <= 0:
            return                                   # late work (counted): no sleep, nothing to learn
        self._overshoots.append(min(MAX_WAKE_LEAD_S, max(0.0, woke - before - planned)))
        self._sleeps += 1
        if len(self._overshoots) >= 20 and self._sleeps % 10 == 0:
            ordered = sorted(self._overshoots)      # 200 values, no numpy: its first call imports for ms
            self._wake_lead_s = ordered[len(ordered) // 10]


def fine_timer_slack() -> None:
    """Ask Linux for 1 us timer slack on this thread (default 50 us): line-time sleeps end nearer their time."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_TIMERSLACK, 1000, 0, 0, 0)
    except (OSError, AttributeError):
        pass                                         # not Linux: the default slack stays


def _us(values: deque[float], q: float) -> float:
    return round(float(np.percentile(np.asarray(values), q)) * 1e6, 1) if values else 0.0


def service_summary(device: PtyDevice) -> dict[str, float]:
    """The device's own timing over the recent window, in us: service time per request (its Python work
    and wake-up, median and p99), how far replies were off their modelled line time (median, p99; +
    late), and the count of replies its work made late."""
    return {"service_p50_us": _us(device.service_s, 50), "service_p99_us": _us(device.service_s, 99),
            "reply_error_p50_us": _us(device.reply_error_s, 50), "reply_error_p99_us": _us(device.reply_error_s, 99),
            "late": device.counters.late}


def _sleep_precise(seconds: float) -> None:
    """Sleep for the modelled line time.

    A plain sleep overshoots (about 80 us median here with 1 us timer slack);
    `PtyDevice._wait_until` learns that and wakes ahead of it.  Spinning for
    precision would steal a core from the bridge on a 2-core machine and
    distort its timing far more.
    """
    if seconds > 0:
        time.sleep(seconds)


def flip_one_bit(frame: bytes, rng: np.random.Generator) -> bytes:
    """Flip one random bit of a frame (the corruption fault)."""
    if not frame:
        return frame
    data = bytearray(frame)
    i = int(rng.integers(len(data)))
    data[i] ^= 1 << int(rng.integers(8))
    return bytes(data)
