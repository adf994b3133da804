"""Bench helper process: the traffic of one full bimanual rig, synthetic, in its own rig namespace.

    python bench/synthetic_rig.py --namespace rigN --connect EP [--seconds S]

Per side: glove raw/joints/servo at 250 Hz, hand command/state/current at
200 Hz, tracker pose at 100 Hz (the demo's rates
and message sizes), every message tagged with the namespace in `calib_hash`
or `serial` where the schema has a free text field.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from cdf_fabric import messages as m  # noqa: E402
from cdf_fabric.pubsub import Publisher  # noqa: E402
from cdf_fabric.session import add_zenoh_args, open_session, zenoh_config_from_args  # noqa: E402
from cdf_fabric.streams import (  # noqa: E402
    GLOVE_JOINTS,
    GLOVE_RAW,
    GLOVE_SERVO,
    HAND_COMMAND,
    HAND_CURRENT,
    HAND_STATE,
    TRACKER_POSE,
)


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--seconds", type=float, default=1e9)
    add_zenoh_args(p)
    args = p.parse_args()
    cfg = zenoh_config_from_args(args)
    tag = cfg.namespace or "none"
    session = open_session(cfg)
    pubs = []
    for side in ("left", "right"):
        pubs += [
            (250, Publisher(session, GLOVE_JOINTS, GLOVE_JOINTS.key(side)),
             lambda: m.GloveJoints(angles=[0.1] * 20, calib_hash=tag)),
            (250, Publisher(session, GLOVE_RAW, GLOVE_RAW.key(side)), lambda: m.GloveRaw(words=[2048] * 21)),
            (250, Publisher(session, GLOVE_SERVO, GLOVE_SERVO.key(side)),
             lambda: m.GloveServo(position=[0.0] * 5, target=[0.0] * 5, mode=[1] * 5, torque=[300] * 5)),
            (100, Publisher(session, TRACKER_POSE, TRACKER_POSE.key(side)),
             lambda: m.TrackerPose(position=[0.3, 0.2, 1.0], quat=[0, 0, 0, 1], lin_vel=[0] * 3, ang_vel=[0] * 3,
                                   frame="robot_base", valid=True, serial=tag)),
            (200, Publisher(session, HAND_COMMAND, HAND_COMMAND.key(side)),
             lambda: m.HandCommand(hand="ry-h2", target=[0.5] * 6, motor=[2000] * 6)),
            (200, Publisher(session, HAND_STATE, HAND_STATE.key(side)),
             lambda: m.HandState(hand="ry-h2", position=[0.5] * 6, velocity=[0.0] * 6, status=[0] * 6,
                                 pressure=[100] * 6)),
            (200, Publisher(session, HAND_CURRENT, HAND_CURRENT.key(side)),
             lambda: m.HandCurrent(hand="ry-h2", current=[0.1] * 6, force=[0.5] * 6)),
        ]
    print("synthetic rig ready", flush=True)
    t0 = time.monotonic()
    next_due = [t0] * len(pubs)
    while time.monotonic() - t0 < args.seconds:
        now = time.monotonic()
        for i, (hz, pub, make) in enumerate(pubs):
            if now >= next_due[i]:
                pub.put(make())
                next_due[i] += 1.0 / hz
        time.sleep(max(0.0, min(next_due) - time.monotonic()))
    for _, pub, _ in pubs:
        pub.close()
    session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
