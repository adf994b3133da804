"""`cdf launch` rig files, and the docker compose rig run without Docker (same commands)."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
import yaml

from cdf_cli.launch.rig import READY_TIMEOUT_S, host_children, load_rig, parse_rig
from cdf_cli.main import build_parser

from .conftest import endpoint, free_port, wait_for_line
from .helpers.procs import kill_tree

REPO = Path(__file__).resolve().parents[1]


def doctor(ep: str, expect: list[str], duration: float = 2.0) -> subprocess.CompletedProcess:
    args = [sys.executable, "-m", "cdf_cli", "doctor", "--connect", ep, "--duration", str(duration)]
    for name in expect:
        args += ["--expect", name]
    return subprocess.run(args, capture_output=True, text=True, timeout=60)


def wait_doctor(ep: str, expect: list[str], timeout: float = 25.0) -> subprocess.CompletedProcess:
    deadline = time.monotonic() + timeout
    while True:
        result = doctor(ep, expect)
        if result.returncode == 0 or time.monotonic() > deadline:
            return result


def test_example_rigs_parse_and_map_to_valid_commands():
    parser = build_parser()
    rig_files = sorted((REPO / "rigs").glob("*.toml"))
    assert {"bimanual-ry-h2.toml", "emulated.toml", "compose.toml", "two-routers.toml"} <= {f.name for f in rig_files}
    for rig_file in rig_files:                       # every shipped rig file, every host of it
        rig = load_rig(rig_file)
        for host in rig.hosts:
            for spec in host_children(rig, host):
                parser.parse_args(spec.argv[3:])       # argv = python -m cdf_cli ...: must be a valid command


def test_a_sim_camera_in_a_rig_file_gets_the_allowances_cdf_demo_gives_it():
    # a niced renderer compiles the scene before its first frame: the same 60 s whichever command starts it
    rig = parse_rig({"hosts": {"pc": {}}, "nodes": [
        {"name": "cam-sim", "kind": "camera", "host": "pc", "side": "head", "source": "sim"},
        {"name": "cam-emu", "kind": "camera", "host": "pc", "side": "wrist"},
        {"name": "mon", "kind": "monitor", "host": "pc"}]}, "test.toml")
    specs = {spec.name: spec for spec in host_children(rig, "pc")}
    assert specs["cam-sim"].ready_timeout_s == READY_TIMEOUT_S["sim-camera"] > 20
    assert specs["cam-sim"].hang_timeout_s is not None
    assert specs["cam-emu"].ready_timeout_s is None and specs["cam-emu"].hang_timeout_s is None
    assert specs["mon"].hang_timeout_s is not None and specs["mon"].stop_timeout_s is not None


def test_launch_supervises_restarts_and_stops_cleanly(tmp_path):
    rig = (REPO / "rigs" / "emulated.toml").read_text().replace("/tmp/cdf-", str(tmp_path) + "/cdf-")
    rig = rig.replace("/tmp/cdf-emulated.rrd", str(tmp_path / "m.rrd"))
    rig_file = tmp_path / "rig.toml"
    rig_file.write_text(rig)
    ep = endpoint(free_port())
    launch = subprocess.Popen([sys.executable, "-m", "cdf_cli", "launch", str(rig_file), "--host", "local",
                               "--listen", ep, "--connect", ep], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True, cwd=REPO)
    try:
        wait_for_line(launch, "nodes running", timeout=60)
        expect = ["router/both", "glove/left", "glove/right", "hand/left", "hand/right", "tracker/both",
                  "haptics/both", "monitor/both"]
        ok = wait_doctor(ep, expect)
        assert ok.returncode == 0, ok.stdout
        children = psutil.Process(launch.pid).children(recursive=True)
        victim = next(p for p in children if "hand" in p.cmdline() and "left" in p.cmdline()
                      and "emulate" not in p.cmdline())
        victim.kill()                                      # a bridge crashes
        wait_for_line(launch, "restarting", timeout=10)
        again = wait_doctor(ep, ["hand/left"], timeout=20)
        assert again.returncode == 0, "hand/left did not come back after its restart"
        children = psutil.Process(launch.pid).children(recursive=True)
        launch.send_signal(signal.SIGINT)
        assert launch.wait(30) == 0
        _, alive = psutil.wait_procs(children, timeout=5)
        assert not [p for p in alive if p.status() != psutil.STATUS_ZOMBIE], "orphans left"
    finally:
        kill_tree(launch)


COMPOSE = REPO / "docker" / "compose.yaml"


def test_compose_file_validates_with_docker_compose():
    tool = shutil.which("docker-compose")
    if tool is None:
        pytest.skip("docker-compose not installed (Debian package docker-compose); CI installs it")
    result = subprocess.run([tool, "-f", str(COMPOSE), "config", "-q"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr


def _volume_targets(service: dict) -> list[str]:
    return [v.split(":")[1] for v in service.get("volumes", [])]


def test_recorder_writes_into_its_volume():
    """The rig file's relative --out must resolve inside a volume (the image's home is not one)."""
    compose = yaml.safe_load(COMPOSE.read_text())
    rig = load_rig(REPO / "rigs" / "compose.toml")
    service = compose["services"]["recorder"]
    record = next(spec for spec in host_children(rig, "recorder") if "record" in spec.argv)
    out = Path(record.argv[record.argv.index("--out") + 1])
    where = out if out.is_absolute() else Path(service.get("working_dir", "/home/cdf")) / out
    assert any(where.is_relative_to(t) for t in _volume_targets(service)), \
        f"recorder writes to {where}, outside its volumes {_volume_targets(service)}"
    assert "stop_grace_period" in service, "a stop mid-episode needs time to write the episode"


def test_compose_services_run_the_same_commands_without_docker(tmp_path):
    compose = yaml.safe_load(COMPOSE.read_text())
    parser = build_parser()
    ep = endpoint(free_port())
    # the image's rig files live in /etc/cdf/rigs; the emulator links go into this test's folder
    rig = tmp_path / "compose.toml"
    rig.write_text((REPO / "rigs" / "compose.toml").read_text().replace("/tmp/cdf-compose-", f"{tmp_path}/link-"))
    env = {**os.environ, "CDF_HEARTBEAT_DIR": str(tmp_path / "heartbeats")}   # as the image sets it
    procs = []
    expected = []
    checks: list[tuple[str, str]] = []
    try:
        # the services of a profile (the arms) are checked as written but not run here: the default
        # rig is what `up` starts; the arms' image and profile ran on a real engine (docs/deploy.md)
        for service in compose["services"].values():
            if service.get("profiles"):
                parser.parse_args(list(service["command"]))
                assert service["healthcheck"]["test"][0] == "CMD-SHELL"
        order = sorted((s for s in compose["services"] if not compose["services"][s].get("profiles")),
                       key=lambda s: s != "router")
        for name in order:
            service = compose["services"][name]
            command = list(service["command"])
            parser.parse_args(command)                         # the CLI accepts the compose command as written
            health = service["healthcheck"]["test"]
            assert health[0] == "CMD-SHELL", "health checks are plain shell: no Python, no Zenoh session"
            checks.append((name, health[1].replace("$$", "$")))      # compose's $$ is a literal $
            hb_file = re.search(r"/(\w+)\.(\w+)\.hb", checks[-1][1])
            expected.append(f"{hb_file[1]}/{hb_file[2]}")
            override = ["--listen", ep] if name == "router" else ["--connect", ep]
            command = [str(rig) if c == "/etc/cdf/rigs/compose.toml" else c for c in command]
            cwd = tmp_path / name            # each container has its own (writable) working directory
            cwd.mkdir()
            proc = subprocess.Popen([sys.executable, "-m", "cdf_cli", *command, *override], cwd=cwd, env=env,
                                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            procs.append(proc)
            wait_for_line(proc, "nodes running", timeout=60)
        result = wait_doctor(ep, expected)
        assert result.returncode == 0, result.stdout
        # the compose health checks themselves, run by the shell as docker runs them
        for name, check in checks:
            ok = subprocess.run(["sh", "-c", check], capture_output=True, text=True, timeout=10, env=env)
            assert ok.returncode == 0, f"{name} health check failed: {check}: {ok.stderr}"
    finally:
        for proc in reversed(procs):
            proc.send_signal(signal.SIGINT)
        for proc in procs:
            try:
                code = proc.wait(30)
                assert code == 0, f"{proc.args[3:7]} exited {code}: {proc.stdout.read()[-2000:]}"
            finally:
                if proc.poll() is None:
                    proc.kill()
