"""The PTY emulator models the line: its reply is due a line time after the request arrived.

Its own Python work (parsing, the device model) and wake-up delay must come
out of that time, not add to it; otherwise a loaded machine makes the
emulated device late and the bridge counts reply timeouts on a fault-free
line.  A logic test with an injected clock: no PTY, no timing.
"""

from __future__ import annotations

import pytest

from cdf_fabric.emulation.pty import LinkConfig, PtyDevice


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def device(clock: FakeClock, work_s: float, sleeps: list[float]) -> PtyDevice:
    def respond(frame: bytes, now: float) -> bytes:
        clock.t += work_s                  # the device model's Python time
        return b"r" * 13

    dev = PtyDevice(LinkConfig(link="/nonexistent", baud=460_800, processing_s=0.0), respond, lambda b: 13)
    dev._clock = clock
    dev._sleep = sleeps.append
    dev._master = -1                      # the write fails quietly (logged), the sleep is what is checked
    return dev


@pytest.mark.parametrize("work_s", [0.0, 0.001, 0.002])
def test_reply_due_a_line_time_after_the_request_arrived(work_s: float) -> None:
    clock, sleeps = FakeClock(), []
    dev = device(clock, work_s, sleeps)
    rx_at = clock.t
    dev._answer([b"q" * 13] * 6, rx_at)
    line = 12 * 13 * 10.0 / 460_800          # six requests and six replies
    assert sleeps == [pytest.approx(rx_at + line - clock.t)]
    assert clock.t + sleeps[0] == pytest.approx(rx_at + line)


def test_work_longer_than_the_line_time_replies_at_once() -> None:
    clock, sleeps = FakeClock(), []
    dev = device(clock, 0.002, sleeps)
    dev._answer([b"q" * 13] * 6, clock.t)      # 12 ms of work against 3.4 ms of line
    assert sleeps[0] <= 0


def test_device_reports_its_own_service_time_and_late_replies() -> None:
    """The emulator shows how long its own work takes per request, and counts replies its work made late."""
    from cdf_fabric.emulation.pty import service_summary

    clock, sleeps = FakeClock(), []
    dev = device(clock, 0.0001, sleeps)
    dev._answer([b"q" * 13] * 6, clock.t)       # 0.6 ms of work within 3.4 ms of line: on time
    assert dev.counters.late == 0
    assert service_summary(dev)["service_p50_us"] == pytest.approx(100.0)
    slow = device(clock, 0.002, sleeps)
    slow._answer([b"q" * 13] * 6, clock.t)      # 12 ms of work against 3.4 ms of line: late
    assert slow.counters.late == 1
    summary = service_summary(slow)
    assert summary["service_p50_us"] == pytest.approx(2000.0)
    assert summary["late"] == 1


def test_waking_ahead_of_the_sleep_overshoot_never_makes_replies_early_in_the_median() -> None:
    """Sleeps that overshoot (skewed, as the OS's do) are woken ahead of by their usual minimum, not their mean:
    the replies end up on time or slightly late in the median, never systematically early."""
    import numpy as np

    from cdf_fabric.emulation.pty import service_summary

    rng = np.random.default_rng(1)
    clock = FakeClock()

    def oversleep(seconds: float) -> None:
        if seconds > 0:
            clock.t += seconds + 60e-6 + rng.exponential(80e-6)     # at least 60 us late, a long tail

    dev = PtyDevice(LinkConfig(link="/nonexistent", baud=460_800, processing_s=0.0), lambda f, now: b"r" * 13,
                    lambda b: 13)
    dev._clock, dev._sleep, dev._master = clock, oversleep, -1
    for _ in range(400):
        dev._answer([b"q" * 13] * 6, clock.t)
        clock.t += 0.001
    assert 40e-6 < dev._wake_lead_s < 100e-6, "the lead is the overshoot that nearly always happens"
    summary = service_summary(dev)
    assert summary["reply_error_p50_us"] >= 0, summary
    assert summary["reply_error_p50_us"] < 100, "and the median reply is much nearer its time than without it"
