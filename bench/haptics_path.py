"""Hand current -> haptics command latency through a real haptics process.

    python bench/haptics_path.py [--changes 400]

Processes on loopback: router and `cdf haptics --side left`.  This script
publishes hand/left/current at 200 Hz and steps the index current between
0 and 20 mA (about 0.3 N: Table I waveform 1) every 100 ms, so the command
level changes about twice per 100 ms.  For each command that changes the
index level, latency = arrival here - the src_ns it carries (= when the hand
message that caused it was published here): two fabric hops, the haptics
inbox and the policy.  Prints median and p99 over the changes, and the
service's own inbox delay (time from its Zenoh callback to its worker) from
its status, when it reports one.
"""

from __future__ import annotations

import argparse
import threading
import time

import numpy as np
from rig import Rig  # noqa: I001

from cdf_fabric.messages import HandCurrent
from cdf_fabric.pubsub import Publisher, Subscription
from cdf_fabric.session import ZenohConfig, open_session
from cdf_fabric.streams import HAND_CURRENT, HAPTICS_COMMAND, NODE_STATUS


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--changes", type=int, default=400, help="level changes to measure (>= 200)")
    args = parser.parse_args()
    rig = Rig()
    latencies: list[float] = []
    status: dict[str, dict] = {}
    last_level = [-1]
    try:
        rig.router()
        rig.start("haptics", "--side", "left", "--connect", rig.endpoint, ready="running")
        session = open_session(ZenohConfig(connect=[rig.endpoint]))

        def on_command(msg, key, recv_ns):
            if msg.released:
                return
            if last_level[0] >= 0 and msg.level[1] != last_level[0]:
                latencies.append((recv_ns - msg.src_ns) / 1e6)
            last_level[0] = msg.level[1]

        def on_status(msg, key, recv_ns):
            status["stats"] = dict(msg.stats)

        subs = [Subscription(session, "haptics/left/command", on_command, spec=HAPTICS_COMMAND),
                Subscription(session, "haptics/left/status", on_status, spec=NODE_STATUS)]
        pub = Publisher(session, HAND_CURRENT, "hand/left/current")
        stop = threading.Event()

        def talk() -> None:
            t0 = time.monotonic()
            while not stop.wait(0.005):
                on = int((time.monotonic() - t0) / 0.1) % 2 == 1
                current = [0.0, 0.0, 0.02 if on else 0.0, 0.0, 0.0, 0.0]
                pub.put(HandCurrent(hand="ry-h2", current=current, force=[c / 0.065 for c in current]))

        talker = threading.Thread(target=talk)
        talker.start()
        deadline = time.monotonic() + args.changes * 0.1 + 30
        while len(latencies) < args.changes and time.monotonic() < deadline:
            time.sleep(0.2)
        time.sleep(1.2)                       # one more status period for the service's own figures
        stop.set()
        talker.join()
        for sub in subs:
            sub.close()
        pub.close()
        session.close()
    finally:
        rig.close()
    arr = np.asarray(latencies)
    if len(arr) < 200:
        print(f"only {len(arr)} changes measured (need >= 200)")
        return 1
    print(f"hand current -> haptics command (level change): median {np.median(arr):.2f} ms  "
          f"p99 {np.percentile(arr, 99):.2f} ms  (n={len(arr)})")
    stats = status.get("stats", {})
    if "inbox_delay_p50_us" in stats:
        print(f"haptics inbox delay (callback -> worker): median {stats['inbox_delay_p50_us']:.0f} us  "
              f"p99 {stats['inbox_delay_p99_us']:.0f} us  (last 2000 inputs)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
