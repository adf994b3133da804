"""A private Docker engine for one test: started by hand, stopped and cleaned up after.

Debian's `dockerd` (package docker.io) with the overlay2 driver, its own data root,
exec root, pid file and unix socket under the test's folder, so it shares nothing
with any other engine on the machine.  `dockerd` changes the host: iptables chains
(DOCKER*, in the filter and nat tables), the FORWARD policy (DROP), ip forwarding,
the docker0 bridge and one br-* bridge per compose network.  `HostState` snapshots
exactly those before the start; `Engine.stop()` removes what the engine added and
restores the rest, and the test compares the snapshot with the state after.
"""

from __future__ import annotations

import fcntl
import os
import shutil
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

HOST_LOCK = "/tmp/cdf-test-docker-engine.lock"   # one private engine at a time on a machine


class EngineUnavailable(RuntimeError):
    """No engine can be started here (the reason is the message)."""


def _run(*args: str, check: bool = False, timeout: float = 30) -> subprocess.CompletedProcess:
    return subprocess.run(list(args), capture_output=True, text=True, timeout=timeout, check=check)


def _bridges() -> set[str]:
    out = _run("ip", "-o", "link", "show", "type", "bridge").stdout
    return {line.split(":")[1].strip().split("@")[0] for line in out.splitlines() if ":" in line}


@dataclass(frozen=True)
class HostState:
    """What dockerd changes on the host."""

    rules: tuple[tuple[str, tuple[str, ...]], ...]     # (table, iptables -S lines)
    bridges: frozenset[str]
    ip_forward: str

    @classmethod
    def read(cls) -> HostState:
        rules = tuple((t, tuple(_run("iptables", "-t", t, "-S").stdout.splitlines())) for t in ("filter", "nat"))
        return cls(rules, frozenset(_bridges()), Path("/proc/sys/net/ipv4/ip_forward").read_text().strip())

    def policies(self) -> dict[tuple[str, str], str]:
        return {(t, line.split()[1]): line.split()[2] for t, lines in self.rules for line in lines
                if line.startswith("-P ")}


def restore_host(before: HostState) -> None:
    """Remove dockerd's iptables rules, chains and bridges; put policies and ip forwarding back."""
    before_rules = dict(before.rules)
    for table in ("filter", "nat"):
        lines = _run("iptables", "-t", table, "-S").stdout.splitlines()
        for line in lines:                # rules added to built-in chains for docker0, br-* or DOCKER*
            words = line.split()
            if line.startswith("-A ") and not words[1].startswith("DOCKER") and line not in before_rules[table] \
                    and any(w.startswith(("DOCKER", "docker0", "br-")) for w in words):
                _run("iptables", "-t", table, "-D", *words[1:])
        chains = [line.split()[1] for line in lines if line.startswith("-N ") and line.split()[1].startswith("DOCKER")]
        for chain in chains:
            _run("iptables", "-t", table, "-F", chain)
        for chain in chains:
            _run("iptables", "-t", table, "-X", chain)
    for (table, chain), policy in before.policies().items():
        _run("iptables", "-t", table, "-P", chain, policy)
    for bridge in _bridges() - before.bridges:
        if bridge == "docker0" or bridge.startswith("br-"):
            _run("ip", "link", "delete", bridge)
    Path("/proc/sys/net/ipv4/ip_forward").write_text(before.ip_forward + "\n")


class Engine:
    """`dockerd` on a private socket; `docker(...)` and `compose(...)` talk to it."""

    def __init__(self, root: Path):
        self.root = root
        self.sock = root / "docker.sock"
        self.env = {**os.environ, "DOCKER_HOST": f"unix://{self.sock}", "COMPOSE_DOCKER_CLI_BUILD": "0",
                    "DOCKER_BUILDKIT": "0"}
        self.proc: subprocess.Popen | None = None
        self.before: HostState | None = None
        self._lock = None
        self.log = root / "dockerd.log"

    def start(self, timeout_s: float = 60.0) -> float:
        """Start dockerd; returns the seconds it took. Raises EngineUnavailable with the reason."""
        for tool in ("dockerd", "docker-compose", "iptables", "ip"):
            if shutil.which(tool) is None:
                raise EngineUnavailable(f"{tool} not installed (Debian packages docker.io, docker-compose, iptables)")
        if os.geteuid() != 0:
            raise EngineUnavailable("dockerd needs root")
        self._lock = open(HOST_LOCK, "w")
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock.close()
            self._lock = None
            raise EngineUnavailable("another test's private Docker engine is running on this machine") from None
        self.before = HostState.read()
        t0 = time.monotonic()
        self.root.mkdir(parents=True, exist_ok=True)
        self.proc = subprocess.Popen(
            ["dockerd", "--storage-driver", "overlay2", "--data-root", str(self.root / "data"),
             "--exec-root", str(self.root / "exec"), "--pidfile", str(self.root / "docker.pid"),
             "-H", f"unix://{self.sock}"],
            stdout=self.log.open("w"), stderr=subprocess.STDOUT, start_new_session=True)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                tail = self.log.read_text()[-1500:]
                self.stop()
                raise EngineUnavailable(f"dockerd exited {self.proc.returncode}: {tail}")
            try:
                if self.docker("version", check=False, timeout=10).returncode == 0:
                    return time.monotonic() - t0
            except subprocess.TimeoutExpired:
                pass             # the socket exists before the API answers
            time.sleep(0.2)      # polling the engine's socket until it answers (bounded by the deadline)
        self.stop()
        raise EngineUnavailable(f"dockerd did not answer within {timeout_s:.0f} s: {self.log.read_text()[-1500:]}")

    def docker(self, *args: str, check: bool = True, timeout: float = 120) -> subprocess.CompletedProcess:
        exe = "/usr/bin/docker" if Path("/usr/bin/docker").exists() else "docker"   # Debian's client matches dockerd
        result = subprocess.run([exe, "-H", f"unix://{self.sock}", *args], capture_output=True, text=True,
                                timeout=timeout, env=self.env)
        if check and result.returncode != 0:
            raise AssertionError(f"docker {' '.join(args)} exited {result.returncode}: {result.stderr[-3000:]}")
        return result

    def stop(self) -> None:
        """Stop dockerd (SIGTERM, then SIGKILL), undo its host changes, delete its data root."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(10)
        if self.before is not None:
            restore_host(self.before)
        for mounted in (self.root / "data", self.root / "exec"):    # dockerd bind-mounts its own roots
            if mounted.exists() and os.path.ismount(mounted):
                _run("umount", "-R", str(mounted), timeout=30)
        shutil.rmtree(self.root, ignore_errors=True)
        if self._lock is not None:
            self._lock.close()
            self._lock = None
