"""Two hosts joined by an impaired link, built from network namespaces (needs root).

    operator ns (10.77.0.1) --veth-- link ns [relay: delay, jitter, stalls; tbf] --veth-- robot ns (10.77.0.2)

Loss is random DROP on each host's INPUT chain (`iptables -m statistic`),
never OUTPUT (a DROP there shows UDP senders an EPERM, not a lossy link).
Everything lives inside the three namespaces this creates: deleting them
removes every interface, rule and queue, so the host is left as it was.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import uuid
from dataclasses import dataclass, field

from cdf_fabric.errors import ConfigError

from .profiles import LinkProfile

log = logging.getLogger(__name__)

OPERATOR_IP, ROBOT_IP = "10.77.0.1", "10.77.0.2"


def _run(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run(list(argv), capture_output=True, text=True, timeout=20)


def lab_unavailable() -> str | None:
    """Why a lab cannot be built here (None when it can)."""
    if os.geteuid() != 0:
        return "needs root (network namespaces, iptables, tc)"
    for tool in ("ip", "iptables", "tc", "ethtool"):
        if shutil.which(tool) is None:
            return f"needs {tool} (Debian packages iproute2, iptables, ethtool)"
    return None


@dataclass
class LinkLab:
    """A built lab; use as a context manager (`with LinkLab(profile) as lab:`).

    While it runs, `stalls` holds every stall the relay started (its JSON reports, see netlab.relay);
    after `down`, `relay_counters` is the relay's counters line."""

    profile: LinkProfile
    name: str = field(default_factory=lambda: "cdf" + uuid.uuid4().hex[:6])
    seed: int = 1
    kick_ms: float = 150.0          # length of a stall started by `stall()`
    relay: subprocess.Popen | None = None
    relay_counters: str = ""
    stalls: list[dict] = field(default_factory=list, init=False, repr=False)  # every stall the relay started
    _reader: threading.Thread | None = field(default=None, init=False, repr=False)
    _relay_err: object = field(default=None, init=False, repr=False)       # the relay's stderr (a temp file)

    @property
    def operator(self) -> str:
        return f"{self.name}-op"

    @property
    def robot(self) -> str:
        return f"{self.name}-rb"

    @property
    def link(self) -> str:
        return f"{self.name}-lk"

    def _if(self, tag: str) -> str:
        return f"{self.name}{tag}"          # interface names stay under 15 characters

    def _must(self, *argv: str) -> None:
        result = _run(*argv)
        if result.returncode != 0:
            raise ConfigError(f"network lab: `{' '.join(argv)}` failed: {result.stderr.strip()}")

    def up(self) -> LinkLab:
        reason = lab_unavailable()
        if reason:
            raise ConfigError(f"network lab: {reason}")
        try:
            self._build()
        except BaseException:
            self.down()
            raise
        return self

    def _build(self) -> None:
        op, rb, lk = self.operator, self.robot, self.link
        a, la, lb, b = self._if("a"), self._if("la"), self._if("lb"), self._if("b")
        for ns in (op, rb, lk):
            self._must("ip", "netns", "add", ns)
        self._must("ip", "link", "add", a, "netns", op, "type", "veth", "peer", "name", la, "netns", lk)
        self._must("ip", "link", "add", b, "netns", rb, "type", "veth", "peer", "name", lb, "netns", lk)
        self._must("ip", "-n", op, "addr", "add", f"{OPERATOR_IP}/24", "dev", a)
        self._must("ip", "-n", rb, "addr", "add", f"{ROBOT_IP}/24", "dev", b)
        for ns, dev in ((op, a), (rb, b), (lk, la), (lk, lb)):
            self._must("ip", "-n", ns, "link", "set", dev, "up")
            # the relay forwards real frames: no offloaded checksums or super-frames on the wire
            self._must("ip", "netns", "exec", ns, "ethtool", "-K", dev, "tx", "off", "tso", "off", "gso", "off",
                       "gro", "off")
        for ns in (op, rb, lk):
            self._must("ip", "-n", ns, "link", "set", "lo", "up")
        p = self.profile
        if p.loss_pct > 0:
            for ns, dev in ((op, a), (rb, b)):
                self._must("ip", "netns", "exec", ns, "iptables", "-A", "INPUT", "-i", dev, "-m", "statistic",
                           "--mode", "random", "--probability", f"{p.loss_pct / 100:.6f}", "-j", "DROP")
        if p.rate_mbit > 0:
            burst = max(int(p.rate_mbit * 1e6 / 8 / 250), 3200)      # ~4 ms of the rate, at least two frames
            for dev in (la, lb):
                self._must("ip", "netns", "exec", lk, "tc", "qdisc", "add", "dev", dev, "root", "tbf",
                           "rate", f"{p.rate_mbit}mbit", "burst", str(burst), "latency", "200ms")
        argv = ["ip", "netns", "exec", lk, sys.executable, "-u", "-m", "netlab.relay", la, lb,
                "--delay-ms", str(p.delay_ms), "--jitter-ms", str(p.jitter_ms),
                "--stall-every-s", str(p.stall_every_s), "--stall-ms", str(p.stall_ms), "--kick-ms", str(self.kick_ms),
                "--seed", str(self.seed)]
        if p.reorder:
            argv.append("--reorder")
        # stderr into a file, not a pipe: nobody reads it while the relay runs, and a full pipe would block it
        self._relay_err = tempfile.TemporaryFile(mode="w+")
        self.relay = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=self._relay_err, text=True,
                                      cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        line = self.relay.stdout.readline()
        if "relay running" not in line:
            raise ConfigError(f"network lab: relay did not start: {line}{self._relay_errors()}")
        self._reader = threading.Thread(target=self._read_relay, args=(self.relay.stdout,), daemon=True)
        self._reader.start()

    def _read_relay(self, stdout) -> None:
        """Stall reports as they come; the last line (the counters) when the relay exits."""
        for line in stdout:
            try:
                item = json.loads(line)
            except ValueError:
                continue
            if "stall_ns" in item:
                self.stalls.append(item)
            else:
                self.relay_counters = line.strip()

    def _relay_errors(self) -> str:
        if self._relay_err is None:
            return ""
        self._relay_err.seek(0)
        return self._relay_err.read().strip()

    def profile_stalls_between(self, t0_ns: int, t1_ns: int) -> list[dict]:
        """Stalls the profile itself started (not `stall()`) between two wall-clock times, each one
        that began while the link was flowing (a stall inside another adds no gap of its own)."""
        return [s for s in list(self.stalls)
                if s["cause"] == "profile" and s["new"] and t0_ns <= s["stall_ns"] <= t1_ns]

    def stall(self) -> None:
        """Start one stall of `kick_ms` now (frames held, then released in a burst)."""
        if self.relay is not None:
            self.relay.send_signal(signal.SIGUSR1)

    def cut(self, down: bool = True) -> None:
        """Cut (or restore) the link, as an unplugged cable or a dead access point."""
        self._must("ip", "-n", self.link, "link", "set", self._if("la"), "down" if down else "up")

    def exec_argv(self, host: str, argv: list[str]) -> list[str]:
        """argv that runs inside the operator or robot namespace."""
        ns = {"operator": self.operator, "robot": self.robot}[host]
        return ["ip", "netns", "exec", ns, *argv]

    def down(self) -> None:
        if self.relay is not None:
            if self.relay.poll() is None:
                self.relay.send_signal(signal.SIGTERM)
                try:
                    self.relay.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    self.relay.kill()
                    self.relay.wait()
            if self._reader is not None:
                self._reader.join(timeout=5)        # the counters line is read before stdout closes
            self.relay.stdout.close()
            if self.relay.returncode not in (0, -signal.SIGKILL):
                log.warning("network lab: relay exited %s: %s", self.relay.returncode, self._relay_errors())
            self.relay = None
        if self._relay_err is not None:
            self._relay_err.close()
            self._relay_err = None
        for ns in (self.operator, self.robot, self.link):
            _run("ip", "netns", "del", ns)

    def __enter__(self) -> LinkLab:
        return self.up()

    def __exit__(self, *exc: object) -> None:
        self.down()
