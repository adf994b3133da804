"""`cdf demo --duration 10` headless: every stream flows, haptics fire on both sides, all processes exit 0."""

from __future__ import annotations

import json
import subprocess
import sys
from collections import Counter

from rerun.chunk import RrdReader

from .conftest import endpoint, free_port
from .helpers.procs import kill_tree


def test_demo_runs_the_whole_rig(tmp_path):
    rrd, summary_file, dataset = tmp_path / "demo.rrd", tmp_path / "summary.json", tmp_path / "ds"
    ep = endpoint(free_port())
    # cameras off: three camera bridges and their video encoders would take the CPU a 2-core CI machine
    # needs for the control path; the cameras in the demo are checked by bench/demo_video.py and the
    # camera tests (test_camera_*).
    demo = subprocess.Popen([sys.executable, "-m", "cdf_cli", "demo", "--duration", "10", "--listen", ep,
                             "--save", str(rrd), "--summary", str(summary_file), "--record", str(dataset),
                             "--cameras", "off"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = demo.communicate(timeout=150)
    finally:
        kill_tree(demo)              # a timed-out demo must not leave its 15 processes running
    run = subprocess.CompletedProcess(demo.args, demo.returncode, out, err)
    assert run.returncode == 0, run.stdout[-8000:] + run.stderr[-3000:]
    summary = json.loads(summary_file.read_text())
    assert all(code == 0 for code in summary["exit_codes"].values()), summary["exit_codes"]
    # 12 rig processes, 2 arms, recorder
    assert len(summary["exit_codes"]) == 15 and not summary["restarts"], summary["events"]
    rates = summary["rates"]
    for side in ("left", "right"):     # every stream flows; how fast is bench/e2e.py's job, not a test's
        for key in ("glove/{}/joints", "hand/{}/command", "tracker/{}/pose", "haptics/{}/command"):
            assert rates[key.format(side)] > 0, (key.format(side), rates)
        assert {1, 2, 3} <= set(summary["levels_seen"][side]), f"{side} haptics: {summary['levels_seen'][side]}"
        for key in ("arm/{}/command", "arm/{}/state"):
            assert rates[key.format(side)] > 0, (key.format(side), rates)
        assert f"{side} arm clutch: engaged" in run.stdout, run.stdout[-3000:]
    rows: Counter[str] = Counter()
    for chunk in RrdReader(rrd).stream().collect().stream():
        if not chunk.is_static:
            rows[chunk.entity_path] += chunk.num_rows
    for entity in ("/left/glove/joints_rad", "/right/glove/joints_rad", "/left/hand/force_N",
                   "/right/hand/force_N", "/left/haptics/level", "/right/haptics/level", "/world/left/wrist",
                   "/world/right/wrist", "/left/arm/joints_rad/command", "/right/arm/joints_rad/measured",
                   "/world/left/arm/ee", "/world/right/arm/ee_target"):
        assert rows[entity] > 0, f"{entity}: {rows[entity]} rows (monitor entities: {sorted(rows)[:40]})"
    info = json.loads((dataset / "meta" / "info.json").read_text())
    assert info["total_episodes"] == 1 and info["total_frames"] > 150
    state_names = info["features"]["observation.state"]["names"]
    assert len([n for n in state_names if ".arm." in n or ".lift." in n]) == 15, "14 arm joints + the lift"
    assert "summary" in run.stdout and "haptics left: levels reached" in run.stdout


def test_demo_joins_an_existing_fabric_without_a_router_of_its_own(router, zsession, tmp_path):
    """`--mode client --connect EP`: the rig runs on that fabric (the flags were once accepted and ignored)."""
    from cdf_fabric.streams import GLOVE_JOINTS, HAND_COMMAND

    from .helpers.fabric import Collector

    session = zsession(router)
    joints = Collector(session, "glove/left/joints", GLOVE_JOINTS)
    commands = Collector(session, "hand/right/command", HAND_COMMAND)
    summary_file = tmp_path / "summary.json"
    demo = subprocess.Popen([sys.executable, "-m", "cdf_cli", "demo", "--mode", "client", "--connect", router,
                             "--duration", "3", "--cameras", "off", "--arms", "off", "--summary", str(summary_file),
                             "--save", str(tmp_path / "d.rrd")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = demo.communicate(timeout=120)
    finally:
        kill_tree(demo)
    assert demo.returncode == 0, out[-4000:] + err[-2000:]
    assert f"fabric at {router}" in out
    summary = json.loads(summary_file.read_text())
    assert "router" not in summary["exit_codes"], summary["exit_codes"]
    assert joints.items and commands.items, "the demo's streams did not reach the fabric it was told to join"
