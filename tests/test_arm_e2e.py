"""Arm teleop over real processes: clutch engage without a jump, following, workspace clamp, stale release.

The wrist poses come from this test over real Zenoh (a TrackerPose publisher);
the arm teleop node runs its emulated driver (`--backend emulated`), whose
end-effector pose is MuJoCo's own forward kinematics of the joints it moved.
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time

import numpy as np

from cdf_fabric.messages import TrackerPose
from cdf_fabric.pubsub import Publisher, Subscription
from cdf_fabric.streams import ARM_COMMAND, ARM_STATE, CLUTCH_STATE, TRACKER_POSE

from .conftest import REPO, wait_for_line


class Keep:
    def __init__(self, session, spec, key):
        self.items: list = []
        self.lock = threading.Lock()
        self.sub = Subscription(session, key, self._add, spec=spec)

    def _add(self, msg, key, recv_ns):
        with self.lock:
            self.items.append(msg)

    def snapshot(self) -> list:
        with self.lock:
            return list(self.items)


def wait_until(predicate, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


class Wrist:
    """Publishes the wrist pose at 100 Hz until told to stop (a tracker that goes silent)."""

    def __init__(self, session):
        self.pub = Publisher(session, TRACKER_POSE, TRACKER_POSE.key("left"))
        self.position = np.array([0.3, 0.2, 1.0])
        self.running = True
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        while self.running:
            self.pub.put(TrackerPose(position=self.position.tolist(), quat=[0.0, 0.0, 0.0, 1.0], lin_vel=[0.0] * 3,
                                     ang_vel=[0.0] * 3, frame="robot_base", valid=True, serial="TEST"))
            time.sleep(0.01)

    def stop(self):
        self.running = False
        self.thread.join(2)


def clutch(router, action):
    return subprocess.run([sys.executable, "-m", "cdf_cli", "clutch", "left", action, "--connect", router],
                          capture_output=True, text=True, timeout=30, cwd=REPO)


def test_clutch_follow_clamp_and_stale_release(procs, router, zsession):
    # 500 ms pose timeout: the wrist thread below shares the pytest process, and a loaded machine's
    # scheduling gap past the default 100 ms would release the clutch before the test silences the wrist
    arm = procs.cdf("arm", "--side", "left", "--backend", "emulated", "--pose-timeout-ms", "500", "--connect", router)
    wait_for_line(arm, "running", timeout=30)
    session = zsession(router)
    states = Keep(session, ARM_STATE, ARM_STATE.key("left"))
    commands = Keep(session, ARM_COMMAND, ARM_COMMAND.key("left"))
    clutch_states = Keep(session, CLUTCH_STATE, CLUTCH_STATE.key("left"))
    wrist = Wrist(session)
    try:
        wait_until(lambda: len(commands.snapshot()) > 20, 15, "hold commands before engage")
        before = commands.snapshot()
        assert not any(c.engaged for c in before), "the clutch starts released"
        held = before[-1].joints
        assert all(np.allclose(c.joints, held) for c in before[-10:]), "released: the arm holds"

        out = clutch(router, "on")
        assert out.returncode == 0 and "engaged" in out.stdout, out.stdout + out.stderr
        engaged = wait_until(lambda: [c for c in commands.snapshot() if c.engaged], 5, "an engaged command")
        # at engage the target is the current pose: the first engaged step barely moves
        assert np.max(np.abs(np.array(engaged[0].joints) - np.array(held))) < 0.01, "engaging must not jump"
        ee0 = np.array(states.snapshot()[-1].ee_pos)

        # move the wrist 4 cm forward and 3 cm down: the end effector follows by the same motion
        wrist.position = wrist.position + np.array([0.04, 0.0, -0.03])
        goal = ee0 + np.array([0.04, 0.0, -0.03])
        wait_until(lambda: np.linalg.norm(np.array(states.snapshot()[-1].ee_pos) - goal) < 1e-3, 15,
                   f"end effector at {goal} within 1 mm")

        # a reach 2 m forward: clamped into the workspace box, never beyond it
        wrist.position = wrist.position + np.array([2.0, 0.0, 0.0])
        wait_until(lambda: any(c.clamped for c in commands.snapshot()[-20:]), 5, "a clamped command")
        assert all(c.target_pos[0] <= 0.75 + 1e-9 for c in commands.snapshot() if c.engaged)

        # the tracker goes silent: released (stale_pose) and the arm holds its last command
        wrist.stop()
        wait_until(lambda: any(not s.engaged and s.reason == "stale_pose" for s in clutch_states.snapshot()), 5,
                   "release on stale poses")
        def held_after_release():
            tail = commands.snapshot()
            last_engaged = max(i for i, c in enumerate(tail) if c.engaged)
            after = tail[last_engaged + 1:]
            return after if len(after) >= 10 else None

        after = wait_until(held_after_release, 5, "hold commands after the release")
        assert all(np.allclose(c.joints, after[0].joints) for c in after), "released: the arm holds"
        refused = clutch(router, "on")
        assert refused.returncode == 1 and "stale_pose" in refused.stdout
    finally:
        wrist.stop()


def test_tracker_to_arm_to_emulated_arm_to_recorder(procs, router, tmp_path):
    """Real processes: tracker -> arm teleop (zenoh backend) -> emulated arm driver -> recorder (14 + 1 layout)."""
    import json

    import pyarrow.parquet as pq

    tracker = procs.cdf("tracker", "--source", "emulated", "--connect", router)
    driver = procs.cdf("emulate", "arm", "--side", "left", "--connect", router)
    # a generous pose timeout: this test is about the data path, not the stale release (tested above)
    teleop = procs.cdf("arm", "--side", "left", "--backend", "zenoh", "--allow-uncalibrated", "--pose-timeout-ms",
                       "1000", "--connect", router)
    for proc in (tracker, driver, teleop):
        wait_for_line(proc, "running", timeout=30)
    wait_until(lambda: clutch(router, "on").returncode == 0, 20, "the clutch to engage")
    out = tmp_path / "ds"
    rec = procs.cdf("record", "--out", str(out), "--fps", "30", "--duration", "3", "--arm-joints", "7",
                    "--connect", router)
    assert rec.wait(60) == 0, rec.stderr.read()
    info = json.loads((out / "meta" / "info.json").read_text())
    state_names = info["features"]["observation.state"]["names"]
    action_names = info["features"]["action"]["names"]
    arm_state = [n for n in state_names if ".arm." in n or ".lift." in n]
    assert len(arm_state) == 15 and len([n for n in action_names if ".arm." in n or ".lift." in n]) == 15, \
        "14 arm joints + 1 lift in observation.state and in action"
    table = pq.read_table(next((out / "data").rglob("*.parquet"))).to_pydict()
    state = np.array(table["observation.state"])
    moving = state[:, state_names.index("left.arm.j0")]
    assert np.ptp(moving) > 1e-3, "the recorded left arm follows the moving wrist"
    lift = state[:, state_names.index("both.lift.position")]
    assert np.allclose(lift, 0.10, atol=1e-3), "the lift holds its home height, recorded once"
