"""The launch supervisor with real processes: hung children restarted, crash loops given up, fail-fast start."""

from __future__ import annotations

import io
import json
import os
import signal
import socket
import subprocess
import sys
import threading

import pytest

from cdf_cli.launch.supervisor import ChildSpec, StartupError, Supervisor, SupervisorConfig, cdf_argv
from cdf_fabric.errors import ConfigError
from cdf_fabric.heartbeat import heartbeat_path, read_age_s
from cdf_fabric.node import NodeIdentity

from .conftest import endpoint, free_port
from .helpers.procs import kill_tree
from .helpers.wait import wait_until


class Out(io.StringIO):
    """A thread-safe text sink the test can wait on."""

    def __init__(self) -> None:
        super().__init__()
        self.lock = threading.Lock()

    def write(self, s: str) -> int:
        with self.lock:
            return super().write(s)

    def text(self) -> str:
        with self.lock:
            return self.getvalue()


@pytest.fixture
def supervisor_factory():
    made: list[Supervisor] = []

    def make(**cfg) -> tuple[Supervisor, Out]:
        out = Out()
        sup = Supervisor(out=out, config=SupervisorConfig(**cfg), quiet=True)
        made.append(sup)
        return sup, out

    yield make
    for sup in made:
        sup.stop()


def test_sigstopped_node_is_killed_and_restarted(supervisor_factory) -> None:
    """A router (event-driven node) frozen with SIGSTOP stops beating: the supervisor restarts it."""
    sup, out = supervisor_factory(hang_timeout_s=2.0, initial_backoff_s=0.1)
    ep = endpoint(free_port())
    hb = heartbeat_path(NodeIdentity("router", "both"), "")
    child = sup.start(ChildSpec("router", cdf_argv("router", "--listen", ep), ready="listening", heartbeat=hb))
    first = child.proc
    wait_until(lambda: (age := read_age_s(hb)) is not None and age < 0.3, 10, "router heartbeat")
    os.kill(first.pid, signal.SIGSTOP)
    wait_until(lambda: child.restarts >= 1 and child.proc is not None and child.proc is not first, 20,
               "restart of the stopped router")
    assert first.wait(5) == -signal.SIGKILL
    # the restart is reported once the new run is up (after child.proc is set)
    wait_until(lambda: "router: restarted (restart 1)" in out.text(), 20, "the restart to be reported",
               detail=out.text)
    text = out.text()
    assert "[supervisor] router: heartbeat stopped" in text and "(hung): killing it" in text, text
    assert child.hangs == 1
    # the new run beats again
    wait_until(lambda: child.ready.is_set() and read_age_s(hb) < 0.3, 20, "restarted router to beat")


def test_child_crashing_in_a_loop_is_given_up_with_the_reason(supervisor_factory) -> None:
    sup, out = supervisor_factory(initial_backoff_s=0.05, crash_limit=3, crash_window_s=30.0)
    argv = [sys.executable, "-c", "import sys; print('cdf thing: error: port /dev/nothing missing'); sys.exit(3)"]
    child = sup.start(ChildSpec("crasher", argv))
    wait_until(lambda: child.given_up, 20, "supervisor to give up")
    assert child.restarts == 2 and child.exit_codes == [3, 3, 3]
    assert child.proc is None
    reason = sup.given_up()["crasher"]
    assert "ended 3 times in 30 s (crash limit 3)" in reason
    assert "port /dev/nothing missing" in reason          # the child's own last error
    text = out.text()
    assert text.count("restarting in") == 2 and "giving up: not restarting it" in text, text


def test_child_failing_at_startup_is_reported_at_once_with_its_error(supervisor_factory) -> None:
    sup, _ = supervisor_factory(ready_timeout_s=60.0)
    argv = [sys.executable, "-c", "import sys; print('cdf router: error: port 7447 already in use'); sys.exit(2)"]
    with pytest.raises(StartupError) as err:
        sup.start(ChildSpec("router", argv, ready="listening"))
    text = str(err.value)
    # the exit path, not the 60 s ready timeout, reported it
    assert "router failed at startup (exit code 2)" in text and "port 7447 already in use" in text


def test_a_child_may_have_its_own_ready_time(supervisor_factory) -> None:
    sup, _ = supervisor_factory(ready_timeout_s=0.5)
    # ready after 1.5 s: longer than the supervisor's 0.5 s, within the child's own 30 s
    slow = [sys.executable, "-c", "import time; time.sleep(1.5); print('ready', flush=True); time.sleep(60)"]
    sup.start(ChildSpec("slow-camera", slow, ready="ready", ready_timeout_s=30.0))
    with pytest.raises(StartupError, match="did not become ready in 0 s|did not become ready in 1 s"):
        sup.start(ChildSpec("slow-other", slow, ready="ready"))


def test_config_is_validated() -> None:
    with pytest.raises(ConfigError, match="crash_limit"):
        SupervisorConfig(crash_limit=0)
    with pytest.raises(ConfigError, match="hang_timeout_s"):
        SupervisorConfig(hang_timeout_s=-1)


def test_demo_on_a_port_in_use_fails_fast_with_the_routers_error(tmp_path) -> None:
    port = free_port()
    with socket.socket() as busy:
        busy.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 0)
        busy.bind(("127.0.0.1", port))
        busy.listen()
        run = subprocess.run([sys.executable, "-m", "cdf_cli", "demo", "--duration", "5", "--listen", endpoint(port),
                              "--save", str(tmp_path / "d.rrd")], capture_output=True, text=True, timeout=120)
    assert run.returncode == 1, run.stdout[-2000:] + run.stderr[-2000:]
    assert "cdf demo: router failed at startup (exit code 2)" in run.stdout, run.stdout[-2000:]
    assert "cannot open a router session" in run.stdout
    assert "did not become ready" not in run.stdout and "Traceback" not in run.stdout + run.stderr


def test_demo_reports_a_crash_and_its_restart_while_running(tmp_path) -> None:
    """A bridge killed while the demo runs is reported live and restarted; SIGTERM then stops every
    process, orphaning none."""
    import psutil

    ep = endpoint(free_port())
    demo = subprocess.Popen([sys.executable, "-m", "cdf_cli", "demo", "--listen", ep, "--save", str(tmp_path / "d.rrd"),
                             "--summary", str(tmp_path / "s.json"), "--cameras", "off", "--arms", "off"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(demo.stdout), daemon=True)
    reader.start()
    try:
        wait_until(lambda: any("processes up" in ln for ln in lines), 90, "demo to start")
        tracker = next(p for p in psutil.Process(demo.pid).children()
                       if "tracker" in p.cmdline() and "--source" in p.cmdline())
        tracker.kill()
        wait_until(lambda: any("[supervisor] tracker: restarted (restart 1)" in ln for ln in lines), 30,
                   "the restart to be reported")
        crash = next(i for i, ln in enumerate(lines) if "[supervisor] tracker: exited with code -9" in ln)
        assert "restarting in" in lines[crash]
        assert not any("summary" in ln for ln in lines[:crash])       # reported live, not only at the end
        children = psutil.Process(demo.pid).children(recursive=True)
        assert len(children) >= 12
        demo.send_signal(signal.SIGTERM)                                # a clean stop, like Ctrl-C
        assert demo.wait(60) == 0, "".join(lines[-40:])
        reader.join(5)
        _, alive = psutil.wait_procs(children, timeout=5)
        assert not [p for p in alive if p.status() != psutil.STATUS_ZOMBIE], "orphans left"
        summary = json.loads((tmp_path / "s.json").read_text())
        assert summary["restarts"].get("tracker") == 1 and "tracker" not in summary["given_up"]
    finally:
        kill_tree(demo)          # a failed test must not orphan the demo's children
