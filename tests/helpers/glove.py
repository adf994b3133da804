"""Glove test helpers: an emulated board on a pseudo-terminal, the bridge, haptics commands, a raw-bytes client."""

from __future__ import annotations

import threading
import time

import pytest
import serial

from cdf_fabric.messages import HapticsCommand
from cdf_fabric.pubsub import Publisher
from cdf_fabric.streams import HAPTICS_COMMAND

from ..conftest import wait_for_line


def start_glove_emulator(procs, tmp_path, *extra: str, name: str = "glove"):
    link = str(tmp_path / name)
    proc = procs.cdf("emulate", "glove", "--link", link, *extra)
    wait_for_line(proc, "ready")
    return proc, link


def start_bridge(procs, router, link, *extra):
    """A left glove bridge on `link`, once it says it is running."""
    bridge = procs.cdf("glove", "--side", "left", "--port", link, "--connect", router, *extra)
    wait_for_line(bridge, "running")
    return bridge


def index_command(ff_mode: list[int], lra_index_on: bool, tension: float = 0.0) -> HapticsCommand:
    """A haptics command with the index at level 1 (its LRA on if asked, `tension` N on its cable)."""
    lra_mode = [0xFF] * 6
    lra_gain = [0xFF] * 6
    if lra_index_on:
        lra_mode[1], lra_gain[1] = 0x01, 0x36
    return HapticsCommand(level=[0, 1, 0, 0, 0], lra_mode=lra_mode, lra_gain=lra_gain, ff_mode=ff_mode,
                          ff_tension=[0.0, tension, 0.0, 0.0, 0.0], force=[0.0, 0.3, 0.0, 0.0, 0.0],
                          released=False, reason="")


def command(ff_mode, tension=(0.0,) * 5, lra=((0xFF, 0xFF),) * 6) -> HapticsCommand:
    """A haptics command with the given per-finger modes, tensions and LRA (mode, gain) pairs."""
    return HapticsCommand(level=[0] * 5, lra_mode=[m for m, _ in lra], lra_gain=[g for _, g in lra],
                          ff_mode=list(ff_mode), ff_tension=list(tension), force=[0.0] * 5, released=False,
                          reason="")


class Keepalive:
    """Publishes one haptics command at 50 Hz from a thread (what `cdf haptics` does)."""

    def __init__(self, session, cmd: HapticsCommand):
        self.pub = Publisher(session, HAPTICS_COMMAND, "haptics/left/command")
        self.cmd = cmd
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self.stop.wait(0.02):
            self.pub.put(self.cmd)

    def close(self) -> None:
        self.stop.set()
        self.thread.join()
        self.pub.close()


REPLY_TIMEOUT_S = 2.0


class RawClient:
    """A hand-written raw-bytes client: write a frame, collect whatever comes back."""

    def __init__(self, link: str):
        self.port = serial.Serial(link, 500000, timeout=0.05)

    def ask(self, frame: bytes, expect: int | None = None, wait_s: float = 0.05) -> bytes:
        self.port.reset_input_buffer()
        self.port.write(frame)
        if expect is not None:
            # read(n) returns as soon as n bytes are in: a long timeout costs a passing test nothing, and a
            # loaded machine's 50 ms stall of the emulator is not a short reply
            self.port.timeout = REPLY_TIMEOUT_S
            try:
                return self.port.read(expect)
            finally:
                self.port.timeout = 0.05
        deadline = time.monotonic() + wait_s
        out = b""
        while time.monotonic() < deadline:
            out += self.port.read(256)
        return out

    def close(self) -> None:
        self.port.close()


@pytest.fixture
def flat_board(procs, tmp_path):
    proc, link = start_glove_emulator(procs, tmp_path, "--pose", "flat", "--noise", "0", "--drift", "0")
    client = RawClient(link)
    yield proc, link, client
    client.close()
