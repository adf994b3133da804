"""The monitor's last line says where its stop's time went; the clock starts at the first stop signal."""

from __future__ import annotations

import re
import time

from rig_monitor.node import StopTimeline


def _phases(text: str) -> dict[str, float]:
    return {name: float(value) for name, value in re.findall(r"(\w+) (-?[\d.]+) s", text.split("(", 1)[1])}


def test_a_second_signal_does_not_restart_the_clock():
    timeline = StopTimeline()
    timeline.begin()                   # Ctrl-C ...
    time.sleep(0.05)                   # the stop's own work (a duration being measured, not a synchronisation)
    timeline.begin()                   # ... then the supervisor's SIGTERM
    timeline.mark("logging")
    timeline.mark("fabric")
    text = str(timeline)
    total = float(re.search(r"stop took ([\d.]+) s", text).group(1))
    assert total >= 0.05 and all(v >= 0 for v in _phases(text).values()), text


def test_without_a_signal_the_clock_starts_when_the_loop_ends():
    timeline = StopTimeline()
    timeline.begin()                   # the end of --duration
    time.sleep(0.05)                   # the final drain of a --save monitor
    timeline.mark("logging")
    assert _phases(str(timeline))["logging"] >= 0.05, str(timeline)
    assert str(StopTimeline()) == "stop took 0.0 s"
