"""Shared fixtures: free loopback ports, `cdf` subprocesses, leak checks.

Everything binds 127.0.0.1 with multicast scouting off (the fabric default).
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PY = sys.executable


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def endpoint(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


class Procs:
    """Starts child processes; at teardown stops those still running and reports any that leak.

    A child still running when the test ends gets SIGTERM (every `cdf` node
    and emulator exits on it).  It leaks if it still runs 20 s later (a bound
    generous enough for a loaded 2-core machine) and needs SIGKILL, or if it
    leaves processes of its own behind (orphans): both fail the test.
    """

    def __init__(self, term_timeout_s: float = 20.0) -> None:
        self.children: list[subprocess.Popen] = []
        self.term_timeout_s = term_timeout_s

    def start(self, args: list[str], **kw) -> subprocess.Popen:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        env.update(kw.pop("env", {}))
        proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                cwd=REPO, env=env, **kw)
        self.children.append(proc)
        return proc

    def cdf(self, *args: str, **kw) -> subprocess.Popen:
        return self.start([PY, "-m", "cdf_cli", *args], **kw)

    def helper(self, name: str, *args: str, **kw) -> subprocess.Popen:
        return self.start([PY, str(REPO / "tests" / "helpers" / f"{name}.py"), *args], **kw)

    def cleanup(self) -> list[str]:
        """Stop every child; the descriptions of those that leaked (needed SIGKILL, or left orphans).

        Routers stop after every other child, as a supervisor stops a rig (reverse start order):
        nodes close their sessions while their router still answers.  A child that ignores SIGTERM
        gets SIGABRT first, so its threads' stacks (faulthandler, enabled by `cdf`) are in the report.
        """
        import psutil

        leaked = []
        descendants: list[psutil.Process] = []
        tails: dict[int, bytearray] = {}
        for proc in self.children:
            if proc.poll() is None:
                try:
                    descendants += psutil.Process(proc.pid).children(recursive=True)
                except psutil.NoSuchProcess:
                    pass
                tails[proc.pid] = bytearray()
                for stream in (proc.stdout, proc.stderr):   # a child blocked on a full pipe cannot exit
                    if stream:
                        sink = tails[proc.pid] if stream is proc.stderr else None
                        threading.Thread(target=_drain, args=(stream.fileno(), sink), daemon=True).start()
        routers = [p for p in self.children if "router" in map(str, p.args[3:4])]
        for wave in ([p for p in self.children if p not in routers], routers):
            for proc in wave:
                if proc.poll() is None:
                    proc.send_signal(signal.SIGTERM)
            for proc in wave:
                try:
                    proc.wait(timeout=self.term_timeout_s)
                except subprocess.TimeoutExpired:
                    proc.send_signal(signal.SIGABRT)          # faulthandler prints every thread's stack
                    try:
                        proc.wait(timeout=5)
                    except subprocess.TimeoutExpired:
                        proc.kill()
                        proc.wait()
                    stacks = bytes(tails.get(proc.pid, b"")[-3000:]).decode(errors="replace")
                    leaked.append(f"ignored SIGTERM: {' '.join(map(str, proc.args))}; stderr tail: {stacks}")
        for proc in self.children:
            for stream in (proc.stdout, proc.stderr):
                if stream:
                    stream.close()
        _, alive = psutil.wait_procs(descendants, timeout=self.term_timeout_s)
        for orphan in alive:
            try:
                leaked.append(f"orphan left running: pid {orphan.pid} {' '.join(orphan.cmdline()[:6])}")
                orphan.kill()
            except psutil.Error:
                pass
        return leaked


def _drain(fd: int, keep: bytearray | None = None) -> None:
    """Read a child's output until it closes (the test no longer reads it); `keep` collects it."""
    try:
        while chunk := os.read(fd, 65536):
            if keep is not None:
                keep += chunk
    except OSError:
        pass


@pytest.fixture
def procs() -> Iterator[Procs]:
    p = Procs()
    yield p
    leaked = p.cleanup()
    assert not leaked, f"test leaked child processes: {leaked}"


@pytest.fixture
def router(procs: Procs) -> Iterator[str]:
    """A `cdf router` process on a free loopback port; yields its endpoint."""
    ep = endpoint(free_port())
    proc = procs.cdf("router", "--listen", ep)
    wait_for_line(proc, "listening")
    yield ep


def wait_for_line(proc: subprocess.Popen, needle: str, timeout: float = 30.0) -> str:
    """Read proc's stdout until a line contains needle; fail with its stderr otherwise."""
    deadline = time.monotonic() + timeout
    lines: list[str] = []

    def reader() -> None:
        for line in proc.stdout:
            lines.append(line)
            if needle in line:
                return

    t = threading.Thread(target=reader, daemon=True)
    t.start()
    t.join(max(0.0, deadline - time.monotonic()))
    for line in lines:
        if needle in line:
            return line
    if proc.poll() is not None:
        err = proc.stderr.read() if proc.stderr else "".join(lines)
        raise AssertionError(f"process exited {proc.returncode} before {needle!r}: {err}")
    raise AssertionError(f"no '{needle}' within {timeout} s; got {lines!r}")


def json_lines(text: str) -> list[dict]:
    return [json.loads(line) for line in text.splitlines() if line.strip().startswith("{")]


@pytest.fixture(autouse=True, scope="session")
def heartbeat_dir(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """Every node of the test run (and its children) writes heartbeats into a private directory."""
    path = tmp_path_factory.mktemp("heartbeats")
    old = os.environ.get("CDF_HEARTBEAT_DIR")
    os.environ["CDF_HEARTBEAT_DIR"] = str(path)
    yield path
    if old is None:
        os.environ.pop("CDF_HEARTBEAT_DIR", None)
    else:
        os.environ["CDF_HEARTBEAT_DIR"] = old


@pytest.fixture(autouse=True)
def no_thread_leaks() -> Iterator[None]:
    """Fail a test that leaves non-daemon threads running."""
    before = {t.ident for t in threading.enumerate()}
    yield
    leaked = [t for t in threading.enumerate()
              if t.ident not in before and t.is_alive() and not t.daemon]
    assert not leaked, f"test leaked threads: {leaked}"


@pytest.fixture
def zsession():
    """Factory of in-test Zenoh sessions (client of a router by default); all closed at teardown."""
    from cdf_fabric.session import ZenohConfig, open_session

    sessions = []

    def make(connect: str | None = None, mode: str = "client", listen: str | None = None, namespace: str = ""):
        cfg = ZenohConfig(mode=mode, connect=[connect] if connect else [], listen=[listen] if listen else [],
                          namespace=namespace)
        s = open_session(cfg)
        sessions.append(s)
        return s

    yield make
    for s in sessions:
        s.close()


@pytest.fixture
def fabric(zsession):
    """Factory of client sessions of a private in-test router session on a free loopback port."""
    ep = endpoint(free_port())
    zsession(mode="router", listen=ep)
    return lambda: zsession(ep)


from .helpers.glove import flat_board  # noqa: E402,F401  (fixture shared by the glove tests)
