"""Driver of the CDF control board over Modbus RTU (RS485, pyserial).

The board answers nothing on any error, so every failure the host can see is
a timeout or a reply that does not check out (length, header, CRC).  Each
transaction is retried `retries` times; the driver counts timeouts, CRC and
framing errors, retries and consecutive failures, and reopens a port that
disappeared (USB adapter unplugged) on the next transaction.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

import serial

from cdf_fabric.counters import Counters
from cdf_fabric.errors import DeviceError, DeviceTimeout

from .registers import DEFAULT_BAUD, LRA_OFF, READS, SLAVE_ADDRESS, WRITE_MULTIPLE_COUNTS, Reg
from .rtu import (
    parse_read_reply,
    read_reply_length,
    read_request,
    write_multiple_reply,
    write_multiple_request,
    write_single_request,
)

log = logging.getLogger(__name__)
T = TypeVar("T")


class ReplyError(DeviceError):
    """A reply arrived but is wrong (length, header or CRC)."""


@dataclass
class BoardConfig:
    """Serial link to the board.

    port: device path or pyserial URL; baud: 500000 on the released board;
    reply_timeout_s: wait for a reply's last byte (the line time of a
    47-byte reply is 0.94 ms); inter_frame_s: silence kept between frames
    (the Modbus spec asks 1.75 ms above 19200 baud; the board works with far
    less, and 0.3 ms keeps >= 200 cycles/s); retries: extra attempts per
    transaction; reopen_interval_s: how often to retry opening a lost port.
    """

    port: str
    baud: int = DEFAULT_BAUD
    slave: int = SLAVE_ADDRESS
    reply_timeout_s: float = 0.015
    inter_frame_s: float = 0.0003
    retries: int = 2
    reopen_interval_s: float = 0.5


class GloveBoard:
    """One CDF board: positions, servos, torque, LRAs, zero calibration, beeper."""

    def __init__(self, cfg: BoardConfig):
        self.cfg = cfg
        self.counters = Counters()     # read by the status thread
        self.consecutive_failures = 0
        self.recent_frames: deque[tuple[str, bytes]] = deque(maxlen=16)  # dumped on protocol errors
        self._serial: serial.SerialBase | None = None
        self._last_open_try = 0.0
        self._last_io = 0.0
        self.answered = False     # a valid reply has arrived at this baud rate since start
        # called before every attempt: the bridge beats its heartbeat here, so a cycle slowed by
        # retries on a bad link still proves that the loop makes progress
        self.progress: Callable[[], None] | None = None

    # port ------------------------------------------------------------------
    def open(self) -> None:
        """Open the port; DeviceError with the path and what to check if it fails."""
        try:
            self._serial = serial.serial_for_url(self.cfg.port, baudrate=self.cfg.baud, bytesize=8,
                                                 parity="N", stopbits=1, timeout=self.cfg.reply_timeout_s,
                                                 write_timeout=0.1, exclusive=True)
        except (serial.SerialException, OSError, ValueError) as exc:
            self._serial = None
            raise DeviceError(f"cannot open glove board port {self.cfg.port}: {exc}. Is the USB-RS485 adapter "
                              f"plugged in, the path right, and the port readable by this user (dialout group)?"
                              ) from exc
        self.counters["opens"] += 1

    def close(self) -> None:
        if self._serial is not None:
            try:
                self._serial.close()
            except (serial.SerialException, OSError):
                pass
            self._serial = None

    @property
    def connected(self) -> bool:
        return self._serial is not None

    def _ensure_open(self) -> serial.SerialBase:
        if self._serial is not None:
            return self._serial
        now = time.monotonic()
        if now - self._last_open_try < self.cfg.reopen_interval_s:
            raise DeviceError(f"port {self.cfg.port} is not open (next reopen attempt soon)")
        self._last_open_try = now
        self.open()
        self.counters["reopens"] += 1
        log.warning("glove board port %s reopened", self.cfg.port)
        assert self._serial is not None
        return self._serial

    # transactions ----------------------------------------------------------
    def _once(self, request: bytes, reply_len: int) -> bytes:
        if self.progress is not None:
            self.progress()
        try:
            port = self._ensure_open()
        except DeviceError:
            self.counters["port_unavailable"] += 1
            raise
        gap = self.cfg.inter_frame_s - (time.perf_counter() - self._last_io)
        if gap > 0:
            time.sleep(gap)
        try:
            if port.in_waiting:
                stale = port.read(port.in_waiting)   # a late reply to an earlier request
                self.counters["stale_bytes"] += len(stale)
            port.write(request)
            reply = port.read(reply_len)
        except serial.SerialTimeoutException as exc:
            # the bytes were handed to the driver but its readiness check ran past write_timeout: on a
            # loaded machine that is this thread starved, not the adapter gone, so no close and reopen
            self.counters["write_timeouts"] += 1
            raise DeviceTimeout(f"write to the glove board on {self.cfg.port} timed out: {exc}") from exc
        except (serial.SerialException, OSError) as exc:
            self.counters["port_errors"] += 1
            log.warning("glove board port %s lost: %s", self.cfg.port, exc)
            self.close()
            self._last_open_try = time.monotonic()
            raise DeviceError(f"glove board port {self.cfg.port} failed: {exc}") from exc
        finally:
            self._last_io = time.perf_counter()
        self.recent_frames.append(("tx", request))
        self.recent_frames.append(("rx", reply))
        if len(reply) < reply_len:
            self.counters["timeouts"] += 1
            raise DeviceTimeout(f"no complete reply from the glove board on {self.cfg.port} at {self.cfg.baud} "
                                f"baud ({len(reply)}/{reply_len} bytes in {self.cfg.reply_timeout_s * 1000:.0f} ms)"
                                f"{self._baud_hint()}")
        return reply

    def _baud_hint(self) -> str:
        """Until the board has answered once, a wrong --baud is as likely as power or wiring."""
        if self.answered:
            return ""
        return (f": no valid reply yet at {self.cfg.baud} baud: check --baud (the released board runs at "
                f"{DEFAULT_BAUD}), then power and the RS485 wiring")

    def _read(self, address: int) -> list[int]:
        words = READS[address].words
        request = read_request(address, words, self.cfg.slave)
        return self.transact(request, read_reply_length(words), lambda r: parse_read_reply(r, words, self.cfg.slave))

    def transact(self, request: bytes, reply_len: int, check: Callable[[bytes], T], retries: int | None = None) -> T:
        """Send a request, read exactly reply_len bytes, validate with `check`; retry on failure.

        `retries` overrides the configured retry count for this transaction.
        `check` raises ValueError for a wrong reply (counted as a CRC or frame
        error).  After the last retry raises DeviceTimeout, ReplyError or DeviceError.
        """
        last: DeviceError | None = None
        for attempt in range((self.cfg.retries if retries is None else retries) + 1):
            if attempt:
                self.counters["retries"] += 1
            try:
                reply = self._once(request, reply_len)
                try:
                    result = check(reply)
                except ValueError as exc:
                    self.counters["crc_errors" if "CRC" in str(exc) else "frame_errors"] += 1
                    raise ReplyError(f"bad reply from the glove board: {exc}{self._baud_hint()}") from exc
            except DeviceError as exc:
                last = exc
                continue
            self.consecutive_failures = 0
            self.answered = True
            return result
        self.consecutive_failures += 1
        self.counters["failures"] += 1
        log.debug("glove board transaction failed (%s); last frames: %s", last,
                  " | ".join(f"{d} {f.hex(' ')}" for d, f in self.recent_frames))
        assert last is not None
        raise last

    def _write_multiple(self, address: int, values: list[int], retries: int | None = None) -> None:
        required = WRITE_MULTIPLE_COUNTS.get(address)
        if required is not None and len(values) != required:
            raise ValueError(f"register 0x{address:04X} takes exactly {required} values, got {len(values)}")
        request = write_multiple_request(address, values, self.cfg.slave)
        expected = write_multiple_reply(address, len(values), self.cfg.slave)

        def check(reply: bytes) -> None:
            if reply != expected:
                raise ValueError("bad CRC" if reply[:6] == expected[:6] else f"unexpected echo {reply.hex(' ')}")

        self.transact(request, len(expected), check, retries)

    def _write_single(self, address: int, value: int) -> None:
        request = write_single_request(address, value, self.cfg.slave)

        def check(reply: bytes) -> None:
            if reply != request:
                raise ValueError("bad CRC" if reply[:6] == request[:6] else f"unexpected echo {reply.hex(' ')}")

        self.transact(request, len(request), check)

    # the board's functions -------------------------------------------------
    def read_positions(self) -> list[int]:
        """The 21 position words (0x0001), as reported (offset +500, wrapped)."""
        return self._read(Reg.POSITIONS)

    def read_servo_raw(self) -> tuple[list[int], list[int], int]:
        """Per servo raw position and load words, and the raw ADC word (0x0080)."""
        words = self._read(Reg.SERVO_RAW)
        return words[0:10:2], words[1:10:2], words[10]

    def write_servo_targets(self, raw_ticks: list[int], retries: int | None = None) -> None:
        """Raw servo targets (no zero offset); turns torque on for ALL five servos, position mode (0x0002)."""
        self._write_multiple(Reg.SERVO_TARGETS, [max(0, min(0xFFFF, int(t))) for t in raw_ticks], retries)

    def write_torque(self, pwm: list[int]) -> None:
        """PWM torque per servo, 0 = torque off (0x0045, even registers of 10)."""
        if len(pwm) != 5:
            raise ValueError("torque takes 5 values")
        regs = [0] * 10
        regs[0::2] = [max(0, min(1000, int(p))) for p in pwm]
        self._write_multiple(Reg.TORQUE, regs)

    def write_lra(self, pairs: list[tuple[int, int]]) -> None:
        """Six LRA channels as (mode byte, gain byte); (0xFF, 0xFF) is off (0x00B0)."""
        if len(pairs) != 6:
            raise ValueError("LRA takes 6 (mode, gain) pairs")
        self.write_lra_words([((m & 0xFF) << 8) | (g & 0xFF) for m, g in pairs])

    def write_lra_words(self, words: list[int]) -> None:
        """Six LRA register words, (mode << 8) | gain each (0x00B0)."""
        if len(words) != 6:
            raise ValueError("LRA takes 6 words")
        self._write_multiple(Reg.LRA, words)

    def lra_off(self) -> None:
        self.write_lra_words([LRA_OFF] * 6)

    def zero_calibration(self) -> None:
        """Store the current pose as every channel's zero (0x0020)."""
        self._write_single(Reg.ZERO_CALIBRATION, 1)

    def beep(self, on: bool) -> None:
        self._write_single(Reg.BEEP, 1 if on else 0)

    def safe_state(self) -> bool:
        """Torque off, then LRAs off; True if both writes were acknowledged."""
        ok = True
        for action in (lambda: self.write_torque([0] * 5), self.lra_off):
            try:
                action()
            except DeviceError as exc:
                log.warning("safe state write failed: %s", exc)
                ok = False
        return ok


def open_board(cfg: BoardConfig, wait_s: float) -> GloveBoard:
    """Open the board port, waiting up to wait_s for it to appear."""
    board = GloveBoard(cfg)
    deadline = time.monotonic() + wait_s
    while True:
        try:
            board.open()
            return board
        except DeviceError:
            if time.monotonic() >= deadline:
                raise
            time.sleep(0.1)
