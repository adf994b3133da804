"""A missed reply keeps a motor's last reading for a bounded time, then reports it unknown (0)."""

from __future__ import annotations

from types import SimpleNamespace

from hand_bridges.readings import MotorReadings


def reply(current: int, velocity: int = 0, pressure: int = 0) -> SimpleNamespace:
    return SimpleNamespace(current=current, velocity=velocity, pressure=pressure)


def test_a_missed_reply_holds_the_last_reading_then_reports_zero():
    readings = MotorReadings(2, hold_s=0.1)
    current, velocity, pressure = readings.absorb([reply(250, 3, 7), reply(5)], 0.001, 10.0, now=1.0)
    assert list(current) == [0.25, 0.005] and list(velocity) == [30.0, 0.0] and pressure == [7, 0]
    current, velocity, pressure = readings.absorb([None, reply(6)], 0.001, 10.0, now=1.05)
    assert list(current) == [0.25, 0.006] and pressure == [7, 0]
    assert list(velocity) == [0.0, 0.0], "a held motor's position is frozen: its velocity is not held"
    assert readings.held == 1
    current, velocity, pressure = readings.absorb([None, reply(6)], 0.001, 10.0, now=1.11)
    assert list(current) == [0.0, 0.006] and list(velocity) == [0.0, 0.0] and pressure == [0, 0]
    assert readings.held == 1, "a reading older than hold_s is not held"
    current, _, _ = readings.absorb([reply(100), None], 0.001, 10.0, now=1.2)
    assert list(current) == [0.1, 0.006]


def test_a_motor_that_never_replied_reports_zero():
    readings = MotorReadings(1, hold_s=0.1)
    current, velocity, pressure = readings.absorb([None], 0.001, 10.0, now=0.0)
    assert list(current) == [0.0] and list(velocity) == [0.0] and pressure == [0] and readings.held == 0
