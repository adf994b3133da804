"""Glove test helpers: an emulated board process on a pseudo-terminal, a raw-bytes client."""

from __future__ import annotations

import time

import pytest
import serial

from ..conftest import wait_for_line


def start_glove_emulator(procs, tmp_path, *extra: str, name: str = "glove"):
    link = str(tmp_path / name)
    proc = procs.cdf("emulate", "glove", "--link", link, *extra)
    wait_for_line(proc, "ready")
    return proc, link


class RawClient:
    """A hand-written raw-bytes client: write a frame, collect whatever comes back."""

    def __init__(self, link: str):
        self.port = serial.Serial(link, 500000, timeout=0.05)

    def ask(self, frame: bytes, expect: int | None = None, wait_s: float = 0.05) -> bytes:
        self.port.reset_input_buffer()
        self.port.write(frame)
        if expect is not None:
            return self.port.read(expect)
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
