"""The web viewer's address (what `cdf monitor --web` and `cdf demo --web` print) and its batching tick."""

from __future__ import annotations

import socket

# rerun's batching tick for a browser viewer (s). A software-rendered viewer pays per chunk, not per row:
# with the demo's arms on, 1 s read 35-60 % fewer bytes than 0.5 s and left the viewer less far behind
# (median 28 s against 80 s over 3 interleaved pairs; docs/monitor-record.md, bench/viewer.py --flush-s).
WEB_FLUSH_TICK_S = 1.0


def viewer_url(host: str | None, web_port: int, grpc_port: int) -> str:
    """The URL that opens the web viewer already connected to the monitor's data server.

    `host` is the address a browser uses to reach this machine (default: its host name);
    both the page (web_port) and the data (grpc_port) must be reachable there.
    """
    host = host or socket.gethostname()
    if ":" in host and not host.startswith("["):
        host = f"[{host}]"           # an IPv6 literal
    return f"http://{host}:{web_port}/?url=rerun+http://{host}:{grpc_port}/proxy"
