"""A layer-2 relay with delay, jitter and stalls between two interfaces (run inside the link namespace).

`python -m netlab.relay IF_A IF_B --delay-ms D --jitter-ms J [--stall-every-s S --stall-ms M]`
forwards every Ethernet frame received on one interface out of the other
(AF_PACKET, so TCP, UDP and QUIC all see one unbroken link: a TCP proxy would
split the connection and hide loss from TCP). Each frame is released
delay +- jitter after it arrived (uniform); frames of one direction keep their
order unless --reorder. During a stall every frame is held until the stall
ends. SIGUSR1 starts an extra stall of --kick-ms (default --stall-ms) now (for tests). Every
stall is reported as one JSON line on stdout when it starts (`{"stall_ns": wall clock,
"ms": length, "cause": "profile" | "kick", "new": false when the link was already held}`), so
a test can tell its own stalls from the profile's. SIGTERM prints the counters as one JSON line
and exits. Loss and bandwidth are not
done here (iptables statistic and tc tbf do them in the kernel).
"""

from __future__ import annotations

import argparse
import heapq
import json
import random
import select
import signal
import socket
import sys
import time

ETH_P_ALL = 0x0003
MAX_FRAME = 65536


class Relay:
    """Two AF_PACKET sockets and a release queue per direction."""

    def __init__(self, if_a: str, if_b: str, delay_ms: float, jitter_ms: float, stall_every_s: float,
                 stall_ms: float, reorder: bool, seed: int):
        self.socks = []
        for name in (if_a, if_b):
            s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL))
            s.bind((name, 0))
            s.setblocking(False)
            self.socks.append(s)
        self.delay, self.jitter = delay_ms / 1e3, jitter_ms / 1e3
        self.stall_every, self.stall_len = stall_every_s, stall_ms / 1e3
        self.reorder = reorder
        self.rng = random.Random(seed)
        self.queue: list[tuple[float, int, int, bytes]] = []     # (release time, order, out socket index, frame)
        self.last_release = [0.0, 0.0]
        self.order = 0
        self.stall_until = 0.0
        self.stall_events: list[dict] = []      # started, not yet printed (a signal handler must not print)
        self.next_stall = self._schedule_stall(time.monotonic())
        self.counters = {"frames": 0, "bytes": 0, "stalls": 0, "send_errors": 0, "receive_errors": 0, "max_queue": 0}
        self.running = True

    def _schedule_stall(self, now: float) -> float:
        if self.stall_every <= 0:
            return float("inf")
        return now + self.stall_every * self.rng.uniform(0.8, 1.2)

    def stall_now(self, length_s: float | None = None, cause: str = "profile") -> None:
        """Hold every frame from now for `length_s` (default the profile's stall); recorded for `report_stalls`.
        Called from the SIGUSR1 handler too, so it only records: printing there could re-enter print."""
        now = time.monotonic()
        length = self.stall_len if length_s is None else length_s
        self.stall_events.append({"stall_ns": time.time_ns(), "ms": round(length * 1e3, 3), "cause": cause,
                                  "new": now >= self.stall_until})
        self.stall_until = max(self.stall_until, now + length)
        self.counters["stalls"] += 1

    def report_stalls(self) -> None:
        """Print each stall started since the last call as one JSON line (the module docstring's format)."""
        while self.stall_events:
            print(json.dumps(self.stall_events.pop(0)), flush=True)

    def _receive(self, index: int, now: float) -> None:
        sock = self.socks[index]
        while True:
            try:
                frame, addr = sock.recvfrom(MAX_FRAME)
            except BlockingIOError:
                return
            except OSError:          # ENETDOWN while the link is cut: keep relaying once it is back
                self.counters["receive_errors"] += 1
                return
            if addr[2] == socket.PACKET_OUTGOING:        # our own sends, seen on the way out
                continue
            out = 1 - index
            release = now + max(0.0, self.delay + self.rng.uniform(-self.jitter, self.jitter))
            if not self.reorder:
                release = max(release, self.last_release[out])
            release = max(release, self.stall_until)
            self.last_release[out] = release
            self.order += 1
            heapq.heappush(self.queue, (release, self.order, out, frame))
            self.counters["frames"] += 1
            self.counters["bytes"] += len(frame)
            self.counters["max_queue"] = max(self.counters["max_queue"], len(self.queue))

    def _release(self, now: float) -> None:
        while self.queue and self.queue[0][0] <= now and now >= self.stall_until:
            _, _, out, frame = heapq.heappop(self.queue)
            try:
                self.socks[out].send(frame)
            except OSError:
                self.counters["send_errors"] += 1

    def run(self) -> None:
        while self.running:
            now = time.monotonic()
            if now >= self.next_stall:
                self.stall_now()
                self.next_stall = self._schedule_stall(now)
            due = max(self.queue[0][0], self.stall_until) if self.queue else now + 0.05
            timeout = min(max(0.0, due - now), 0.05, max(0.0, self.next_stall - now))
            ready, _, _ = select.select(self.socks, [], [], timeout)
            now = time.monotonic()
            for sock in ready:
                self._receive(self.socks.index(sock), now)
            self._release(now)
            self.report_stalls()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m netlab.relay", description=__doc__.splitlines()[0])
    p.add_argument("if_a")
    p.add_argument("if_b")
    p.add_argument("--delay-ms", type=float, default=0.0)
    p.add_argument("--jitter-ms", type=float, default=0.0)
    p.add_argument("--stall-every-s", type=float, default=0.0)
    p.add_argument("--stall-ms", type=float, default=0.0)
    p.add_argument("--kick-ms", type=float, default=None, help="length of a SIGUSR1 stall (default --stall-ms)")
    p.add_argument("--reorder", action="store_true")
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args(argv)
    relay = Relay(args.if_a, args.if_b, args.delay_ms, args.jitter_ms, args.stall_every_s, args.stall_ms,
                  args.reorder, args.seed)

    def stop(signum, frame):
        relay.running = False

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    kick = None if args.kick_ms is None else args.kick_ms / 1e3
    signal.signal(signal.SIGUSR1, lambda s, f: relay.stall_now(kick, cause="kick"))
    print("relay running", flush=True)
    relay.run()
    print(json.dumps(relay.counters), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
