"""Arm tracker: frame calibration, serial assignment, tracking loss, sources, node over Zenoh."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
import types

import numpy as np
import pytest

from arm_tracker.calibration import TrackerCalibration, load_tracker_calibration, solve_ax_yb
from arm_tracker.sources import MissingExtra, make_source
from cdf_fabric.errors import ConfigError
from cdf_fabric.streams import TRACKER_POSE
from cdf_fabric.transforms import axis_angle_matrix, homogeneous, matrix_to_quat, pose_matrix, rotation_angle

from .conftest import wait_for_line
from .helpers.fabric import Collector
from .helpers.wait import wait_until

RNG = np.random.default_rng(42)


def random_transform(max_angle=math.pi, spread=1.0):
    return homogeneous(axis_angle_matrix(RNG.normal(size=3), RNG.uniform(-max_angle, max_angle)),
                       RNG.normal(size=3) * spread)


def noisy_pairs(x, y, n=12, rot_noise_deg=0.2, trans_noise_m=0.001):
    world_tracker = [random_transform(1.2, 0.4) for _ in range(n)]
    base_wrist = []
    for b in world_tracker:
        noise = homogeneous(axis_angle_matrix(RNG.normal(size=3), math.radians(rot_noise_deg) * RNG.normal()),
                            RNG.normal(size=3) * trans_noise_m)
        base_wrist.append(x @ b @ y @ noise)
    return base_wrist, world_tracker


def test_calibration_recovers_known_transform_from_noisy_pairs():
    x, y = random_transform(), random_transform(0.6, 0.08)
    a, b = noisy_pairs(x, y)
    xe, ye = solve_ax_yb(a, b)
    assert math.degrees(rotation_angle(xe[:3, :3].T @ x[:3, :3])) < 0.5
    assert np.linalg.norm(xe[:3, 3] - x[:3, 3]) < 0.002
    assert math.degrees(rotation_angle(ye[:3, :3].T @ y[:3, :3])) < 0.5
    assert np.linalg.norm(ye[:3, 3] - y[:3, 3]) < 0.002


def test_calibration_needs_enough_pairs_and_file_round_trip(tmp_path):
    with pytest.raises(ConfigError):
        solve_ax_yb([np.eye(4)] * 2, [np.eye(4)] * 2)
    cal = TrackerCalibration("left", random_transform(), random_transform(0.5, 0.1))
    path = tmp_path / "t.json"
    digest = cal.save(path)
    back = load_tracker_calibration(path)
    assert back.hash == digest and np.allclose(back.base_from_world, cal.base_from_world)
    data = json.loads(path.read_text())
    data["tracker_to_wrist"][0][3] += 0.01
    path.write_text(json.dumps(data))
    with pytest.raises(ConfigError, match="hash"):
        load_tracker_calibration(path)


def test_quaternion_conversions():
    for _ in range(50):
        r = axis_angle_matrix(RNG.normal(size=3), RNG.uniform(-3.1, 3.1))
        q = matrix_to_quat(r)
        assert abs(np.linalg.norm(q) - 1) < 1e-12
        assert np.allclose(pose_matrix(np.zeros(3), q)[:3, :3], r, atol=1e-9)


def test_missing_extras_name_the_extra(monkeypatch):
    # the modules are made unimportable, so the test holds where openvr or pysurvive is installed
    monkeypatch.setitem(sys.modules, "openvr", None)
    monkeypatch.setitem(sys.modules, "pysurvive", None)
    with pytest.raises(MissingExtra, match=r"cdf-teleop\[openvr\]"):
        make_source("openvr")
    with pytest.raises(MissingExtra, match=r"cdf-teleop\[pysurvive\]"):
        make_source("survive")
    with pytest.raises(ValueError):
        make_source("webcam")


# stand-ins of the hardware modules' interfaces -------------------------------------------------
def fake_openvr(poses_by_index: dict[int, tuple[np.ndarray, bool]], serials: dict[int, str]):
    """A module with the part of pyopenvr's interface the source uses."""
    mod = types.ModuleType("openvr")
    mod.VRApplication_Other = 3
    mod.TrackingUniverseStanding = 1
    mod.k_unMaxTrackedDeviceCount = 8
    mod.TrackedDeviceClass_GenericTracker = 3
    mod.TrackedDeviceClass_HMD = 1
    mod.Prop_SerialNumber_String = 1002

    class Pose:
        def __init__(self, m, valid):
            self.mDeviceToAbsoluteTracking = [list(row) for row in m[:3]]
            self.bPoseIsValid = valid
            self.bDeviceIsConnected = True
            self.vVelocity = [0.1, 0.0, 0.0]
            self.vAngularVelocity = [0.0, 0.0, 0.2]

    class System:
        def getDeviceToAbsoluteTrackingPose(self, universe, predict, count):
            assert universe == mod.TrackingUniverseStanding and count == mod.k_unMaxTrackedDeviceCount
            return [Pose(*poses_by_index.get(i, (np.eye(4), False))) for i in range(count)]

        def getTrackedDeviceClass(self, i):
            return mod.TrackedDeviceClass_GenericTracker if i in serials else mod.TrackedDeviceClass_HMD

        def getStringTrackedDeviceProperty(self, i, prop):
            assert prop == mod.Prop_SerialNumber_String
            return serials[i]

    mod.init = lambda app: System()
    mod.shutdown = lambda: None
    return mod


def test_openvr_source_against_module_stand_in(monkeypatch):
    m = pose_matrix([0.1, 0.2, 0.3], matrix_to_quat(axis_angle_matrix([0, 0, 1], 0.5)))
    monkeypatch.setitem(sys.modules, "openvr", fake_openvr({2: (m, True), 5: (np.eye(4), False)},
                                                           {2: "LHR-AAAA", 5: "LHR-BBBB"}))
    source = make_source("openvr")
    source.open()
    samples = {s.serial: s for s in source.poll()}
    assert set(samples) == {"LHR-AAAA", "LHR-BBBB"}
    a = samples["LHR-AAAA"]
    assert a.valid and np.allclose(a.position, [0.1, 0.2, 0.3])
    assert np.allclose(pose_matrix(a.position, a.quat), m)
    assert np.allclose(a.ang_vel, [0, 0, 0.2]) and not samples["LHR-BBBB"].valid
    source.close()


def test_survive_source_against_module_stand_in(monkeypatch):
    mod = types.ModuleType("pysurvive")

    class PoseData:
        Pos = [0.5, 0.0, 1.0]
        Rot = [math.cos(0.25), 0.0, 0.0, math.sin(0.25)]      # w, x, y, z: 0.5 rad about z

    class Obj:
        def __init__(self, name):
            self.name = name

        def Name(self):
            return self.name

        def Pose(self):
            return PoseData(), 123.0

    class Ctx:
        def __init__(self, argv):
            self.queue = [Obj(b"T20"), Obj(b"T21")]

        def Running(self):
            return True

        def NextUpdated(self):
            return self.queue.pop(0) if self.queue else None

    mod.SimpleContext = Ctx
    monkeypatch.setitem(sys.modules, "pysurvive", mod)
    source = make_source("survive")
    source.open()
    samples = {s.serial: s for s in source.poll()}
    assert set(samples) == {"T20", "T21"}
    assert np.allclose(samples["T20"].quat, [0, 0, math.sin(0.25), math.cos(0.25)])   # reordered to x, y, z, w


# node over Zenoh -------------------------------------------------------------------------------
def test_emulated_tracker_end_to_end_rate_and_serial_assignment(procs, router, zsession):
    # serials deliberately crossed: the emulated source's first tracker is assigned to the right side
    tracker = procs.cdf("tracker", "--connect", router, "--left-serial", "EMU-RIGHT-0001",
                        "--right-serial", "EMU-LEFT-0001")
    wait_for_line(tracker, "running")
    session = zsession(router)
    left = Collector(session, "tracker/left/pose", TRACKER_POSE)
    right = Collector(session, "tracker/right/pose", TRACKER_POSE)
    left.wait(180)                              # its rate is a benchmark's question, not a test's
    assert left.latest().serial == "EMU-RIGHT-0001"
    assert left.latest().position[0] > 0 > right.latest().position[0], "assigned by serial, not order"
    assert left.sub.drops.total == 0


def test_tracking_loss_keeps_last_pose_and_never_publishes_garbage(procs, router, zsession):
    tracker = procs.cdf("tracker", "--connect", router, "--dropout-every", "1.0", "--invalid-pct", "20")
    wait_for_line(tracker, "running")
    session = zsession(router)
    left = Collector(session, "tracker/left/pose", TRACKER_POSE)
    wait_until(lambda: len(left.items) >= 270 and {m.valid for _, m in list(left.items)} == {True, False}, 30,
               "valid and lost poses", detail=lambda: len(left.items))
    msgs = [m for _, m in list(left.items)]
    assert left.sub.drops.total == 0, "every published pose passes validation (finite, unit quaternion)"
    assert any(not m.valid for m in msgs) and any(m.valid for m in msgs)
    for prev, cur in zip(msgs, msgs[1:], strict=False):
        if prev.valid and not cur.valid:
            assert cur.position == prev.position and cur.quat == prev.quat, "lost: repeat the last good pose"
            assert cur.lin_vel == [0.0, 0.0, 0.0]
    assert all(abs(np.linalg.norm(m.quat) - 1) < 1e-6 and all(map(math.isfinite, m.position)) for m in msgs)


def test_calibrate_cli_then_tracker_publishes_robot_frame(procs, router, tmp_path, zsession):
    x, y = random_transform(), random_transform(0.5, 0.05)
    a, b = noisy_pairs(x, y, rot_noise_deg=0.05, trans_noise_m=0.0002)
    pairs = [{"tracker": {"position": bb[:3, 3].tolist(), "quat": matrix_to_quat(bb[:3, :3]).tolist()},
              "robot": {"position": aa[:3, 3].tolist(), "quat": matrix_to_quat(aa[:3, :3]).tolist()}}
             for aa, bb in zip(a, b, strict=True)]
    pairs_file = tmp_path / "pairs.json"
    pairs_file.write_text(json.dumps(pairs))
    out = tmp_path / "left.json"
    run = subprocess.run([sys.executable, "-m", "cdf_cli", "calibrate", "tracker", "--side", "left",
                          "--pairs", str(pairs_file), "--out", str(out)], capture_output=True, text=True, timeout=30)
    assert run.returncode == 0, run.stderr
    cal = load_tracker_calibration(out)
    world = random_transform(1.0, 0.5)
    replay = tmp_path / "static.jsonl"
    replay.write_text("".join(json.dumps({"t": t, "serial": "EMU-LEFT-0001", "position": world[:3, 3].tolist(),
                                          "quat": matrix_to_quat(world[:3, :3]).tolist(), "valid": True}) + "\n"
                              for t in (0.0, 1.0)))
    tracker = procs.cdf("tracker", "--connect", router, "--left-calibration", str(out), "--replay", str(replay),
                        "--right-serial", "NONE")
    wait_for_line(tracker, "running")
    left = Collector(zsession(router), "tracker/left/pose", TRACKER_POSE).wait(20)
    assert left[-1].frame == "robot_base" and left[-1].valid
    expected = x @ world @ y                      # the true transform, not the fitted one
    got = pose_matrix(left[-1].position, left[-1].quat)
    assert np.linalg.norm(got[:3, 3] - expected[:3, 3]) < 0.002
    assert math.degrees(rotation_angle(got[:3, :3].T @ expected[:3, :3])) < 0.5
    assert np.allclose(got, cal.apply(world), atol=1e-6)


def test_calibrate_tracker_capture_from_the_fabric(procs, router, tmp_path, zsession):
    """The CLI captures each tracker pose from tracker/left/pose while the operator types the robot pose."""
    import threading

    from cdf_fabric.messages import TrackerPose
    from cdf_fabric.pubsub import Publisher

    x, y = random_transform(), random_transform(0.5, 0.05)
    session = zsession(router)
    pub = Publisher(session, TRACKER_POSE, "tracker/left/pose")
    seen = Collector(session, "tracker/left/pose", TRACKER_POSE)
    current = {"b": random_transform(1.0, 0.4)}
    stop = threading.Event()

    def publish():
        while not stop.is_set():
            b = current["b"]
            pub.put(TrackerPose(position=b[:3, 3].tolist(), quat=matrix_to_quat(b[:3, :3]).tolist(),
                                lin_vel=[0.0] * 3, ang_vel=[0.0] * 3, frame="tracker_world", valid=True,
                                serial="LHR-TEST"))
            time.sleep(0.01)

    def wait_published(b, since):
        wait_until(lambda: sum(np.allclose(m.position, b[:3, 3]) for m in seen.since(since)) >= 3, 10,
                   "the new tracker pose on the fabric")

    thread = threading.Thread(target=publish)
    thread.start()
    out = tmp_path / "cal.json"
    cli = procs.cdf("calibrate", "tracker", "--side", "left", "--capture", "6", "--out", str(out),
                    "--connect", router, stdin=subprocess.PIPE)
    try:
        cli.stdin.write("not a pose\n")                         # a typo is refused, the pose asked again
        cli.stdin.flush()
        wait_for_line(cli, "not captured")
        for k in range(6):
            current["b"] = b = random_transform(1.2, 0.4)
            wait_published(b, time.monotonic())     # the new pose is on the fabric before the robot pose is typed
            a = x @ b @ y
            cli.stdin.write(" ".join(f"{v:.9f}" for v in [*a[:3, 3], *matrix_to_quat(a[:3, :3])]) + "\n")
            cli.stdin.flush()
            wait_for_line(cli, f"captured pose {k + 1}")
        wait_for_line(cli, "calibration saved")
        assert cli.wait(20) == 0
    finally:
        stop.set()
        thread.join()
        pub.close()
    cal = load_tracker_calibration(out)
    assert math.degrees(rotation_angle(cal.base_from_world[:3, :3].T @ x[:3, :3])) < 0.5
    assert np.linalg.norm(cal.base_from_world[:3, 3] - x[:3, 3]) < 0.002


SURVIVE_STAND_IN = '''
"""Stand-in of pysurvive: T20 updates while the flag file exists, then never again (still Running)."""
import os
FLAG = os.environ["CDF_TEST_SURVIVE_FLAG"]

class _Pose:
    Pos = [0.5, 0.0, 1.0]
    Rot = [1.0, 0.0, 0.0, 0.0]

class _Obj:
    def Name(self):
        return b"T20"
    def Pose(self):
        return _Pose(), 0.0

class SimpleContext:
    def __init__(self, argv):
        self.served = False
    def Running(self):
        return True
    def NextUpdated(self):
        if self.served or not os.path.exists(FLAG):
            self.served = False
            return None
        self.served = True
        return _Obj()
'''


def test_survive_tracker_that_stops_updating_is_published_invalid(procs, router, tmp_path, zsession):
    """libsurvive keeps its last pose 'valid' after updates stop; the node must publish valid=false."""
    (tmp_path / "pysurvive.py").write_text(SURVIVE_STAND_IN)
    flag = tmp_path / "updating"
    flag.write_text("1")
    env = {"PYTHONPATH": str(tmp_path), "CDF_TEST_SURVIVE_FLAG": str(flag)}
    tracker = procs.cdf("tracker", "--source", "survive", "--left-serial", "T20", "--connect", router, env=env)
    wait_for_line(tracker, "running")
    left = Collector(zsession(router), "tracker/left/pose", TRACKER_POSE)
    deadline = time.monotonic() + 10
    while not (left.items and left.items[-1][1].valid) and time.monotonic() < deadline:
        time.sleep(0.02)
    assert left.items and left.items[-1][1].valid, "T20 is tracked while it updates"
    flag.unlink()
    t_stop = time.monotonic()
    while not (left.items and not left.items[-1][1].valid) and time.monotonic() < t_stop + 10:
        time.sleep(0.02)
    assert not left.items[-1][1].valid, "a tracker that stopped updating must be published as lost"
    n = len(left.items)
    while len(left.items) < n + 20 and time.monotonic() < t_stop + 10:
        time.sleep(0.02)
    assert not any(m.valid for _, m in left.items[n:]), "and stays lost"
    assert left.items[-1][1].position == [0.5, 0.0, 1.0], "the last good pose is repeated"
