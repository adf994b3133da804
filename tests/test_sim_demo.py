"""`cdf demo --sim cups --record DIR`: the scripted operator stacks a cup, through every bridge, in a seeded run.

The operator script is played by the tracker and glove emulators; the hand
closes on the cup in the world, lifts it, carries it and puts it on the other
cup.  The world's success detectors end up in the episode's metadata and QA,
and the world states in the dataset (to render cameras again later).
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from .conftest import endpoint, free_port

pytest.importorskip("mujoco")


@pytest.mark.timeout(240)
def test_scripted_cup_episode_stacks_the_cup(tmp_path):
    summary_file, dataset = tmp_path / "summary.json", tmp_path / "ds"
    run = subprocess.run([sys.executable, "-m", "cdf_cli", "demo", "--sim", "cups", "--seed", "1", "--cameras", "off",
                          "--listen", endpoint(free_port()), "--save", str(tmp_path / "d.rrd"),
                          "--summary", str(summary_file), "--record", str(dataset)],
                         capture_output=True, text=True, timeout=220)
    assert run.returncode == 0, run.stdout[-8000:] + run.stderr[-3000:]
    summary = json.loads(summary_file.read_text())
    assert all(code == 0 for code in summary["exit_codes"].values()), summary["exit_codes"]
    assert "sim" in summary["exit_codes"] and summary["sim"]["resets"] == 0, summary["sim"]
    assert summary["sim"]["success_ever"] == {"cup_lifted": True, "cup_stacked": True}, summary["sim"]
    assert 3 in summary["levels_seen"]["left"], "the grasp drives the left glove's force feedback"
    episodes = json.loads((dataset / "meta" / "cdf_episodes.json").read_text())
    sim = episodes[0]["sim"]
    assert sim["scene"] == "cups" and sim["success"]["cup_stacked"] and sim["success_final"]["cup_stacked"]
    assert episodes[0]["qa"]["sim_success"] == sim["success"]
    rows = (dataset / sim["world_file"]).read_text().splitlines()
    assert len(rows) == sim["world_states"] > 100
    first = json.loads(rows[0])
    assert "cup_b" in first["bodies"] and len(first["poses"]) == 7 * len(first["bodies"])
