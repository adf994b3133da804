"""The monitor's rerun batching tick: --flush-s > RERUN_FLUSH_TICK_SECS > the web default (files keep rerun's)."""

from __future__ import annotations

from rig_monitor.node import FLUSH_TICK_ENV, WEB_FLUSH_TICK_S, MonitorConfig, set_flush_tick


def test_web_mode_batches_at_its_own_tick_unless_told_otherwise():
    env: dict[str, str] = {}
    assert set_flush_tick(MonitorConfig(mode="web"), env) == str(WEB_FLUSH_TICK_S)
    assert WEB_FLUSH_TICK_S >= 1.0      # the per-chunk cost of a software-rendered viewer (docs/monitor-record.md)


def test_the_environment_wins_over_the_web_default_and_the_flag_over_both():
    env = {FLUSH_TICK_ENV: "0.3"}
    assert set_flush_tick(MonitorConfig(mode="web"), env) == "0.3"
    assert set_flush_tick(MonitorConfig(mode="web", flush_tick_s=2.0), env) == "2.0"
    assert env[FLUSH_TICK_ENV] == "2.0"


def test_a_file_or_local_viewer_keeps_rerun_default():
    env: dict[str, str] = {}
    assert set_flush_tick(MonitorConfig(mode="save"), env) is None
    assert set_flush_tick(MonitorConfig(mode="spawn"), env) is None
    assert env == {}
