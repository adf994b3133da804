"""The web viewer's address: what `cdf monitor --web` and `cdf demo --web` print."""

from __future__ import annotations

import socket


def viewer_url(host: str | None, web_port: int, grpc_port: int) -> str:
    """The URL that opens the web viewer already connected to the monitor's data server.

    `host` is the address a browser uses to reach this machine (default: its host name);
    both the page (web_port) and the data (grpc_port) must be reachable there.
    """
    host = host or socket.gethostname()
    if ":" in host and not host.startswith("["):
        host = f"[{host}]"           # an IPv6 literal
    return f"http://{host}:{web_port}/?url=rerun+http://{host}:{grpc_port}/proxy"
