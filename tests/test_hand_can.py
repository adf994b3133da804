"""The Ruiyan driver over CAN, on python-can's virtual bus, against the emulated motors."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

can = pytest.importorskip("can")

from hand_bridges.driver import DriverConfig, HandDriver  # noqa: E402
from hand_bridges.emulator.hand import EmulatedHand, HandEmulatorConfig  # noqa: E402
from hand_bridges.ruiyan import parse_frame  # noqa: E402
from hand_bridges.transport import CanTransport  # noqa: E402


def test_driver_over_virtual_can():
    channel = f"cdf-test-{time.monotonic_ns()}"
    hand = EmulatedHand(HandEmulatorConfig(hand="ry-h2", motors=6, objects={"index": 0.5}))
    responder = can.Bus(interface="virtual", channel=channel)
    stop = threading.Event()
    t0 = time.monotonic()

    def serve():
        while not stop.is_set():
            msg = responder.recv(timeout=0.05)
            if msg is None:
                continue
            reply = hand.handle(bytes([0xA5, msg.arbitration_id & 0xFF, msg.arbitration_id >> 8, 8])
                                + bytes(msg.data) + bytes([(0xA5 + (msg.arbitration_id & 0xFF)
                                                            + (msg.arbitration_id >> 8) + 8 + sum(msg.data)) & 0xFF]),
                                time.monotonic() - t0)
            if reply is not None:
                cid, data = parse_frame(reply)
                responder.send(can.Message(arbitration_id=cid, data=data, is_extended_id=False))

    thread = threading.Thread(target=serve)
    thread.start()
    transport = CanTransport("virtual", channel)
    transport.open()
    try:
        # the responder is a thread of this process: a 6 ms scheduling gap is not a lost reply
        driver = HandDriver(tuple(range(1, 7)), transport, DriverConfig(reply_timeout_s=0.1))
        target = np.array([0, 0, 4095, 2000, 0, 0])
        for _ in range(80):
            replies = driver.cycle(target, 3000, np.full(6, 1000), np.ones(6, dtype=bool))
            time.sleep(0.01)
        assert all(r is not None for r in replies)
        assert replies[2].position == round(0.5 * 4095)         # blocked by the object
        assert replies[2].current > 150 and replies[3].current < 10
        assert abs(replies[3].position - 2000) <= 1
    finally:
        stop.set()
        thread.join()
        transport.close()
        responder.shutdown()
