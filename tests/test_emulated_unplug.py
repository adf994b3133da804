"""`PtyDevice.unplug`: the port goes away at once, comes back after `reconnect_after_s`, and a second
unplug asked while it is away does nothing (it must not unplug the replugged port again)."""

from __future__ import annotations

import threading
from pathlib import Path

import serial

from cdf_fabric.emulation.pty import LinkConfig, PtyDevice

from .helpers.wait import wait_until


def _exchange(link: Path, request: bytes) -> bytes:
    """Open the port as a client would (at the device's baud), send `request`, return what comes back."""
    with serial.Serial(str(link), LinkConfig.baud, timeout=5) as port:
        port.write(request)
        return port.read(len(request))


def test_unplug_now_replug_later_and_an_unplug_asked_while_away_is_ignored(tmp_path):
    link = tmp_path / "dev"
    dev = PtyDevice(LinkConfig(link=str(link), reconnect_after_s=0.5), lambda frame, now: frame, len)
    dev.open()
    server = threading.Thread(target=dev.serve, daemon=True)
    server.start()
    try:
        assert _exchange(link, b"ping") == b"ping"
        dev.unplug()
        wait_until(lambda: not link.exists() and dev.counters.disconnects == 1, 5, "the port gone at once")
        dev.unplug()                              # asked while unplugged
        wait_until(link.exists, 5, "the port back after reconnect_after_s")
        # served after the replug, so the unplug asked while away did not take the port again
        assert _exchange(link, b"pong") == b"pong"
        assert dev.counters.disconnects == 1 and link.exists()
    finally:
        dev.stop.set()
        server.join(5)
    assert not server.is_alive()
