"""The monitor's rerun batching tick: --flush-s > RERUN_FLUSH_TICK_SECS > the web default (files keep rerun's)."""

from __future__ import annotations

import os

import pytest

from rig_monitor import node
from rig_monitor.node import FLUSH_TICK_ENV, MonitorConfig, set_flush_tick
from rig_monitor.web import WEB_FLUSH_TICK_S


def test_web_mode_batches_at_its_own_tick_unless_told_otherwise():
    env: dict[str, str] = {}
    assert set_flush_tick(MonitorConfig(mode="web"), env) == str(WEB_FLUSH_TICK_S)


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


@pytest.mark.parametrize("cfg, expected", [(MonitorConfig(mode="web"), str(WEB_FLUSH_TICK_S)),
                                           (MonitorConfig(mode="web", flush_tick_s=0.7), "0.7"),
                                           (MonitorConfig(mode="save", save_path="x.rrd"), None)])
def test_the_tick_is_set_before_rerun_makes_its_recording_stream(monkeypatch, cfg, expected):
    # rerun reads the variable when rr.init creates the recording stream: set afterwards, it does nothing
    monkeypatch.delenv(FLUSH_TICK_ENV, raising=False)
    seen: list[str | None] = []
    monkeypatch.setattr(node.rr, "init", lambda *a, **k: seen.append(os.environ.get(FLUSH_TICK_ENV)))
    for sink in ("save", "spawn", "serve_grpc", "serve_web_viewer"):
        monkeypatch.setattr(node.rr, sink, lambda *a, **k: None)
    node._open_sink(cfg)
    assert seen == [expected]
