"""Control queries: the one way a command-line tool asks a running node something.

A node serves a queryable (e.g. `teleop/left/clutch`) whose parameters are
Zenoh selector parameters (`action=engage;height=0.2`) and answers with one
UTF-8 text reply, starting with `error:` when it refused.  Both ends use this
module: `query_params` / `parse_params` on the node, `ask` / `ask_session` on
the tool; nobody splits parameter text by hand.

The syntax is Zenoh's: `;` separates parameters, the first `=` splits a key
from its value (`a==b` is a = "=b"), a bare key has the value "", a repeated
key keeps its last value.  A parameter text longer than MAX_PARAMS_CHARS, or
one with an empty key (`=x`), is refused with `ControlError`, as is a value
`selector` cannot send unchanged (a value holding `;`, a name holding `;` or `=`).
"""

from __future__ import annotations

import zenoh

from .errors import FabricError
from .session import ZenohConfig, open_session

MAX_PARAMS_CHARS = 1024      # a control query is a few words; more is a mistake or an attack


class ControlError(FabricError):
    """A control query's parameters that cannot be read (or sent) as written."""


def parse_params(text: str) -> dict[str, str]:
    """Selector parameter text (`action=start;task=pick cube`) as a dict; ControlError when unreadable."""
    if len(text) > MAX_PARAMS_CHARS:
        raise ControlError(f"parameters are {len(text)} characters, at most {MAX_PARAMS_CHARS}")
    params = dict(zenoh.Parameters(text))
    if "" in params:
        raise ControlError(f"a parameter without a name in {text!r} (use NAME=VALUE;NAME=VALUE)")
    return params


def query_params(query) -> dict[str, str]:
    """A query's selector parameters as a dict (see parse_params)."""
    return parse_params(str(query.parameters))


def selector(key: str, params: dict[str, str]) -> str:
    """`key?k=v;k=v`; ControlError for a key or value the node would not read back unchanged."""
    for k, v in params.items():
        if not k or any(c in k for c in ";=") or ";" in str(v):
            raise ControlError(f"cannot send parameter {k!r}={v!r}: a name is non-empty without ; or =, "
                               "a value holds no ;")
    text = ";".join(f"{k}={v}" for k, v in params.items())
    if len(text) > MAX_PARAMS_CHARS:
        raise ControlError(f"parameters are {len(text)} characters, at most {MAX_PARAMS_CHARS}")
    return key + ("?" + text if text else "")


def _replies(session: zenoh.Session, sel: str, timeout_s: float) -> list[str]:
    texts = []
    for reply in session.get(sel, timeout=timeout_s):
        if reply.ok is not None:
            texts.append(reply.ok.payload.to_bytes().decode(errors="replace"))
        else:
            texts.append("error: " + reply.err.payload.to_bytes().decode(errors="replace"))
    return texts


def ask_session(session: zenoh.Session, key: str, params: dict[str, str], timeout_s: float = 2.0) -> list[str]:
    """Send one control query on an open session; the text of every reply (empty: nobody answered)."""
    return _replies(session, selector(key, params), timeout_s)


def ask(zenoh_cfg: ZenohConfig, key: str, params: dict[str, str], timeout_s: float = 2.0) -> list[str]:
    """Open a session, send one control query, close it; the text of every reply (ControlError before
    any session is opened when the parameters cannot be sent)."""
    sel = selector(key, params)
    session = open_session(zenoh_cfg)
    try:
        return _replies(session, sel, timeout_s)
    finally:
        session.close()
