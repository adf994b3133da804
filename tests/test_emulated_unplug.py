"""`PtyDevice.unplug`: the port goes away at once, comes back after `reconnect_after_s`, and a second
unplug asked while it is away does nothing (it must not unplug the replugged port again)."""

from __future__ import annotations

import os
import select
import termios
import threading
import tty
from pathlib import Path

from cdf_fabric.emulation.pty import LinkConfig, PtyDevice

from .helpers.wait import wait_until


def _exchange(link: Path, request: bytes, timeout_s: float = 5.0) -> bytes:
    """Open the port as a client would, send `request`, return what comes back within timeout_s."""
    fd = os.open(os.path.realpath(link), os.O_RDWR | os.O_NOCTTY)
    try:
        tty.setraw(fd)
        attrs = termios.tcgetattr(fd)
        attrs[4] = attrs[5] = termios.B500000            # the device's rate (LinkConfig's default baud)
        termios.tcsetattr(fd, termios.TCSANOW, attrs)
        os.write(fd, request)
        got = b""
        while len(got) < len(request):
            ready, _, _ = select.select([fd], [], [], timeout_s)
            if not ready:
                break
            got += os.read(fd, 64)
        return got
    finally:
        os.close(fd)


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
