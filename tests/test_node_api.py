"""Node's public API for services: queryable, raw subscriber, session accessor and their lifetimes."""

from __future__ import annotations

import threading

import pytest
import zenoh

from cdf_fabric.node import Node, NodeIdentity
from cdf_fabric.session import ZenohConfig

from .conftest import endpoint, free_port


def test_queryable_raw_subscriber_and_session_lifetime(zsession) -> None:
    ep = endpoint(free_port())
    node = Node(NodeIdentity("svc", "both"), ZenohConfig(mode="peer", listen=[ep]), handle_signals=False)
    with pytest.raises(RuntimeError, match="not open"):
        node.zenoh_session()
    got = threading.Event()
    with node:
        def answer(query: zenoh.Query) -> None:
            query.reply("svc/control", f"params={query.parameters}".encode())

        node.queryable("svc/control", answer)
        node.raw_subscriber("svc/raw", lambda sample: got.set())
        early = node.queryable("svc/early", answer)
        early.undeclare()                    # undeclared by its owner: close() must not trip over it
        client = zsession(ep)
        replies = []
        for _ in range(50):                  # discovery of the queryable: retry a bounded number of gets
            replies = [r.ok.payload.to_bytes() for r in client.get("svc/control?action=status", timeout=2) if r.ok]
            if replies:
                break
        assert replies == [b"params=action=status"]
        pub = client.declare_publisher("svc/raw")
        for _ in range(200):
            pub.put(b"x")
            if got.wait(0.05):
                break
        assert got.is_set()
        pub.undeclare()
        assert node.zenoh_session() is node.session
    with pytest.raises(RuntimeError, match="not open"):
        node.zenoh_session()
