"""Control queries: the one way a command-line tool asks a running node something.

A node serves a queryable (e.g. `teleop/left/clutch`) whose parameters are
Zenoh selector parameters (`action=engage;height=0.2`) and answers with one
UTF-8 text reply, starting with `error:` when it refused.
"""

from __future__ import annotations

from .session import ZenohConfig, open_session


def query_params(query) -> dict[str, str]:
    """A query's selector parameters as a dict (Zenoh's own parser)."""
    return dict(query.parameters)


def ask(zenoh_cfg: ZenohConfig, key: str, params: dict[str, str], timeout_s: float = 2.0) -> list[str]:
    """Send one control query; returns the text of every reply (empty: nobody answered)."""
    selector = key + ("?" + ";".join(f"{k}={v}" for k, v in params.items()) if params else "")
    session = open_session(zenoh_cfg)
    try:
        texts = []
        for reply in session.get(selector, timeout=timeout_s):
            if reply.ok is not None:
                texts.append(reply.ok.payload.to_bytes().decode(errors="replace"))
            else:
                texts.append("error: " + reply.err.payload.to_bytes().decode(errors="replace"))
        return texts
    finally:
        session.close()
