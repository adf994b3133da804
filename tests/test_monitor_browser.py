"""`cdf demo --web` and `cdf monitor --web` opened in a real browser, locally and from another host.

Headless Chromium (Debian's `chromium`, driven by Playwright with the system
browser) opens the URL the command prints, and must see the viewer read live
data that keeps coming.  A second browser runs in its own network namespace and
reaches the monitor through the host's address, as a remote operator's would.
Screenshots are kept in the test's folder (printed as `artifact:`).

Opt-in on a developer's machine (CDF_BROWSER_TEST=1; `.ci/run` sets it): a
software-rendered viewer costs a core for the test's few minutes.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cdf_cli.launch.rig import STOP_TIMEOUT_S

from .conftest import endpoint, free_port, wait_for_line
from .helpers.netns import HOST_IP, REMOTE_IP, NamespaceUnavailable, veth_namespace

REPO = Path(__file__).resolve().parents[1]
PROBE_CONNECT_S = 150       # a starved software-rendered page took up to ~100 s to its first reading here

pytestmark = [
    pytest.mark.skipif(os.environ.get("CDF_BROWSER_TEST") != "1",
                       reason="drives a software-rendered browser for a few minutes: set CDF_BROWSER_TEST=1 (.ci/run does)"),
    pytest.mark.skipif(not Path("/usr/bin/chromium").exists(), reason="Debian's chromium is not installed"),
    pytest.mark.timeout(720),     # it passed in 128-180 s here; two probes at their limits fail inside this
]


def _probe(url: str, tmp: Path, name: str, seconds: float, netns: str | None = None) -> dict:
    pytest.importorskip("playwright", reason="playwright (Python) not installed: pip install -e '.[test]'")
    args = [sys.executable, "-m", "tests.helpers.viewer_probe", url, "--seconds", str(seconds),
            "--connect-timeout", str(PROBE_CONNECT_S),
            "--screenshot", str(tmp / f"{name}.png"), "--user-data-dir", str(tmp / f"chromium-{name}")]
    if netns:
        args = ["ip", "netns", "exec", netns, *args]
    try:          # the probe's own limits: launch, PROBE_CONNECT_S for data, `seconds`, a screenshot
        result = subprocess.run(args, capture_output=True, text=True, timeout=seconds + PROBE_CONNECT_S + 120, cwd=REPO)
    except subprocess.TimeoutExpired as exc:
        progress = exc.stderr.decode() if isinstance(exc.stderr, bytes) else (exc.stderr or "")
        pytest.fail(f"viewer probe {name} did not finish in {exc.timeout:.0f} s; its progress:\n{progress[-3000:]}")
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads(result.stdout.strip().splitlines()[-1])
    print(f"artifact: {report.get('screenshot')}  viewer {name}: {json.dumps(report)}")
    return report


def _check_live(report: dict) -> None:
    assert report.get("streams", 0) >= 1, "the viewer never opened its data stream: the URL did not connect it"
    assert "first_data_s" in report, "the viewer connected but no data arrived"
    lags = [c["lag_s"] for c in report["checkpoints"] if c.get("lag_s") is not None]
    assert lags, "the viewer's own state never held any data time (window._handle.viewer_state())"
    last_two = [c["bytes"] for c in report["checkpoints"][-2:]]
    assert len(last_two) == 2 and last_two[1] > last_two[0], f"data stopped coming: {report['checkpoints']}"
    assert "screenshot" in report, "the page drew no frame for a screenshot within 60 s"
    assert Path(report["screenshot"]).stat().st_size > 10_000, "screenshot of the viewer"


def _url(proc: subprocess.Popen, prefix: str) -> str:
    line = wait_for_line(proc, prefix, timeout=90)
    return line.split("viewer at ", 1)[1].strip()


@pytest.fixture
def remote_host():
    """A network namespace joined to the host by a veth pair: another machine on the LAN."""
    try:
        with veth_namespace(HOST_IP, REMOTE_IP) as ns:
            yield ns
    except NamespaceUnavailable as exc:
        pytest.skip(str(exc))


def test_web_viewer_is_connected_live_and_remote(remote_host, tmp_path):
    ep = endpoint(free_port())
    # without cameras and arms: the viewer must have some of the 2 cores to draw in software (bench/viewer.py
    # measures it with the whole rig)
    demo = subprocess.Popen([sys.executable, "-m", "cdf_cli", "demo", "--web", "--listen", ep, "--port", str(free_port()),
                             "--grpc-port", str(free_port()), "--web-host", "127.0.0.1", "--cameras", "off",
                             "--arms", "off"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp_path)
    monitor = None
    try:
        local = _probe(_url(demo, "cdf demo: viewer at"), tmp_path, "demo-local", seconds=6)
        _check_live(local)
        # a second monitor on the same fabric, watched from the other host through the host's address
        grpc_port = free_port()
        monitor = subprocess.Popen([sys.executable, "-m", "cdf_cli", "monitor", "--web", "--connect", ep,
                                    "--port", str(free_port()), "--grpc-port", str(grpc_port), "--web-host", HOST_IP],
                                   stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp_path)
        url = _url(monitor, "cdf monitor: viewer at")
        assert url.startswith(f"http://{HOST_IP}:") and f"?url=rerun+http://{HOST_IP}:" in url
        remote = _probe(url, tmp_path, "monitor-remote", seconds=6, netns=remote_host)
        _check_live(remote)
        # stopping with a viewer that has fallen behind never blocks
        viewer = subprocess.Popen([sys.executable, "-m", "tests.helpers.viewer_probe", url.replace(HOST_IP, "127.0.0.1"),
                                   "--seconds", "60", "--user-data-dir", str(tmp_path / "chromium-stop")],
                                  cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            deadline = time.monotonic() + 90
            while not _viewer_connected(monitor.pid, grpc_port):
                assert time.monotonic() < deadline, "the viewer never connected to the data server"
                time.sleep(0.5)      # polling the monitor's sockets for the viewer's connection (bounded)
            t0 = time.monotonic()
            monitor.send_signal(signal.SIGINT)
            code = monitor.wait(30)
            stop_s = time.monotonic() - t0
            stopped = [line for line in monitor.stdout.read().splitlines() if "stopped;" in line]
            print(f"monitor stop with a viewer attached: {stop_s:.1f} s; {stopped}")
            # the contract: it exits 0 by itself before a supervisor (cdf demo, cdf launch) would kill it, which
            # a disconnect that waits for the viewer never did; 0.01-0.5 s here, 9.6 s once on a loaded CI machine
            patience = STOP_TIMEOUT_S["monitor"]
            assert code == 0 and stop_s < patience, f"exit {code} after {stop_s:.1f} s (a supervisor waits " \
                                                    f"{patience:g} s); the monitor said {stopped}"
        finally:
            viewer.kill()
            viewer.wait(10)
    finally:
        for proc in (monitor, demo):
            if proc is not None and proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        if monitor is not None:
            monitor.wait(30)
        code = demo.wait(60)
        tail = demo.stdout.read()[-4000:] if demo.stdout else ""
        assert code == 0, f"cdf demo --web exited {code}; its last output:\n{tail}"


def _viewer_connected(pid: int, grpc_port: int) -> bool:
    """True once a viewer holds a connection to the monitor's data server."""
    import psutil

    try:
        conns = psutil.Process(pid).net_connections(kind="tcp")
    except psutil.Error:
        return False
    return any(c.status == psutil.CONN_ESTABLISHED and c.laddr.port == grpc_port for c in conns)
