"""Listening beyond loopback without TLS is warned about (issue: open demo fabric)."""

from __future__ import annotations

import pytest

from cdf_fabric.session import ZenohConfig, insecure_listen_endpoints

from .conftest import endpoint, free_port, wait_for_line


@pytest.mark.parametrize("listen, insecure", [
    ("tcp/0.0.0.0:7447", True),
    ("tcp/[::]:7447", True),
    ("tcp/192.168.1.20:7447", True),
    ("udp/10.0.0.5:7447#iface=eth0", True),
    ("tcp/127.0.0.1:7447", False),
    ("tcp/127.0.1.1:7447", False),
    ("tcp/localhost:7447", False),
    ("tcp/[::1]:7447", False),
    ("tls/0.0.0.0:7447", False),
    ("quic/0.0.0.0:7447", False),
])
def test_insecure_listen_endpoints(listen, insecure):
    assert insecure_listen_endpoints(ZenohConfig(mode="router", listen=[listen])) == ([listen] if insecure else [])


def test_router_default_listen_is_loopback():
    assert insecure_listen_endpoints(ZenohConfig(mode="router")) == []


def test_loopback_router_prints_no_warning(procs):
    proc = procs.cdf("router", "--listen", endpoint(free_port()))
    wait_for_line(proc, "listening", timeout=15)
    proc.terminate()
    _, err = proc.communicate(timeout=10)
    assert "without TLS" not in err
