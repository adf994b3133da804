"""Glove-driven hand cycles: a sample that arrives mid-cycle reaches the frames not yet written.

Logic tests over real bytes: the driver talks RS485 frames through a real
PTY to the hand emulator (its own thread, the protocol byte for byte); no
timed assertions, every wait has a deadline.
"""

from __future__ import annotations

import os
import threading
import time

import numpy as np
import pytest

from cdf_fabric.emulation.pty import LinkConfig, PtyDevice
from hand_bridges.driver import DriverConfig, HandDriver
from hand_bridges.emulator.hand import EmulatedHand, HandEmulatorConfig, frame_length
from hand_bridges.node import GloveSamples
from hand_bridges.transport import SerialConfig, SerialTransport


@pytest.fixture
def emulated_line(tmp_path):
    hand = EmulatedHand(HandEmulatorConfig(hand="ry-h2", motors=6))
    lock = threading.Lock()

    def respond(frame: bytes, now: float):
        with lock:
            return hand.handle(frame, now)

    dev = PtyDevice(LinkConfig(link=os.path.join(tmp_path, "hand"), baud=460_800, gap_s=0.0005), respond,
                    frame_length)
    dev.open()
    thread = threading.Thread(target=dev.serve, daemon=True)
    thread.start()
    transport = SerialTransport(SerialConfig(dev.cfg.link))
    transport.open()
    yield hand, transport
    transport.close()
    dev.stop.set()
    thread.join(timeout=5)


def _targets(hand: EmulatedHand) -> list[float]:
    return [hand.motors[m].target for m in range(1, 7)]


def test_refresh_updates_only_the_frames_not_yet_written(emulated_line):
    hand, transport = emulated_line
    driver = HandDriver(tuple(range(1, 7)), transport, DriverConfig(groups=2, reply_timeout_s=0.5))
    old, new = np.full(6, 1000), np.full(6, 2000)
    calls = []

    def refresh():
        calls.append(_targets(hand))          # the first group is answered before the second is written
        return new

    replies = driver.cycle(old, 3000, np.full(6, 1000), np.ones(6, dtype=bool), refresh=refresh)
    assert all(r is not None for r in replies)
    assert calls == [[1000.0] * 3 + [0.0] * 3]
    assert _targets(hand) == [1000.0] * 3 + [2000.0] * 3
    assert driver.sent_positions.tolist() == [1000] * 3 + [2000] * 3
    assert driver.counters["reply_timeouts"] == 0


def test_no_newer_sample_keeps_the_cycle_targets(emulated_line):
    hand, transport = emulated_line
    driver = HandDriver(tuple(range(1, 7)), transport, DriverConfig(groups=3, reply_timeout_s=0.5))
    replies = driver.cycle(np.arange(6) * 100 + 500, 3000, np.full(6, 1000), np.ones(6, dtype=bool),
                           refresh=lambda: None)
    assert all(r is not None for r in replies)
    assert _targets(hand) == [500.0, 600.0, 700.0, 800.0, 900.0, 1000.0]


def test_undriven_motor_stays_read_only_after_a_refresh(emulated_line):
    hand, transport = emulated_line
    driver = HandDriver(tuple(range(1, 7)), transport, DriverConfig(groups=2, reply_timeout_s=0.5))
    drive = np.array([True, True, True, True, False, True])      # motor 5 faulted: read, never driven
    driver.cycle(np.full(6, 1000), 3000, np.full(6, 1000), drive, refresh=lambda: np.full(6, 3000))
    assert _targets(hand) == [1000.0] * 3 + [3000.0, 0.0, 3000.0]
    assert hand.motors[5].controls == 0


def test_a_new_sample_wakes_the_loop_at_once_and_only_once():
    samples = GloveSamples()
    woke = []
    waiter = threading.Thread(target=lambda: woke.append(samples.wait_new(30.0)))
    waiter.start()
    deadline = time.monotonic() + 10
    while not waiter.is_alive() and time.monotonic() < deadline:
        pass
    samples(object(), "glove/left/joints", 0)     # what the subscription calls with a validated message
    waiter.join(timeout=10)
    assert woke == [True]
    assert samples.get() is not None
    assert samples.wait_new(0.0) is False          # consumed: no second wake for the same sample


def test_on_sent_sees_every_frame_of_the_cycle_once(emulated_line):
    """The command is published from on_sent: once per cycle, with the refreshed words of the later group."""
    hand, transport = emulated_line
    driver = HandDriver(tuple(range(1, 7)), transport, DriverConfig(groups=2, reply_timeout_s=0.5))
    seen = []
    replies = driver.cycle(np.full(6, 1000), 3000, np.full(6, 1000), np.ones(6, dtype=bool),
                           refresh=lambda: np.full(6, 2000), on_sent=lambda: seen.append(driver.sent_positions.tolist()))
    assert all(r is not None for r in replies)
    assert seen == [[1000] * 3 + [2000] * 3]
