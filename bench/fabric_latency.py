"""Round-trip latency of one Zenoh hop vs a raw UDP socket pair, two processes on loopback.

    python bench/fabric_latency.py [--n 5000] [--size 200]

A "ping" process sends a msgpack payload of --size bytes and waits for the
"pong" process to send it back; repeated --n times after a warm-up.  The same
exchange then runs over a raw UDP socket pair as the floor.  Prints median,
p99 and mean round trip, the one-way estimate (round trip / 2) and the
Zenoh/UDP ratio.  Zenoh sessions are peer to peer on 127.0.0.1, scouting off.
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import threading
import time

import msgpack
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from cdf_fabric.session import ZenohConfig, open_session  # noqa: E402


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def make_payload(size: int) -> bytes:
    base = {"v": 1, "seq": 0, "src_ns": time.time_ns(), "pub_ns": time.time_ns(), "pad": ""}
    pad = size - len(msgpack.packb(base))
    base["pad"] = "x" * max(0, pad - 1)
    payload = msgpack.packb(base)
    return payload


def pong_zenoh(endpoint: str) -> None:
    session = open_session(ZenohConfig(mode="peer", listen=[endpoint]))
    pub = session.declare_publisher("bench/pong", express=True)
    done = threading.Event()

    def on_ping(sample) -> None:
        data = sample.payload.to_bytes()
        if data == b"stop":
            done.set()
            return
        pub.put(data)

    sub = session.declare_subscriber("bench/ping", on_ping)
    print("ready", flush=True)
    done.wait(300)
    sub.undeclare()
    pub.undeclare()
    session.close()


def pong_udp(port: int) -> None:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", port))
    print("ready", flush=True)
    while True:
        data, addr = sock.recvfrom(65536)
        if data == b"stop":
            break
        sock.sendto(data, addr)
    sock.close()


def spawn_pong(kind: str, arg: str) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, __file__, "--role", f"pong-{kind}", "--arg", arg],
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    return proc


def bench_zenoh(n: int, warmup: int, payload: bytes) -> np.ndarray:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    proc = spawn_pong("zenoh", endpoint)
    session = open_session(ZenohConfig(mode="peer", connect=[endpoint]))
    got = threading.Event()
    sub = session.declare_subscriber("bench/pong", lambda s: got.set())
    pub = session.declare_publisher("bench/ping", express=True)
    # wait until the path works both ways
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        got.clear()
        pub.put(payload)
        if got.wait(0.2):
            break
    rtts = []
    for i in range(warmup + n):
        got.clear()
        t0 = time.perf_counter_ns()
        pub.put(payload)
        if not got.wait(2.0):
            raise RuntimeError(f"zenoh pong lost at round {i}")
        if i >= warmup:
            rtts.append(time.perf_counter_ns() - t0)
    pub.put(b"stop")
    proc.wait(10)
    sub.undeclare()
    pub.undeclare()
    session.close()
    return np.asarray(rtts) / 1e6


def bench_udp(n: int, warmup: int, payload: bytes) -> np.ndarray:
    port = free_port(socket.SOCK_DGRAM)
    proc = spawn_pong("udp", str(port))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(2.0)
    rtts = []
    for i in range(warmup + n):
        t0 = time.perf_counter_ns()
        sock.sendto(payload, ("127.0.0.1", port))
        sock.recvfrom(65536)
        if i >= warmup:
            rtts.append(time.perf_counter_ns() - t0)
    sock.sendto(b"stop", ("127.0.0.1", port))
    proc.wait(10)
    sock.close()
    return np.asarray(rtts) / 1e6


def describe(name: str, rtt_ms: np.ndarray) -> dict[str, float]:
    med, p99, mean = (float(np.median(rtt_ms)), float(np.percentile(rtt_ms, 99)), float(rtt_ms.mean()))
    print(f"{name:<6} n={len(rtt_ms)}  round trip median {med:.3f} ms  p99 {p99:.3f} ms  mean {mean:.3f} ms  "
          f"one-way ~ median {med / 2:.3f} ms  p99 {p99 / 2:.3f} ms")
    return {"median": med, "p99": p99}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=5000, help="round trips per transport (default 5000)")
    parser.add_argument("--warmup", type=int, default=200)
    parser.add_argument("--size", type=int, default=200, help="payload bytes (default 200)")
    parser.add_argument("--role", default="main", help=argparse.SUPPRESS)
    parser.add_argument("--arg", default="", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.role == "pong-zenoh":
        pong_zenoh(args.arg)
        return 0
    if args.role == "pong-udp":
        pong_udp(int(args.arg))
        return 0
    payload = make_payload(args.size)
    print(f"payload {len(payload)} bytes msgpack, {args.n} round trips each, 2 processes on 127.0.0.1")
    z = describe("zenoh", bench_zenoh(args.n, args.warmup, payload))
    u = describe("udp", bench_udp(args.n, args.warmup, payload))
    print(f"ratio zenoh/udp: median {z['median'] / u['median']:.2f}x  p99 {z['p99'] / u['p99']:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
