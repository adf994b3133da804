"""`cdf calibrate cable` against the emulator (issue 12 item 2), then the bridge using the fit."""

from __future__ import annotations

import re
import signal
import subprocess

import pytest

from cdf_fabric.caps import CAPS, FF_FOLLOW
from cdf_fabric.joints import FINGERS
from glove_bridge.calibration import load_calibration
from glove_bridge.emulator.operator_hand import named_poses
from glove_bridge.registers import Reg

from .conftest import wait_for_line
from .helpers.fabric import LineLog
from .helpers.glove import Keepalive, command, start_glove_emulator
from .helpers.glove_budget import cable_scale
from .helpers.wait import wait_until

TRUE_RADIUS_MM = 9.3     # the emulated glove's flange; the model assumes 10 mm: a 7.5 % scale error
# on top of that, the emulator's cable geometry is not the bridge's model: the expected fit is computed from it
CALIBRATION_POSES = ("flat", "fist", "spread")


def run_cable_calibration(procs, emu, trace, link, out, *extra):
    cal = procs.cdf("calibrate", "cable", "--side", "left", "--port", link, "--out", str(out), "--hold", "0.4",
                    *extra, stdin=subprocess.PIPE)
    for step in ("flat", "fist", "spread"):
        wait_for_line(cal, f"STEP {step}", timeout=30)
        if step != "flat":
            emu.send_signal(signal.SIGUSR1)
            wait_until(lambda s=step: any(line.startswith(f"pose {s}") for _, line in trace.lines), 10,
                       f"emulator pose {step}")
        cal.stdin.write("\n")
        cal.stdin.flush()
        wait_for_line(cal, f"captured {step}")
    return cal


def test_cable_calibration_finds_the_flange_scale_and_bridge_uses_it(procs, router, tmp_path, zsession):
    emu, link = start_glove_emulator(procs, tmp_path, "--pose-sequence", "flat,fist,spread", "--noise", "0.5",
                                     "--drift", "0", "--cable-radius-mm", str(TRUE_RADIUS_MM), "--trace-writes")
    trace = LineLog(emu)
    out = tmp_path / "left.calib.json"
    cal = run_cable_calibration(procs, emu, trace, link, out)
    line = wait_for_line(cal, "cable calibration saved", timeout=30)
    assert cal.wait(10) == 0
    calibration = load_calibration(out)
    assert calibration.hash in line and calibration.cable is not None
    expected = dict(zip(FINGERS, cable_scale([named_poses()[p] for p in CALIBRATION_POSES], TRUE_RADIUS_MM),
                        strict=True))
    for finger, fit in calibration.cable.items():
        assert fit.scale == pytest.approx(expected[finger], abs=0.02), (finger, fit, expected[finger])
        assert abs(fit.offset_ticks) < 15 and fit.residual_ticks < 10 and fit.samples >= 20, (finger, fit)
    # the calibration never torques anything: only torque-off and LRA-off writes reached the board
    assert not trace.writes(Reg.SERVO_TARGETS)
    assert all(v[0::2] == [0] * 5 for _, v in trace.writes(Reg.TORQUE))

    bridge = procs.cdf("glove", "--side", "left", "--port", link, "--connect", router, "--calibration", str(out),
                       env={"CDF_HEARTBEAT_DIR": str(tmp_path / "hb")})
    running = wait_for_line(bridge, "running", timeout=30)
    assert "cable calibrated" in running and calibration.hash in running
    keep = Keepalive(zsession(router), command([FF_FOLLOW] * 5))
    try:
        torque = wait_until(lambda: [v for _, v in trace.writes(Reg.TORQUE) if any(v)], 10, "follow torque")
    finally:
        keep.close()
    assert torque[-1][0::2] == [CAPS.pwm] * 5       # calibrated cable: follow at full torque


def test_cable_calibration_refuses_a_hand_that_did_not_close(procs, tmp_path):
    emu, link = start_glove_emulator(procs, tmp_path, "--pose-sequence", "flat,flat,spread", "--noise", "0.5",
                                     "--drift", "0")
    out = tmp_path / "left.calib.json"
    cal = procs.cdf("calibrate", "cable", "--side", "left", "--port", link, "--out", str(out), "--yes",
                    "--step-delay", "0.5")
    _, err = cal.communicate(timeout=30)
    assert cal.returncode != 0 and re.search(r"moved only \d+ model ticks", err), err
    assert not out.exists()


def test_calibration_file_without_cable_stays_version_1_and_with_cable_round_trips(tmp_path):
    import json

    import numpy as np

    from glove_bridge.cable_calibration import fit_cable
    from glove_bridge.calibration import GloveCalibration

    plain = GloveCalibration("left")
    plain.save(tmp_path / "v1.json")
    assert json.loads((tmp_path / "v1.json").read_text())["version"] == 1
    assert load_calibration(tmp_path / "v1.json").cable is None

    rng = np.random.default_rng(3)
    model = np.linspace(0, 2000, 60)[:, None] * np.ones(5)
    measured = 1.07 * model - 4 + rng.normal(0, 1.0, model.shape)
    plain.cable = fit_cable(model, measured)
    digest = plain.save(tmp_path / "v2.json")
    back = load_calibration(tmp_path / "v2.json")
    assert back.hash == digest != GloveCalibration("left").hash
    assert back.cable["index"].scale == pytest.approx(1.07, abs=0.005)
    assert back.cable["index"].residual_ticks == pytest.approx(1.0, abs=0.3)


@pytest.mark.parametrize("scale, noise, match", [(-1.0, 0.0, "other way"), (3.0, 0.0, "outside"),
                                                  (1.0, 120.0, "RMS error")])
def test_cable_fit_refuses_bad_data(scale, noise, match):
    import numpy as np

    from cdf_fabric.errors import ConfigError
    from glove_bridge.cable_calibration import fit_cable

    model = np.linspace(0, 2000, 60)[:, None] * np.ones(5)
    measured = scale * model + np.random.default_rng(1).normal(0, noise or 1e-9, model.shape)
    with pytest.raises(ConfigError, match=match):
        fit_cable(model, measured)
