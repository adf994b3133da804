"""The glove emulator's geometry is an independent oracle: it measures the closed-form model's real error.

The error budget stated in docs/glove.md ("Model error against geometry") is
checked here: coupled finger motion over the working ranges, the direct
encoders, and the DIP / PIP error a finger that breaks the PIP-DIP coupling
produces.
"""

from __future__ import annotations

import itertools
import math
import subprocess
import sys

import numpy as np
import pytest

from cdf_fabric.joints import GLOVE_JOINT_INDEX as J
from glove_bridge.emulator.glove_physics import Crossing, effective_radius, solve_crossing
from glove_bridge.emulator.operator_hand import UNCOUPLED_POSES, named_poses, natural_pip_deg

from .helpers.glove_budget import BUDGET_DIRECT_DEG, BUDGET_FLEXION_DEG, COUPLING_DIP_GAIN, DEG, closed_form


def coupled(mcp_deg: float, dip_deg: float, split_deg: float = 0.0) -> np.ndarray:
    j = np.zeros(20)
    for f in ("index", "middle", "ring", "pinky"):
        j[J[f"{f}_mcp"]], j[J[f"{f}_dip"]] = mcp_deg * DEG, dip_deg * DEG
        j[J[f"{f}_pip"]], j[J[f"{f}_mcp_split"]] = natural_pip_deg(dip_deg) * DEG, split_deg * DEG
    j[J["thumb_mcp"]], j[J["thumb_ip"]] = mcp_deg / 90 * 60 * DEG, dip_deg * DEG
    j[J["thumb_tm_bend"]], j[J["thumb_tm_split"]] = mcp_deg / 3 * DEG, split_deg * DEG
    return j


def test_effective_radius_is_solved_from_the_routing():
    c = solve_crossing(19.31, 100 * DEG, exit_mm=5.0, clearance_mm=3.0)
    assert effective_radius(c, 100 * DEG) == pytest.approx(19.31, abs=1e-3)
    assert c.h > 19.31, "a straight joint has the full routing height as moment arm"
    slope_start = (c.travel(1e-4)) / 1e-4
    slope_end = (c.travel(100 * DEG) - c.travel(100 * DEG - 1e-4)) / 1e-4
    assert slope_end < 19.31 < slope_start, "the cable length is not linear in the angle"


def test_cable_wraps_the_skin_instead_of_cutting_through_it():
    c = Crossing(h=20.0, exit_mm=5.0, skin=17.0)
    straight_chord = 2 * math.hypot(20.0, 5.0) * math.sin((math.pi - 2 * math.atan2(20.0, 5.0) + math.pi / 2) / 2)
    assert c.length(math.pi / 2) > straight_chord
    lengths = [c.length(t * DEG) for t in range(0, 121, 5)]
    assert all(b > a for a, b in zip(lengths, lengths[1:], strict=False))


def test_closed_form_error_against_geometry_is_real_and_within_budget():
    worst = {"mcp": 0.0, "pip": 0.0, "dip": 0.0, "thumb_mcp": 0.0, "thumb_ip": 0.0, "direct": 0.0}
    for mcp, dip, split in itertools.product(np.linspace(0, 90, 10), np.linspace(0, 80, 9), (-15.0, 0.0, 15.0)):
        truth = coupled(mcp, dip, split)
        err = np.abs(closed_form(truth) - truth) / DEG
        for kind in ("mcp", "pip", "dip"):
            worst[kind] = max(worst[kind], max(err[J[f"{f}_{kind}"]] for f in ("index", "middle", "ring", "pinky")))
        worst["thumb_mcp"] = max(worst["thumb_mcp"], err[J["thumb_mcp"]])
        worst["thumb_ip"] = max(worst["thumb_ip"], err[J["thumb_ip"]])
        direct = [err[J[n]] for n in ("thumb_tm_bend", "thumb_tm_split", "index_mcp_split", "pinky_mcp_split")]
        worst["direct"] = max(worst["direct"], *direct)
    print("closed-form error against geometry, max deg:", {k: round(v, 2) for k, v in worst.items()})
    assert worst["direct"] <= BUDGET_DIRECT_DEG, worst
    flexion = [v for k, v in worst.items() if k != "direct"]
    assert max(flexion) <= BUDGET_FLEXION_DEG, worst
    assert min(flexion) > 0.5, f"the oracle agrees with the model too well to be independent: {worst}"


@pytest.mark.parametrize("pose", UNCOUPLED_POSES)
def test_a_finger_breaking_the_coupling_is_misread_as_predicted(pose):
    truth = named_poses()[pose]
    est = closed_form(truth)
    for f in ("index", "middle"):
        off = truth[J[f"{f}_pip"]] / DEG - natural_pip_deg(truth[J[f"{f}_dip"]] / DEG)
        assert abs(off) > 10, "the pose must break the coupling"
        dip_err = (est[J[f"{f}_dip"]] - truth[J[f"{f}_dip"]]) / DEG
        pip_err = (est[J[f"{f}_pip"]] - truth[J[f"{f}_pip"]]) / DEG
        assert dip_err == pytest.approx(COUPLING_DIP_GAIN * off, abs=BUDGET_FLEXION_DEG), (f, off, dip_err)
        assert pip_err == pytest.approx((COUPLING_DIP_GAIN / 0.989 - 1) * off, abs=BUDGET_FLEXION_DEG)


def test_coupled_poses_round_trip_within_budget():
    for name, truth in named_poses().items():
        if name not in UNCOUPLED_POSES:
            err = np.max(np.abs(closed_form(truth) - truth)) / DEG
            assert err <= BUDGET_FLEXION_DEG, (name, err)


def test_emulator_never_imports_the_bridge_model():
    code = ("import sys, glove_bridge.emulator.main, glove_bridge.emulator.firmware; "
            "bad = [m for m in ('glove_bridge.kinematics', 'glove_bridge.cable') if m in sys.modules]; "
            "print(bad); sys.exit(1 if bad else 0)")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr


def test_operator_pip_gain_breaks_the_coupling_in_every_pose():
    from glove_bridge.emulator.operator_hand import OperatorHand, OperatorHandConfig

    leading = OperatorHand(OperatorHandConfig(static_pose="fist", pip_gain=1.3)).joints(0.0)
    natural = named_poses()["fist"]
    assert leading[J["index_pip"]] == pytest.approx(1.3 * natural[J["index_pip"]])
    assert leading[J["index_dip"]] == natural[J["index_dip"]]
    err = (closed_form(leading) - leading)[J["index_dip"]] / DEG
    assert err > 5, "a PIP that leads the coupling reads as extra DIP"
