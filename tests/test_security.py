"""TLS with mutual authentication and access control, with configs made by `cdf certs`."""

from __future__ import annotations

import json
import subprocess
import sys

from .conftest import free_port, json_lines, wait_for_line


def make_lab(tmp_path, port):
    out = tmp_path / "lab"
    run = subprocess.run([sys.executable, "-m", "cdf_cli", "certs", "--out", str(out),
                          "--node", "router:router", "--node", "glove-laptop:glove", "--node", "hand-robot:hand",
                          "--node", "monitor:observer", "--listen", f"tls/127.0.0.1:{port}",
                          "--connect", f"tls/localhost:{port}"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    return out


def test_documented_config_enables_tls_mtls_and_acl(tmp_path):
    lab = make_lab(tmp_path, free_port())
    router = json.loads((lab / "router.json5").read_text())
    assert all(ep.startswith("tls/") for ep in router["listen"]["endpoints"]), "no plain-TCP listener"
    assert router["transport"]["link"]["tls"]["enable_mtls"] is True
    acl = router["access_control"]
    assert acl["enabled"] and acl["default_permission"] == "deny"
    pem = (lab / "glove-laptop.pem").read_text()
    from cryptography import x509

    cert = x509.load_pem_x509_certificate(pem.encode())
    assert cert.version == x509.Version.v3 and cert.subject.rfc4514_string() == "CN=glove-laptop"
    assert (lab / "ca.key").stat().st_mode & 0o077 == 0, "private keys are not world readable"


def test_unauthenticated_client_cannot_connect_and_roles_are_enforced(procs, tmp_path):
    port = free_port()
    lab = make_lab(tmp_path, port)
    router = procs.cdf("router", "--config", str(lab / "router.json5"))
    wait_for_line(router, "listening")
    # no certificate: the TLS handshake is refused (mutual TLS), so the client exits with an error
    plain = subprocess.run([sys.executable, "-m", "cdf_cli", "echo", "**", "--connect", f"tls/localhost:{port}",
                            "--duration", "1"], capture_output=True, text=True, timeout=30)
    assert plain.returncode == 2 and "cannot reach" in plain.stderr
    tcp = subprocess.run([sys.executable, "-m", "cdf_cli", "echo", "**", "--connect", f"tcp/127.0.0.1:{port}",
                          "--duration", "1"], capture_output=True, text=True, timeout=30)
    assert tcp.returncode == 2, "plain TCP must not be accepted"
    # the observer sees what the roles may publish, and nothing else: it stops after 100 commands, all
    # published while the impostor was already running (it starts first); 60 s is only a backstop
    monitor = procs.cdf("echo", "*/*/command", "--config", str(lab / "monitor.json5"), "--count", "100",
                        "--duration", "60")
    # a glove-side node running a hand bridge (shadow-sim) tries to publish hand/left/**: denied by the router
    impostor = procs.cdf("hand", "shadow-sim", "--side", "left", "--config", str(lab / "glove-laptop.json5"))
    wait_for_line(impostor, "running")
    # the real hand-side node publishes hand/right/**: allowed
    genuine = procs.cdf("hand", "shadow-sim", "--side", "right", "--config", str(lab / "hand-robot.json5"))
    wait_for_line(genuine, "running")
    out, _ = monitor.communicate(timeout=90)
    keys = {line["key"] for line in json_lines(out)}
    assert "hand/right/command" in keys, f"allowed publisher not delivered: {keys}"
    assert "hand/left/command" not in keys, "a glove certificate published hand/**"
