"""Transports of the Ruiyan protocol: RS485 over pyserial, CAN over python-can.

Both move (can_id, 8 data bytes) pairs.  RS485 wraps them in 13-byte frames
and resynchronises on the byte stream; CAN carries them natively (optional
extra `can`).
"""

from __future__ import annotations

import logging
import os
import select
import time
from dataclasses import dataclass

import serial

from cdf_fabric.errors import ConfigError, DeviceError

from .ruiyan import FrameScanner, frame

DEFAULT_BAUD = 460_800
log = logging.getLogger(__name__)


class HandTransport:
    """Sends and receives Ruiyan (can_id, data) pairs."""

    name = "transport"

    def open(self) -> None: ...

    def close(self) -> None: ...

    def send(self, frames: list[tuple[int, bytes]], flush: bool = True) -> None:
        """Write frames; flush: first drop unread input (late replies of an earlier cycle)."""
        raise NotImplementedError

    def receive(self, timeout_s: float) -> list[tuple[int, bytes]]:
        """Whatever complete frames arrive within timeout_s (may be empty)."""
        raise NotImplementedError

    def counters(self) -> dict[str, int]:
        return {}


@dataclass
class SerialConfig:
    port: str
    baud: int = DEFAULT_BAUD


class SerialTransport(HandTransport):
    """RS485 through a USB adapter (or a pseudo-terminal)."""

    name = "rs485"

    def __init__(self, cfg: SerialConfig):
        self.cfg = cfg
        self.scanner = FrameScanner()
        self._port: serial.SerialBase | None = None
        self._fd: int | None = None           # the port's descriptor, None for URL handlers (loop://)
        self._poller = None                   # select.poll on it
        self.port_errors = 0

    def open(self) -> None:
        try:
            self._port = serial.serial_for_url(self.cfg.port, baudrate=self.cfg.baud, timeout=0, write_timeout=0.1,
                                               exclusive=True)
            self._fd = _fileno(self._port)
            if self._fd is not None:         # poll, not select(): select cannot take a descriptor above 1023
                self._poller = select.poll()
                self._poller.register(self._fd, select.POLLIN)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise DeviceError(f"cannot open hand port {self.cfg.port}: {exc}. Is the RS485 adapter plugged in, "
                              "the path right, and the port readable by this user (dialout group)?") from exc
        self.scanner = FrameScanner()

    def close(self) -> None:
        if self._port is not None:
            try:
                self._port.close()
            except (serial.SerialException, OSError):
                pass
            self._port = None
            self._fd = self._poller = None

    def _failed(self, exc: Exception) -> DeviceError:
        """A port error: counted, the port closed (reopened on the next cycle), the error to raise."""
        self.port_errors += 1
        self.close()
        return DeviceError(f"hand port {self.cfg.port} failed: {exc}")

    def _require(self) -> serial.SerialBase:
        if self._port is None:
            self.open()
        assert self._port is not None
        return self._port

    def send(self, frames: list[tuple[int, bytes]], flush: bool = True) -> None:
        port = self._require()
        try:
            if flush and port.in_waiting:
                self.scanner.feed(port.read(port.in_waiting))   # late replies from the last cycle: dropped
                self.scanner.buffer.clear()
            port.write(b"".join(frame(cid, data) for cid, data in frames))
        except (serial.SerialException, OSError) as exc:
            raise self._failed(exc) from exc

    def receive(self, timeout_s: float) -> list[tuple[int, bytes]]:
        port = self._require()
        if self._poller is None:
            return self._receive_polled(port, timeout_s)
        try:                                 # a real or pseudo terminal: wait on the descriptor itself
            if self._poller.poll(max(0.0, timeout_s) * 1000.0):
                chunk = os.read(self._fd, 4096)
                if not chunk:                # readable and empty: the device is gone
                    raise serial.SerialException("device disconnected (read returned nothing)")
                return self.scanner.feed(chunk)
            return []
        except (serial.SerialException, OSError) as exc:
            raise self._failed(exc) from exc

    def _receive_polled(self, port: serial.SerialBase, timeout_s: float) -> list[tuple[int, bytes]]:
        """receive() for ports without a descriptor (pyserial URL handlers such as loop://)."""
        deadline = time.perf_counter() + timeout_s
        out: list[tuple[int, bytes]] = []
        try:
            while True:
                waiting = port.in_waiting
                if waiting:
                    out += self.scanner.feed(port.read(waiting))
                    return out
                remaining = deadline - time.perf_counter()
                if remaining <= 0:
                    return out
                port.timeout = min(remaining, 0.002)
                first = port.read(1)
                port.timeout = 0
                if first:
                    out += self.scanner.feed(first)
                    return out
        except (serial.SerialException, OSError) as exc:
            raise self._failed(exc) from exc

    def counters(self) -> dict[str, int]:
        return {"skipped_bytes": self.scanner.skipped, "bad_checksums": self.scanner.bad_checksums,
                "port_errors": self.port_errors}


def _fileno(port: serial.SerialBase) -> int | None:
    """The port's file descriptor, or None where pyserial has none (URL handlers)."""
    try:
        return port.fileno()
    except (AttributeError, OSError, serial.SerialException, NotImplementedError):
        return None


@dataclass(frozen=True)
class CanPort:
    """A `--port can:INTERFACE:CHANNEL` value, e.g. can:socketcan:can0 or can:virtual:bench."""

    interface: str
    channel: str

    @classmethod
    def parse(cls, text: str) -> CanPort:
        """Parse `can:INTERFACE:CHANNEL`; ConfigError naming the expected form otherwise."""
        prefix, _, rest = text.partition(":")
        interface, _, channel = rest.partition(":")
        if prefix != "can" or not interface or not channel:
            raise ConfigError(f"--port {text!r}: a CAN port is can:INTERFACE:CHANNEL, "
                              "e.g. can:socketcan:can0 or can:virtual:bench")
        return cls(interface, channel)


class CanTransport(HandTransport):
    """CAN (1 Mbit/s, 11-bit IDs) through python-can; `channel` like "can0" or a virtual channel.

    A bus error (`can.CanError`: bus-off, a full transmit queue, a closed
    interface) is a `DeviceError`, as a failed serial port is: the bus is
    shut down and reopened on the next cycle, and the bridge degrades instead
    of dying.  Error frames are counted, never decoded.
    """

    name = "can"
    SEND_TIMEOUT_S = 0.005          # a bus that cannot take a frame fails the cycle rather than blocking it

    def __init__(self, interface: str, channel: str, bitrate: int = 1_000_000):
        try:
            import can
        except ImportError as exc:
            raise DeviceError("CAN transport needs python-can: pip install 'cdf-teleop[can]'") from exc
        self._can = can
        self.interface, self.channel, self.bitrate = interface, channel, bitrate
        self._bus = None
        self.bus_errors = 0
        self.error_frames = 0

    def open(self) -> None:
        can = self._can
        try:
            self._bus = can.Bus(interface=self.interface, channel=self.channel, bitrate=self.bitrate)
        except (can.CanError, OSError, ValueError) as exc:
            raise DeviceError(f"cannot open CAN {self.interface}:{self.channel}: {exc}") from exc

    def close(self) -> None:
        if self._bus is not None:
            bus, self._bus = self._bus, None
            try:
                bus.shutdown()
            except (self._can.CanError, OSError) as exc:
                log.debug("CAN shutdown: %s", exc)

    def _require(self):
        if self._bus is None:
            self.open()
        return self._bus

    def _failed(self, exc: Exception) -> DeviceError:
        self.bus_errors += 1
        self.close()
        return DeviceError(f"CAN {self.interface}:{self.channel} failed: {exc}")

    def send(self, frames: list[tuple[int, bytes]], flush: bool = True) -> None:
        can = self._can
        bus = self._require()
        try:
            for cid, data in frames:
                bus.send(can.Message(arbitration_id=cid, data=data, is_extended_id=False),
                         timeout=self.SEND_TIMEOUT_S)
        except (can.CanError, OSError) as exc:
            raise self._failed(exc) from exc

    def receive(self, timeout_s: float) -> list[tuple[int, bytes]]:
        can = self._can
        bus = self._require()
        out = []
        try:
            msg = bus.recv(timeout=timeout_s)
            while msg is not None:
                if msg.is_error_frame:
                    self.error_frames += 1
                elif len(msg.data) == 8 and not msg.is_extended_id:
                    out.append((msg.arbitration_id, bytes(msg.data)))
                msg = bus.recv(timeout=0)
        except (can.CanError, OSError) as exc:
            raise self._failed(exc) from exc
        return out

    def counters(self) -> dict[str, int]:
        return {"can_errors": self.bus_errors, "error_frames": self.error_frames}
