"""docker/compose.yaml run for real: a private Docker engine, the image built, the rig up.

Opt-in (CDF_DOCKER_TEST=1; `.ci/run` sets it): it takes minutes and a whole engine.
Skips, with the reason, where no engine can start.  Prints the measured times
(engine start, base, build, healthy, stop, down) as `deploy timing:` lines.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from .conftest import free_port
from .docker_engine import Engine, EngineUnavailable, HostState

REPO = Path(__file__).resolve().parents[1]
COMPOSE = REPO / "docker" / "compose.yaml"
SERVICES = ("router", "glove-left", "glove-right", "hand-left", "hand-right", "tracker", "haptics", "monitor",
            "recorder")
NODES = ("router/both", "glove/left", "glove/right", "hand/left", "hand/right", "tracker/both", "haptics/both",
         "monitor/both", "recorder/both")
# every data stream of the rig and the least rate it must reach (nominal rates in keyexprs.md): the
# floors say a stream flows, not how fast (that is the benches' job). Twelve services and three cameras
# on a 2-core machine run every loop at 40-100 % of nominal (a starved run: tracker 42 of 100 Hz, glove
# joints 97 of 250 Hz), so each floor is at most a quarter of its stream's nominal rate.
# glove raw and servo are decimated aux streams (at most 100 Hz, keyexprs.md), at most the loop's rate
STREAMS = {**{f"glove/{s}/joints": 50.0 for s in ("left", "right")},
           **{f"glove/{s}/{k}": 25.0 for s in ("left", "right") for k in ("raw", "servo")},
           **{f"hand/{s}/{k}": 20.0 for s in ("left", "right") for k in ("command", "state", "current")},
           **{f"haptics/{s}/command": 20.0 for s in ("left", "right")},
           **{f"tracker/{s}/pose": 25.0 for s in ("left", "right")}}

pytestmark = [pytest.mark.skipif(os.environ.get("CDF_DOCKER_TEST") != "1",
                                 reason="runs a Docker engine for minutes: set CDF_DOCKER_TEST=1 (.ci/run does)"),
              pytest.mark.timeout(1800)]


def _until(what: str, check, timeout_s: float, every_s: float = 1.0):
    """Poll `check()` until it returns something true; fail with `what` at the deadline."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = check()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what}")
        time.sleep(every_s)    # polling an external system (the engine) at a fixed pace, bounded by the deadline


class Rig:
    def __init__(self, engine: Engine, project: str, ports: dict[str, int]):
        self.engine, self.project = engine, project
        self.env = {**engine.env, "CDF_BASE_IMAGE": "cdf-base:bookworm", "CDF_WEB_HOST": "127.0.0.1",
                    **{k: str(v) for k, v in ports.items()}}

    def compose(self, *args: str, timeout: float = 300, check: bool = True) -> subprocess.CompletedProcess:
        result = subprocess.run(["docker-compose", "-p", self.project, "-f", str(COMPOSE), *args],
                                capture_output=True, text=True, timeout=timeout, env=self.env)
        if check and result.returncode != 0:
            raise AssertionError(f"docker-compose {' '.join(args)} exited {result.returncode}:\n"
                                 f"{result.stdout[-2000:]}\n{result.stderr[-3000:]}")
        return result

    def container(self, service: str) -> str:
        return f"{self.project}_{service}_1"

    def health(self) -> dict[str, str]:
        out = self.engine.docker("inspect", "--format", "{{.Name}} {{.State.Health.Status}}",
                                 *[self.container(s) for s in SERVICES], check=False).stdout
        return {line.split()[0].strip("/"): line.split()[1] for line in out.splitlines() if len(line.split()) == 2}

    def host_pids(self, service: str, *words: str) -> list[int]:
        """Host PIDs of the service's processes whose command line holds every word."""
        out = self.engine.docker("top", self.container(service), "-eo", "pid,args").stdout.splitlines()[1:]
        return [int(line.split()[0]) for line in out if all(w in line.split() for w in words)]


def _doctor(rig: Rig) -> str:
    args = ["exec", "-T", "router", "cdf", "doctor", "--connect", "tcp/router:7447", "--duration", "3"]
    for node in NODES:
        args += ["--expect", node]
    result = rig.compose(*args, timeout=90, check=False)
    return result.stdout if result.returncode == 0 else ""


def _rates(doctor_out: str) -> dict[str, float]:
    rates = {}
    for line in doctor_out.splitlines():
        m = re.match(r"\s+(\S+/\S+/\S+)\s+\S+\s+([\d.]+)\s+\d+$", line)
        if m:
            rates[m.group(1)] = float(m.group(2))
    return rates


def _recorder(rig: Rig, action: str, timeout_s: float = 60.0) -> str:
    """The recorder's control queryable, asked from the host through the published router port."""
    code = ("import sys, zenoh\n"
            "from cdf_fabric.session import ZenohConfig, open_session\n"
            f"s = open_session(ZenohConfig(mode='client', connect=['tcp/127.0.0.1:{rig.env['CDF_ROUTER_PORT']}']))\n"
            "try:\n"
            f"    replies = list(s.get('recorder/control?action={action}', timeout={timeout_s}))\n"
            "    print(*[r.ok.payload.to_string() for r in replies if r.ok is not None])\n"
            "finally:\n"
            "    s.close()\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout_s + 30)
    assert result.returncode == 0, result.stderr
    return result.stdout.strip()


def _volume_dir(rig: Rig) -> Path:
    out = rig.engine.docker("volume", "inspect", "--format", "{{.Mountpoint}}", f"{rig.project}_episodes").stdout
    return Path(out.strip())


def _episodes(dataset: Path) -> int:
    info = dataset / "meta" / "info.json"
    return json.loads(info.read_text())["total_episodes"] if info.exists() else 0


def test_compose_rig_runs_for_real():
    # not under pytest's tmp_path: another pytest session on the machine may prune it while the engine runs
    engine = Engine(Path(tempfile.mkdtemp(prefix="cdf-test-docker-")))
    timing: dict[str, float] = {}
    try:
        timing["engine start"] = engine.start()
    except EngineUnavailable as why:
        pytest.skip(f"no Docker engine can start here: {why}")
    except BaseException:
        engine.stop()
        raise
    ports = {"CDF_ROUTER_PORT": free_port(), "CDF_WEB_PORT": free_port(), "CDF_GRPC_PORT": free_port()}
    rig = Rig(engine, "cdftest", ports)
    try:
        t0 = time.monotonic()
        base = subprocess.run(["sh", str(REPO / "docker" / "base-offline.sh"), "--ca", "/etc/ssl/certs/ca-certificates.crt",
                               "--docker", f"docker -H unix://{engine.sock}"], capture_output=True, text=True,
                              timeout=900, env=engine.env)
        assert base.returncode == 0, base.stderr[-3000:]
        timing["offline base"] = time.monotonic() - t0
        t0 = time.monotonic()
        rig.compose("build", "-q", timeout=1200)
        timing["image build"] = time.monotonic() - t0
        size = engine.docker("image", "inspect", "--format", "{{.Size}}", "cdf-teleop:latest").stdout.strip()
        print(f"deploy image size: {int(size) / 1e6:.0f} MB")
        user = engine.docker("image", "inspect", "--format", "{{.Config.User}}", "cdf-teleop:latest").stdout.strip()
        assert user == "cdf", "the image runs as the non-root user"

        t0 = time.monotonic()
        rig.compose("up", "-d", "--no-build", timeout=600)
        _until("every service healthy", lambda: (h := rig.health()) and len(h) == len(SERVICES)
               and all(v == "healthy" for v in h.values()), timeout_s=240)
        timing["up to all healthy"] = time.monotonic() - t0

        # one whole episode, recorded while doctor measures the rates, read back from the host
        _recorder(rig, "start")
        def slow_streams(out: str) -> dict[str, float]:
            rates = _rates(out)
            return {k: rates.get(k, 0.0) for k, least in STREAMS.items() if rates.get(k, 0.0) < least}

        # a 3 s doctor window right after start-up may still hold route set-up: measure again, a few times
        measured: list[str] = []

        def live_at_rate() -> str:
            out = _doctor(rig)
            if out:
                measured.append(out)
            return out if out and not slow_streams(out) else ""

        try:
            _until("every node live in cdf doctor (inside the compose network), streams at rate",
                   live_at_rate, 90, 2)
        except AssertionError:
            last = measured[-1] if measured else "(no doctor run saw every node live)"
            raise AssertionError(f"streams below rate: {slow_streams(last) if measured else ''}\n{last}") from None
        _recorder(rig, "stop", timeout_s=120)
        dataset = _volume_dir(rig) / "episodes"
        _until("episode 0 in the volume", lambda: _episodes(dataset) >= 1, 120)
        info = json.loads((dataset / "meta" / "info.json").read_text())
        assert info["total_frames"] >= 60, "3 s or more at 30 fps"
        assert list((dataset / "data").rglob("*.parquet")), "the episode's data file is in the volume"

        # a bridge crashes: the launcher in its container restarts it (docker kill would stop the container)
        victim = rig.host_pids("hand-left", "hand", "--side", "left")
        victim = [p for p in victim if p not in rig.host_pids("hand-left", "launch")]
        assert len(victim) == 1, victim
        os.kill(victim[0], signal.SIGKILL)
        _until("hand/left restarted under a new PID", lambda: (p := rig.host_pids("hand-left", "hand", "--side", "left"))
               and victim[0] not in p and len([x for x in p if x not in rig.host_pids("hand-left", "launch")]) == 1, 60)
        _until("hand/left live again", lambda: _doctor(rig), 60, 2)
        restarts = engine.docker("inspect", "--format", "{{.RestartCount}}", rig.container("hand-left")).stdout.strip()
        assert restarts == "0", "the container itself did not restart"

        # a second episode is running when the rig goes down: it is written, the first stays intact
        _recorder(rig, "start")
        _until("a few seconds of the second episode (doctor watches 3 s)", lambda: _doctor(rig), 60, 2)
        t0 = time.monotonic()
        rig.compose("stop", timeout=300)
        timing["stop"] = time.monotonic() - t0
        codes = engine.docker("inspect", "--format", "{{.Name}} {{.State.ExitCode}}",
                              *[rig.container(s) for s in SERVICES]).stdout
        assert all(line.split()[1] == "0" for line in codes.splitlines()), f"exit codes:\n{codes}"
        assert _episodes(dataset) == 2, "the episode running at the stop was written, the first kept"
        t0 = time.monotonic()
        rig.compose("down", timeout=300)
        timing["down"] = time.monotonic() - t0
    finally:
        if engine.proc is not None and engine.proc.poll() is None:
            rig.compose("down", "--volumes", "--timeout", "5", timeout=300, check=False)
        for name, seconds in timing.items():
            print(f"deploy timing: {name} {seconds:.1f} s")
        before = engine.before
        engine.stop()
    after = HostState.read()
    assert after.rules == before.rules, "iptables rules or chains left behind"
    assert after.bridges == before.bridges and after.ip_forward == before.ip_forward, "host network changed"
