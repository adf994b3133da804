"""`cdf calibrate glove` against the emulator, then the bridge running with the file."""

from __future__ import annotations

import json
import signal

import pytest

from cdf_fabric.streams import GLOVE_JOINTS, NODE_STATUS
from glove_bridge.calibration import load_calibration

from .conftest import wait_for_line
from .helpers.fabric import Collector
from .helpers.glove import start_glove_emulator


def test_guided_calibration_then_bridge_reports_hash(procs, router, tmp_path, zsession):
    emu, link = start_glove_emulator(procs, tmp_path, "--pose-sequence", "flat,fist,spread", "--zero-error", "25",
                                     "--noise", "0.5", "--drift", "0")
    out = tmp_path / "left.calib.json"
    cal = procs.cdf("calibrate", "glove", "--side", "left", "--port", link, "--out", str(out), "--samples", "20",
                    stdin=__import__("subprocess").PIPE)
    for step in ("flat", "fist", "spread"):
        wait_for_line(cal, f"STEP {step}")
        if step != "flat":
            emu.send_signal(signal.SIGUSR1)
            wait_for_line(emu, f"pose {step}")
        cal.stdin.write("\n")
        cal.stdin.flush()
        wait_for_line(cal, f"captured {step}")
    line = wait_for_line(cal, "calibration saved")
    assert cal.wait(10) == 0
    calibration = load_calibration(out)
    assert calibration.hash in line
    # the emulated operator's fist is the nominal fist, so scales come out close to 1
    assert calibration.joints["index_mcp"].scale == pytest.approx(1.0, abs=0.03)
    assert calibration.joints["thumb_tm_split"].scale == pytest.approx(1.0, abs=0.05)
    assert json.loads(out.read_text())["side"] == "left"

    bridge = procs.cdf("glove", "--side", "left", "--port", link, "--connect", router, "--calibration", str(out))
    wait_for_line(bridge, "running")
    session = zsession(router)
    joints = Collector(session, "glove/left/joints", GLOVE_JOINTS).wait(5)
    assert joints[-1].calib_hash == calibration.hash
    status = Collector(session, "glove/left/status", NODE_STATUS).wait(1)
    assert status[-1].config_hash == calibration.hash


def test_calibration_for_the_other_side_is_refused(procs, router, tmp_path):
    from glove_bridge.calibration import GloveCalibration

    path = tmp_path / "right.json"
    GloveCalibration("right").save(path)
    _, link = start_glove_emulator(procs, tmp_path)
    bridge = procs.cdf("glove", "--side", "left", "--port", link, "--connect", router, "--calibration", str(path))
    _, err = bridge.communicate(timeout=20)
    assert bridge.returncode == 2 and "right glove" in err
