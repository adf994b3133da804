"""Force estimation, Table I policy with hysteresis, and every safety release rule (pure logic)."""

from __future__ import annotations

import numpy as np
import pytest

from haptics.force import ForceConfig, ForceEstimator
from haptics.policy import FF_FOLLOW, FF_LOCK, LevelTracker, PolicyConfig, command_for, released_command
from haptics.safety import SafetyConfig, SafetyMonitor


def test_65_ma_is_one_newton_on_the_distal_motor():
    est = ForceEstimator(ForceConfig(tau_s=0.0))
    current = [0.0] * 15
    current[5] = 0.065                      # RY-H1 index distal motor
    assert est.update("ry-h1", current, 0.0)[1] == pytest.approx(1.0)
    h2 = [0.0, 0.0, 0.0, 0.13, 0.0, 0.0]   # RY-H2 middle motor
    assert ForceEstimator(ForceConfig(tau_s=0.0)).update("ry-h2", h2, 0.0)[2] == pytest.approx(2.0)
    assert est.update("shadow-sim", [0.0] * 24, 0.0) is None


def test_per_motor_calibration_override_and_filter():
    cfg = ForceConfig(per_motor_amps_per_newton={"ry-h2": {2: 0.130}}, tau_s=0.008)
    est = ForceEstimator(cfg)
    est.update("ry-h2", [0.0] * 6, 0.0)
    f = est.update("ry-h2", [0, 0, 0.13, 0, 0, 0], 0.008)   # one time constant later: 63 %
    assert f[1] == pytest.approx(0.632, abs=0.01)


@pytest.mark.parametrize("force, level", [(0.0, 0), (0.099, 0), (0.1, 1), (0.3, 1), (0.499, 1), (0.5, 2),
                                          (0.99, 2), (1.0, 3), (5.0, 3)])
def test_table_one_levels(force, level):
    tracker = LevelTracker()
    assert tracker.update(np.full(5, force))[0] == level


def test_hysteresis_at_every_threshold():
    for threshold, level in ((0.1, 1), (0.5, 2), (1.0, 3)):
        tracker = LevelTracker(PolicyConfig(hysteresis=0.15))
        tracker.update(np.full(5, threshold))
        assert tracker.level[0] == level
        for f in (threshold * 0.99, threshold * 0.9, threshold * 0.86):   # hovering just below: stays
            assert tracker.update(np.full(5, f))[0] == level
        assert tracker.update(np.full(5, threshold * 0.84))[0] == level - 1   # clearly below: leaves
        assert tracker.update(np.full(5, threshold * 0.95))[0] == level - 1   # below threshold: not re-entered
        assert tracker.update(np.full(5, threshold))[0] == level


def test_commands_per_level():
    cfg = PolicyConfig()
    cmd = command_for(np.array([0, 1, 2, 3, 0]), np.array([0.0, 0.2, 0.7, 1.8, 0.0]), cfg)
    assert (cmd.lra_mode[1], cmd.lra_gain[1]) == cfg.waveform1
    assert (cmd.lra_mode[2], cmd.lra_gain[2]) == cfg.waveform2
    assert cmd.lra_mode[0] == 0xFF and cmd.lra_mode[3] == 0xFF and cmd.lra_mode[5] == 0xFF   # none / force / palm
    assert cmd.ff_mode == [FF_FOLLOW, FF_FOLLOW, FF_FOLLOW, FF_LOCK, FF_FOLLOW]
    assert cmd.ff_tension[3] == pytest.approx(0.8)
    capped = command_for(np.array([3] * 5), np.full(5, 9.0), cfg)
    assert capped.ff_tension == [cfg.tension_cap_n] * 5
    cmd.encode()   # valid on the wire
    rel = released_command("manual", np.zeros(5))
    assert rel.released and rel.ff_mode == [0] * 5 and rel.lra_mode == [0xFF] * 6
    rel.encode()


def test_release_force_cap_latches_until_quiet():
    s = SafetyMonitor(SafetyConfig(force_cap_n=5.0, rearm_s=0.5))
    s.on_force(np.zeros(5), 0.0)
    assert s.on_force(np.array([0, 4.9, 0, 0, 0]), 1.0) == "" and not s.released
    assert s.on_force(np.array([0, 5.1, 0, 0, 0]), 1.1) == "force_cap" and s.reason == "force_cap"
    s.on_force(np.zeros(5), 1.2)
    assert s.released, "still latched"
    s.on_force(np.zeros(5), 1.8)
    assert not s.released, "re-armed after 0.5 s quiet"


def test_release_force_rate():
    s = SafetyMonitor(SafetyConfig(max_rate_n_per_s=200.0))
    s.on_force(np.zeros(5), 0.0)
    assert not s.on_force(np.array([0, 1.0, 0, 0, 0]), 0.01)            # 100 N/s: plausible
    assert s.on_force(np.array([0, 4.0, 0, 0, 0]), 0.02) and s.reason == "force_rate"   # 300 N/s


def test_release_stale_hand_clears_with_fresh_data():
    s = SafetyMonitor(SafetyConfig(stale_s=0.1))
    assert s.on_stale(None) and s.reason == "stale_hand"
    assert not s.on_stale(0.5)                   # already released: no second event
    s.on_force(np.zeros(5), 1.0)
    assert not s.released
    assert not s.on_stale(0.05)
    assert s.on_stale(0.15)


def test_release_glove_degraded_and_manual():
    s = SafetyMonitor()
    assert s.on_glove_health("degraded") and s.reason == "glove_degraded"
    s.on_glove_health("ok")
    assert not s.released
    assert s.manual()
    s.on_glove_health("ok")
    s.on_force(np.zeros(5), 10.0)
    assert s.reason == "manual", "manual release holds until resume"
    assert s.on_stale(None) == "stale_hand" and s.reason == "manual", "other causes do not override manual"
    s.resume()
    assert s.reason == "stale_hand", "resume lifts the manual release only"
    s.on_force(np.zeros(5), 10.1)
    assert not s.released


def test_stale_hand_never_replaces_a_latched_force_cap():
    s = SafetyMonitor(SafetyConfig(force_cap_n=5.0, stale_s=0.1, rearm_s=0.5))
    s.on_force(np.zeros(5), 0.0)
    assert s.on_force(np.array([0, 6.0, 0, 0, 0]), 1.0) == "force_cap"
    s.on_force(np.zeros(5), 1.01)                      # quiet starts here...
    assert s.on_stale(0.3) == "stale_hand"             # ...then the hand data stops
    assert s.reason == "force_cap", "the latched release stays the reason"
    s.on_force(np.zeros(5), 1.6)                       # fresh again, 0.59 s after the quiet began
    assert s.released and s.reason == "force_cap", "fresh data must not lift a force-cap latch"
    s.on_force(np.zeros(5), 2.0)
    assert s.released, "the quiet period restarts after a gap"
    s.on_force(np.zeros(5), 2.11)
    assert not s.released, "re-armed after 0.5 s of fresh quiet data"


def test_force_cap_during_glove_degraded_outlives_it():
    s = SafetyMonitor(SafetyConfig(force_cap_n=5.0, rearm_s=0.5))
    s.on_force(np.zeros(5), 0.0)
    s.on_glove_health("degraded")
    s.on_force(np.array([0, 6.0, 0, 0, 0]), 0.1)
    s.on_glove_health("ok")
    assert s.reason == "force_cap"
    s.on_force(np.zeros(5), 0.2)
    assert s.released


def test_fast_press_still_plays_a_waveform_for_its_minimum_time():
    cfg = PolicyConfig(min_waveform_s=0.06)
    tracker = LevelTracker(cfg)
    tracker.update(np.array([0, 0.3, 0, 0, 0]))
    assert tracker.lra_levels(10.0)[1] == 1
    tracker.update(np.array([0, 2.0, 0, 0, 0]))              # 5 ms later: already past 1 N
    waves = tracker.lra_levels(10.005)
    assert waves[1] == 1, "waveform held through the jump to force feedback"
    cmd = command_for(tracker.level, np.array([0, 2.0, 0, 0, 0]), cfg, waves)
    assert cmd.ff_mode[1] == FF_LOCK and (cmd.lra_mode[1], cmd.lra_gain[1]) == cfg.waveform1
    assert tracker.lra_levels(10.07)[1] == 0, "then Table I: no vibration during cable force feedback"


def test_handler_errors_are_counted_logged_once_then_rate_limited_and_not_fresh(caplog):
    import logging
    from collections import Counter

    from cdf_fabric.messages import HandCurrent
    from haptics.channel import SideChannel
    from haptics.node import HapticsConfig

    commands, events, counters = [], [], Counter()
    ch = SideChannel("left", HapticsConfig(side="left"), commands.append, events.append, counters)
    msg = HandCurrent(hand="ry-h2", current=[0.0] * 6, force=[0.0] * 6)
    ch.on_current(msg, 1.0)
    ch.tick(1.01)
    assert not commands[-1].released

    def broken(*args):
        raise RuntimeError("estimator bug")

    ch.estimator.update = broken
    with caplog.at_level(logging.ERROR, logger="haptics.channel"):
        for k in range(50):
            ch.on_current(msg, 1.02 + k * 0.005)
    assert counters["left_handler_errors"] == 50
    logged = [r for r in caplog.records if "hand current failed" in r.getMessage()]
    assert len(logged) == 1 and logged[0].exc_info is not None, "the first is logged with its traceback"
    ch.tick(1.2)                                  # no usable data since 1.0: stale, released
    assert commands[-1].released and commands[-1].reason == "stale_hand"
    assert [e.reason for e in events] == ["stale_hand"]
