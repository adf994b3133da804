"""What a flood on one key costs a subscriber, with the flood guard on and off (cdf_fabric/flood.py).

    python bench/flood.py [--samples 20000] [--repeats 3]

A router and the receiving Subscription run in this process; a second
process floods `glove/left/joints` with --samples valid GloveJoints payloads
as fast as Zenoh takes them (congestion control BLOCK, so all arrive) while
a 200 Hz stream runs on `glove/right/joints`.  Blocks alternate guard on /
off, --repeats times each.  Printed per block and as median (min..max) over
the blocks: the receiver's CPU per flood sample (process CPU time during the
flood / samples received), the share of the flood that was decoded, and the
200 Hz stream's latency (publish -> handler) median and p99 during the
flood.  The ratio compares the receiver's CPU per flood sample with the
guard on against off, in the same run.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import threading
import time

import numpy as np
import zenoh

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from bench.fabric_latency import free_port  # noqa: E402
from cdf_fabric.flood import FloodLimit  # noqa: E402
from cdf_fabric.messages import GloveJoints  # noqa: E402
from cdf_fabric.pubsub import Publisher, Subscription  # noqa: E402
from cdf_fabric.session import ZenohConfig, open_session  # noqa: E402
from cdf_fabric.streams import GLOVE_JOINTS  # noqa: E402


def flood(endpoint: str, samples: int) -> None:
    """The flooding client: a 200 Hz good stream on the right key, `samples` as fast as possible on the left."""
    session = open_session(ZenohConfig(connect=[endpoint]))
    raw = session.declare_publisher("glove/left/joints", congestion_control=zenoh.CongestionControl.BLOCK)
    good = Publisher(session, GLOVE_JOINTS, "glove/right/joints")
    payload = GloveJoints(angles=[0.0] * 20, calib_hash="", seq=1, src_ns=1, pub_ns=1).encode()
    stop = threading.Event()

    def steady() -> None:
        while not stop.wait(0.005):
            good.put(GloveJoints(angles=[0.1] * 20, calib_hash=""))

    ticker = threading.Thread(target=steady, daemon=True)
    ticker.start()
    sys.stdin.readline()                   # "go": the receiver sees the steady stream, so it is routed
    for _ in range(samples):
        raw.put(payload)
    print("done", flush=True)
    sys.stdin.readline()
    stop.set()
    ticker.join()
    good.close()
    raw.undeclare()
    session.close()


def block(endpoint: str, samples: int, guard: bool) -> dict:
    session = open_session(ZenohConfig(connect=[endpoint]))
    lat_ms: list[float] = []
    limit = FloodLimit() if guard else None
    flooded = Subscription(session, "glove/left/joints", lambda m, k, t: None, spec=GLOVE_JOINTS, flood=limit)
    steady = Subscription(session, "glove/right/joints", lambda m, k, t: lat_ms.append((t - m.pub_ns) / 1e6),
                          spec=GLOVE_JOINTS, flood=limit)
    child = subprocess.Popen([sys.executable, __file__, "--flood", endpoint, "--samples", str(samples)],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 20
        while not lat_ms and time.monotonic() < deadline:     # routed once the steady stream arrives
            time.sleep(0.01)
        child.stdin.write("go\n")
        child.stdin.flush()
        cpu0, received0 = time.process_time(), flooded.received
        lat_ms.clear()
        child.stdout.readline()                              # "done": every flood sample is sent
        while flooded.received - received0 < samples and time.monotonic() < deadline + 60:
            time.sleep(0.01)
        cpu = time.process_time() - cpu0
        got = flooded.received - received0
        during = list(lat_ms)
        child.stdin.write("end\n")
        child.stdin.flush()
        child.wait(20)
    finally:
        if child.poll() is None:
            child.kill()
        flooded.close()
        steady.close()
        session.close()
    decoded = got - flooded.drops.by_reason["flood"]
    return {"cpu_us": cpu / max(got, 1) * 1e6, "decoded": decoded / max(got, 1), "received": got,
            "steady_med": float(np.median(during)) if during else float("nan"),
            "steady_p99": float(np.percentile(during, 99)) if during else float("nan"), "steady_n": len(during)}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--samples", type=int, default=20000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--flood", metavar="ENDPOINT", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.flood:
        flood(args.flood, args.samples)
        return 0
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = open_session(ZenohConfig(mode="router", listen=[endpoint]))
    results: dict[bool, list[dict]] = {True: [], False: []}
    try:
        for _ in range(args.repeats):
            for guard in (True, False):
                r = block(endpoint, args.samples, guard)
                results[guard].append(r)
                print(f"guard {'on ' if guard else 'off'}: {r['cpu_us']:6.1f} us CPU per flood sample, "
                      f"{r['decoded'] * 100:5.1f} % decoded of {r['received']}; 200 Hz stream during the flood "
                      f"median {r['steady_med']:.2f} ms p99 {r['steady_p99']:.2f} ms ({r['steady_n']} samples)",
                      flush=True)
    finally:
        router.close()

    def spread(guard: bool, name: str) -> str:
        xs = [r[name] for r in results[guard]]
        return f"{statistics.median(xs):.2f} ({min(xs):.2f}..{max(xs):.2f})"

    print(f"\n{args.samples} flood samples per block, {args.repeats} blocks each, interleaved; median (min..max):")
    for guard in (True, False):
        print(f"  guard {'on ' if guard else 'off'}  CPU per flood sample {spread(guard, 'cpu_us')} us   "
              f"200 Hz stream p99 {spread(guard, 'steady_p99')} ms")
    on = statistics.median(r["cpu_us"] for r in results[True])
    off = statistics.median(r["cpu_us"] for r in results[False])
    print(f"  ratio: receiver CPU per flood sample, guard on / guard off = {on / off:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
