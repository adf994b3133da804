"""The monitor's default rerun blueprint: one plot per quantity and unit, both hands at once.

Entity paths come from `rerun_log.py` (the module docstring lists them).  The
first tab ("hands") shows the left and right hand side by side, each column a
3D view over its plots, with the alerts log (releases, faults, unhealthy nodes)
across the bottom so a RELEASE is never buried under routine status lines.  Other
modules add views by passing them as `extra_tabs` (e.g. camera image views).
"""

from __future__ import annotations

from collections.abc import Sequence

import rerun.blueprint as rrb

from .images import camera_views
from .rerun_log import TIMELINE

PLOT_WINDOW_S = 10.0     # plots show the last 10 s: cheap to draw in a software-rendered browser

# (entity under <side>/, plot title): one quantity, one unit per plot. The "hands" tab shows
# the first table; the second is one tab further (a hidden tab costs the viewer nothing).
SIDE_PLOTS = (
    ("glove/joints_rad", "glove joints (rad)"),
    ("hand/position_rad", "hand joints: command vs measured (rad)"),
    ("hand/force_N", "fingertip force (N), Table I thresholds"),
    ("haptics/level", "haptic level (Table I, 0-3)"),
)
SIDE_DETAIL_PLOTS = (
    ("hand/current_A", "motor current (A)"),
    ("haptics/ff_mode", "servo mode (0 off, 1 follow, 2 lock)"),
    ("haptics/tension_N", "extra cable tension (N)"),
    ("tracker/valid", "tracker valid (0/1)"),
)
ARM_PLOTS = (
    ("arm/joints_rad", "arm joints: command vs measured (rad)"),
    ("arm/clutch_engaged", "clutch engaged (0/1)"),
)


def _window():
    return rrb.VisibleTimeRange(TIMELINE, start=rrb.TimeRangeBoundary.cursor_relative(seconds=-PLOT_WINDOW_S),
                                end=rrb.TimeRangeBoundary.cursor_relative())


def plot(origin: str, name: str) -> rrb.TimeSeriesView:
    """A time-series view of one quantity over the last PLOT_WINDOW_S seconds."""
    # no legend: it would cover most of a small plot (series names show on hover)
    return rrb.TimeSeriesView(origin=origin, name=name, time_ranges=_window(), plot_legend=rrb.PlotLegend(visible=False))


def _plots(side: str, table) -> list[rrb.TimeSeriesView]:
    return [plot(f"{side}/{entity}", f"{side} {title}") for entity, title in table]


def side_column(side: str) -> rrb.Vertical:
    """One hand: its 3D view (operator skeleton, commanded robot hand, wrist) over its main plots."""
    return rrb.Vertical(rrb.Spatial3DView(origin=f"world/{side}", name=f"{side} hand (3D)"),
                        rrb.Grid(*_plots(side, SIDE_PLOTS), grid_columns=2), row_shares=[1, 1], name=side)


def blueprint(extra_tabs: Sequence[rrb.Container | rrb.View] = (), sim: bool = False) -> rrb.Blueprint:
    """Default layout: "hands" (both sides + alerts), "currents, servos, tracking", "arms", "cameras",
    "fabric" (rates, latency, health changes), then `extra_tabs`.  `sim`: the simulated workcell's 3D view
    stands between the two hands (the monitor sends this layout when a world first shows up)."""
    columns = [side_column("left"), side_column("right")]
    if sim:
        columns.insert(1, rrb.Spatial3DView(origin="world/sim", name="simulated workcell (3D)"))
    hands = rrb.Vertical(
        rrb.Horizontal(*columns),
        rrb.TextLogView(origin="log/alerts", name="ALERTS: releases, faults, unhealthy nodes"),
        row_shares=[5, 1], name="hands")
    detail = rrb.Horizontal(*[rrb.Grid(*_plots(side, SIDE_DETAIL_PLOTS), grid_columns=1, name=side)
                              for side in ("left", "right")], name="currents, servos, tracking")
    fabric = rrb.Vertical(
        rrb.Horizontal(plot("stats/rate_hz", "stream rate (Hz)"), plot("stats/latency_ms", "end-to-end latency (ms)")),
        rrb.Horizontal(plot("stats/monitor_dropped", "dropped by the monitor (count)"),
                       rrb.TextLogView(origin="log/status", name="node health changes")),
        name="fabric")
    arms = rrb.Horizontal(*[rrb.Vertical(rrb.Spatial3DView(origin=f"world/{side}", name=f"{side} wrist and arm end effector"),
                                         *_plots(side, ARM_PLOTS), name=side) for side in ("left", "right")], name="arms")
    cameras = rrb.Horizontal(*camera_views("left"), camera_views("right")[0], name="cameras")  # left wrist, head, right wrist
    return rrb.Blueprint(rrb.Tabs(hands, detail, arms, cameras, fabric, *extra_tabs), collapse_panels=True)
