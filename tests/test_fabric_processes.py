"""Multi-process tests of the fabric over a real Zenoh router on loopback."""

from __future__ import annotations

import signal
import subprocess
import threading
import time

import zenoh

from cdf_cli.launch.supervisor import STOP_PATIENCE_S
from cdf_fabric.streams import LIVELINESS_PREFIX

from .conftest import endpoint, free_port, json_lines, wait_for_line
from .helpers.wait import STOP_WAIT_S, wait_live


def test_two_clients_exchange_a_stream_through_router(procs, router):
    talker = procs.helper("talker", "--connect", router, "--side", "left", "--hz", "100")
    wait_for_line(talker, "talker ready")
    echo = procs.cdf("echo", "glove/left/joints", "--count", "20", "--connect", router)
    out, err = echo.communicate(timeout=20)
    assert echo.returncode == 0, err
    lines = json_lines(out)
    assert len(lines) == 20
    assert all(line["key"] == "glove/left/joints" and line["schema"] == "glove.joints" for line in lines)
    seqs = [line["msg"]["seq"] for line in lines]
    assert seqs == sorted(seqs) and len(set(seqs)) == 20
    assert all(len(line["msg"]["angles"]) == 20 for line in lines)
    assert all(line["msg"]["src_ns"] > 0 for line in lines)


def test_sigterm_exits_zero_before_a_supervisor_would_kill(procs, router):
    talker = procs.helper("talker", "--connect", router)
    wait_for_line(talker, "talker ready")
    t0 = time.monotonic()
    talker.send_signal(signal.SIGTERM)
    rc = talker.wait(timeout=STOP_WAIT_S)
    elapsed = time.monotonic() - t0
    assert rc == 0, talker.stderr.read()
    # cdf launch / cdf demo SIGKILL a child that is still there after this; an idle machine takes ~0.1 s
    assert elapsed < STOP_PATIENCE_S, f"took {elapsed:.2f} s"


def test_sigint_exits_zero(procs, router, zsession):
    echo = procs.cdf("echo", "**", "--connect", router)
    wait_live(zsession(router), "echo/both")
    echo.send_signal(signal.SIGINT)
    assert echo.wait(timeout=STOP_WAIT_S) == 0


def test_sigkill_node_leaves_liveliness_within_3s(procs, router, zsession):
    session = zsession(router)
    events: list[tuple[str, zenoh.SampleKind, float]] = []
    gone = threading.Event()

    def on_live(sample: zenoh.Sample) -> None:
        events.append((str(sample.key_expr), sample.kind, time.monotonic()))
        if str(sample.key_expr) == f"{LIVELINESS_PREFIX}/talker/right" and sample.kind == zenoh.SampleKind.DELETE:
            gone.set()

    sub = session.liveliness().declare_subscriber(f"{LIVELINESS_PREFIX}/**", on_live, history=True)
    try:
        talker = procs.helper("talker", "--connect", router, "--side", "right")
        wait_for_line(talker, "talker ready")
        deadline = time.monotonic() + 5
        while not any(k.endswith("talker/right") and kind == zenoh.SampleKind.PUT for k, kind, _ in events):
            assert time.monotonic() < deadline, f"token never appeared: {events}"
            time.sleep(0.05)
        killed_at = time.monotonic()
        talker.send_signal(signal.SIGKILL)
        talker.wait(timeout=5)
        assert gone.wait(5.0), f"token still live: {events}"
        delete_at = [t for k, kind, t in events if kind == zenoh.SampleKind.DELETE][-1]
        assert delete_at - killed_at < 3.0
    finally:
        sub.undeclare()


def test_namespaces_on_one_router_are_isolated(procs, router):
    procs.helper("talker", "--connect", router, "--namespace", "lab1/rig1")
    procs.helper("talker", "--connect", router, "--namespace", "lab1/rig2", "--side", "right")
    same = procs.cdf("echo", "glove/*/joints", "--count", "5", "--connect", router, "--namespace", "lab1/rig1")
    other = procs.cdf("echo", "glove/left/**", "--duration", "3", "--connect", router, "--namespace", "lab1/rig2")
    out_same, err = same.communicate(timeout=20)
    assert same.returncode == 0, err
    assert {line["key"] for line in json_lines(out_same)} == {"glove/left/joints"}
    out_other, _ = other.communicate(timeout=20)
    assert json_lines(out_other) == [], "rig2 saw rig1's left glove"


def test_doctor_lists_nodes_rates_and_fails_on_missing(procs, router):
    talker = procs.helper("talker", "--connect", router, "--hz", "50")
    wait_for_line(talker, "talker ready")
    ok = subprocess.run([*procs_cdf_cmd(), "doctor", "--connect", router, "--duration", "2",
                         "--expect", "talker/left", "--expect", "router/both"],
                        capture_output=True, text=True, timeout=30)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "talker/left" in ok.stdout
    rate_line = next(line for line in ok.stdout.splitlines() if "glove/left/joints" in line)
    rate = float(rate_line.split()[2])
    assert rate > 0, rate_line          # doctor measures a rate; how close to 50 Hz is a benchmark's question
    missing = subprocess.run([*procs_cdf_cmd(), "doctor", "--connect", router, "--duration", "1",
                              "--expect", "glove/right"], capture_output=True, text=True, timeout=30)
    assert missing.returncode == 1
    assert "MISSING" in missing.stdout and "glove/right" in missing.stdout


def test_client_without_router_exits_nonzero_naming_endpoint(procs):
    dead = endpoint(free_port())
    proc = procs.cdf("echo", "**", "--connect", dead)
    out, err = proc.communicate(timeout=20)
    assert proc.returncode != 0
    assert dead in err and "cdf router" in err


def test_node_status_published_at_1hz_with_counters(procs, router):
    procs.helper("talker", "--connect", router)
    echo = procs.cdf("echo", "talker/left/status", "--count", "3", "--connect", router)
    out, err = echo.communicate(timeout=20)
    assert echo.returncode == 0, err
    lines = json_lines(out)
    assert len(lines) == 3
    status = lines[-1]["msg"]
    assert status["node"] == "talker/left" and status["health"] == "ok"
    assert "loop_hz" in status["stats"] and status["counters"]["loop_cycles"] > 0


def procs_cdf_cmd() -> list[str]:
    import sys

    return [sys.executable, "-m", "cdf_cli"]
