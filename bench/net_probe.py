"""Bench helper process: subscribes to stream keys and reports receive - src_ns latency per key as JSON.

Hand commands sent while the bridge holds (`holding`) and arm commands while the clutch is
released (`engaged` false) are counted apart, never as latency.

    python bench/net_probe.py --connect EP KEY [KEY ...]      (SIGTERM prints the summary line)

With --check-namespace TAG it also counts messages whose `calib_hash` (the
synthetic rigs' tag field) is not TAG: cross-talk between rig namespaces.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
from collections import deque

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from cdf_fabric.pubsub import Subscription  # noqa: E402
from cdf_fabric.session import add_zenoh_args, open_session, zenoh_config_from_args  # noqa: E402
from cdf_fabric.stop_signals import stop_on_signals  # noqa: E402
from cdf_fabric.streams import stream_for_key  # noqa: E402


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("keys", nargs="+")
    p.add_argument("--check-tag", default=None)
    add_zenoh_args(p)
    args = p.parse_args()
    cfg = zenoh_config_from_args(args)
    lat: dict[str, list[float]] = {k: [] for k in args.keys}
    arrivals: dict[str, list[int]] = {k: [] for k in args.keys}
    foreign = [0]
    held: dict[str, int] = {}
    lock = threading.Lock()
    session = open_session(cfg)
    subs = []
    # an engaged arm command carries the wrist pose's time only when a pose arrived for it (its 50 Hz
    # holds carry their own): count as latency only those whose src_ns is a pose's seen here
    pose_times: deque[int] = deque(maxlen=5000)
    pose_set: set[int] = set()

    def on_pose(msg, k, recv_ns):
        with lock:
            if len(pose_times) == pose_times.maxlen:
                pose_set.discard(pose_times[0])
            pose_times.append(msg.src_ns)
            pose_set.add(msg.src_ns)

    for key in args.keys:
        if key.startswith("arm/"):
            pose_key = f"tracker/{key.split('/')[1]}/pose"
            subs.append(Subscription(session, pose_key, on_pose, spec=stream_for_key(pose_key)))
            break
    for key in args.keys:
        spec = stream_for_key(key)

        def on_msg(msg, k, recv_ns, key=key):
            # a held hand command, or an arm command with the clutch released, carries no fresh sample's time
            if getattr(msg, "holding", False) or getattr(msg, "engaged", True) is False \
                    or (key.startswith("arm/") and msg.src_ns not in pose_set):
                with lock:
                    held[key] = held.get(key, 0) + 1
                return
            with lock:
                lat[key].append((recv_ns - msg.src_ns) / 1e6)
                arrivals[key].append(recv_ns)
                if args.check_tag is not None and getattr(msg, "calib_hash", args.check_tag) != args.check_tag:
                    foreign[0] += 1

        subs.append(Subscription(session, key, on_msg, spec=spec))
    print("probe ready", flush=True)
    done = threading.Event()
    stop_on_signals(done)
    done.wait()
    for sub in subs:
        sub.close()
    session.close()
    with lock:
        out = {"latency_ms": lat, "arrivals_ns": arrivals, "foreign": foreign[0], "held": held,
               "t_end_ns": time.time_ns()}
    print(json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
