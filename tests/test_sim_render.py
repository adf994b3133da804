"""Recorded world states render again at full size: one frame per state, at the states' times."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

pytest.importorskip("mujoco")

from episode_recorder.video import read_video  # noqa: E402
from workcell.world import World  # noqa: E402

STEADY = [17] * 12                   # about 29 Hz of world states, not the 30 fps grid
# a starved world publishes in bursts: states 2 ms apart, then 70 ms (at a 1/30 s encoder clock two of
# them were one time, and the muxer refused the episode part-way through)
BURSTY = [25, 1, 35, 25, 1, 35, 25, 1, 35, 25, 1, 35]


@pytest.mark.parametrize("steps", [STEADY, BURSTY], ids=["steady", "bursty"])
def test_world_states_render_to_a_video_at_their_own_times(tmp_path, steps):
    """`python -m workcell.render` in its own process (MuJoCo picks its GL back end, EGL, at import)."""
    w = World("cups", seed=4)
    w.set_wrist("left", (0.45, 0.2, 0.9), (-0.7071068, 0.0, 0.0, 0.7071068))
    (tmp_path / "meta").mkdir()
    (tmp_path / "sim").mkdir()
    (tmp_path / "meta" / "cdf_episodes.json").write_text(json.dumps(
        [{"episode_index": 0, "sim": {"scene": "cups", "world_file": "sim/episode_1.jsonl"}}]))
    states = tmp_path / "sim" / "episode_1.jsonl"
    with open(states, "w") as f:
        times = []
        for k, n in enumerate(steps):
            w.step(n)
            times.append(float(w.data.time))
            poses, joints = w.snapshot()
            f.write(json.dumps({"slot": k, "sim_time": float(w.data.time), "bodies": w.free_bodies,
                                "poses": poses, "joints": joints}) + "\n")
    out = tmp_path / "head.mp4"
    run = subprocess.run([sys.executable, "-m", "workcell.render", str(tmp_path), "0", "--camera", "head",
                          "--size", "320x240", "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "rendered 12 frames" in run.stdout
    frames = read_video(out)
    assert len(frames) == 12 and frames[0][1].shape == (240, 320, 3)
    gaps = [b[0] - a[0] for a, b in zip(frames, frames[1:], strict=False)]
    want = [b - a for a, b in zip(times, times[1:], strict=False)]
    assert all(abs(g - t) < 0.0015 for g, t in zip(gaps, want, strict=True)), (gaps, want)
    assert frames[-1][1].std() > 10, "a real image, not a blank frame"
