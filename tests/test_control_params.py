"""Control query parameters (cdf_fabric/control.py): one parser for every node, bad input answered, not fatal."""

from __future__ import annotations

import pytest

from cdf_fabric.control import MAX_PARAMS_CHARS, ControlError, ask, parse_params, selector
from cdf_fabric.session import ZenohConfig

from .conftest import wait_for_line


@pytest.mark.parametrize("text, expected", [
    ("action=start;task=pick cube", {"action": "start", "task": "pick cube"}),
    ("", {}),
    (";;", {}),
    ("action", {"action": ""}),
    ("a==b", {"a": "=b"}),
    ("a=1;a=2", {"a": "2"}),
    ("action=release&side=left", {"action": "release&side=left"}),     # & is not a separator
    ("task=greifen über 5 cm", {"task": "greifen über 5 cm"}),
])
def test_parse_params_reads_zenoh_syntax(text, expected):
    assert parse_params(text) == expected


@pytest.mark.parametrize("text", ["=x", "action=start;=x", "a" * (MAX_PARAMS_CHARS + 1)])
def test_parse_params_refuses_unreadable_text(text):
    with pytest.raises(ControlError):
        parse_params(text)


def test_selector_round_trips_or_refuses():
    params = {"action": "start", "task": "pick & place = 2 cups", "empty": ""}
    sel = selector("recorder/control", params)
    assert sel.startswith("recorder/control?") and parse_params(sel.split("?", 1)[1]) == params
    assert selector("recorder/control", {}) == "recorder/control"
    for bad in ({"task": "a;b"}, {"a=b": "1"}, {"": "1"}, {"task": "x" * MAX_PARAMS_CHARS}):
        with pytest.raises(ControlError):
            selector("recorder/control", bad)


def test_ask_refuses_before_opening_a_session():
    # port 9 on loopback: nothing listens, so a session opened by mistake would fail differently
    with pytest.raises(ControlError, match="holds no ;"):
        ask(ZenohConfig(connect=["tcp/127.0.0.1:9"]), "haptics/control", {"action": "release", "detail": "a;b"})


def _texts(session, sel: str) -> list[str]:
    return [r.ok.payload.to_bytes().decode() for r in session.get(sel, timeout=5) if r.ok is not None]


def test_nodes_answer_bad_parameters_and_keep_serving(procs, router, zsession, tmp_path):
    haptics = procs.cdf("haptics", "--side", "left", "--connect", router)
    recorder = procs.cdf("record", "--out", str(tmp_path / "ds"), "--connect", router)
    wait_for_line(haptics, "running")
    wait_for_line(recorder, "recorder")
    s = zsession(router)
    for key in ("haptics/control", "recorder/control"):
        for params in ("=x", "action=" + "x" * MAX_PARAMS_CHARS, "action=bogus"):
            replies = _texts(s, f"{key}?{params}")
            assert len(replies) == 1 and replies[0].startswith("error: "), (key, params, replies)
    assert _texts(s, "haptics/control?action=release;side=left;detail=test") == ["left: manual"]
    assert _texts(s, "recorder/control?action=status")[0].startswith("idle")
    assert haptics.poll() is None and recorder.poll() is None
