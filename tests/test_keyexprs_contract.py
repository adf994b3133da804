"""keyexprs.md and the code must describe the same contract.

The document is parsed here on its own (the renderer that wrote it is never
called) and every documented fact is checked against the code: names,
versions and QoS against the stream registry, units and meanings against the
structs' metadata, and types, lengths and ranges against what `decode`
actually accepts and refuses.
"""

from __future__ import annotations

import math
import re
import sys
from pathlib import Path

import msgspec
import pytest

from cdf_fabric.errors import MessageError
from cdf_fabric.joints import GLOVE_JOINTS
from cdf_fabric.schema import decode
from cdf_fabric.streams import STREAMS

from .helpers.messages import sample_messages

DOC = Path(__file__).resolve().parent.parent / "keyexprs.md"
HEADER = ("v", "seq", "src_ns", "pub_ns", "pid")
FLOAT_MAX = sys.float_info.max
# Fields whose values are also tied by a cross-field rule, so a lone value at a bound may be refused.
CROSS_FIELD = {("tracker.pose", "quat"), ("arm.command", "target_quat"), ("arm.state", "ee_quat"),
               ("arm.command", "joints"), ("arm.command", "velocity"), ("arm.state", "joints"),
               ("arm.state", "velocity"), ("sim.world", "bodies"), ("sim.world", "poses")}
CELLS = ("type", "length", "unit", "range", "meaning")


def _rows(body: str) -> dict[str, dict[str, str]]:
    out = {}
    for line in body.splitlines():
        if line.startswith("| `"):
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]
            out[cells[0].strip("`")] = dict(zip(CELLS, cells[1:], strict=True))
    return out


def parse_doc() -> dict[str, dict]:
    """Map key template -> {schema, version, qos, fields: {name: cells}} from keyexprs.md."""
    text = DOC.read_text()
    sections = re.split(r"^### `([^`]+)`\s*$", text, flags=re.M)
    out: dict[str, dict] = {}
    for key, body in zip(sections[1::2], sections[2::2], strict=True):
        schema = re.search(r"^- schema: `([^`]+)` version (\d+)", body, re.M)
        qos = re.search(r"^- qos: (.+)$", body, re.M)
        out[key] = {
            "schema": schema.group(1) if schema else None,
            "version": int(schema.group(2)) if schema else None,
            "qos": qos.group(1).strip() if qos else None,
            "fields": _rows(body),
        }
    return out


def parse_header() -> dict[str, dict[str, str]]:
    text = DOC.read_text()
    return _rows(text[text.index("<!-- HEADER:BEGIN -->"):text.index("<!-- HEADER:END -->")])


def _bound(text: str) -> float | int:
    if text in ("max", "-max"):
        return FLOAT_MAX if text == "max" else -FLOAT_MAX
    return int(text) if re.fullmatch(r"-?\d+", text) else float(text)


def _payload(msg, name: str, value) -> bytes:
    data = msg.to_dict()
    data[name] = value
    return msgspec.msgpack.encode(data)


def _reason(cls, payload: bytes) -> str | None:
    try:
        decode(cls, payload)
    except MessageError as err:
        return err.reason
    return None


def _samples() -> dict[str, object]:
    out: dict[str, object] = {}
    for msg in sample_messages():
        out.setdefault(msg.SCHEMA, msg)   # the first sample of a schema has non-empty arrays
    return out


def _check_range(msg, name: str, cells: dict[str, str], schema: str) -> None:
    """Values at the documented bounds pass; just beyond them, or NaN, are refused."""
    cls, kind, rng = type(msg), cells["type"], cells["range"]
    scalar = kind.removesuffix("[]")
    base = msg.to_dict()[name]

    def put(value):   # the field with one element (array), one entry (map) or itself replaced
        if kind.endswith("[]"):
            return [value, *base[1:]]
        if kind.startswith("map["):
            return {"k": value}
        return value

    if kind.startswith("map["):
        scalar = kind[len("map[str,"):-1]
        assert _reason(cls, _payload(msg, name, {f"k{i}": base and next(iter(base.values())) or 0
                                                  for i in range(129)})) == "length"
    if scalar == "bool":
        assert _reason(cls, _payload(msg, name, put(1))) == "type", "an int is not a bool"
        return
    if scalar == "bytes":
        assert rng == "-"
        assert _reason(cls, _payload(msg, name, "text, not bytes")) == "type"
        return
    if scalar == "str":
        if rng == "-":
            assert _reason(cls, _payload(msg, name, put("x" * 256))) is None
            assert _reason(cls, _payload(msg, name, put("x" * 257))) == "length"
        else:
            choices = tuple("" if c == "''" else c for c in rng.split(" \\| "))
            info = msgspec.inspect.type_info(cls)
            literal = next(f.type for f in info.fields if f.name == name)
            literal = getattr(literal, "type", literal)
            assert set(choices) == set(literal.values), f"{schema}.{name} choices differ"
            assert _reason(cls, _payload(msg, name, put("not-a-choice"))) == "range"
        assert _reason(cls, _payload(msg, name, put(5))) == "type"
        return
    lo_text, hi_text = rng.split(" .. ")
    lo, hi = _bound(lo_text), _bound(hi_text)
    if scalar == "float":
        for bound in (lo, hi):
            if (schema, name) not in CROSS_FIELD:
                assert _reason(cls, _payload(msg, name, put(float(bound)))) is None, f"{schema}.{name}={bound}"
        assert _reason(cls, _payload(msg, name, put(math.nextafter(hi, math.inf)))) in ("range", "non_finite")
        assert _reason(cls, _payload(msg, name, put(math.nextafter(lo, -math.inf)))) in ("range", "non_finite")
        assert _reason(cls, _payload(msg, name, put(math.nan))) == "non_finite"
        assert _reason(cls, _payload(msg, name, put("1.0"))) == "type"
    else:
        assert scalar == "int", f"{schema}.{name}: unknown type {kind}"
        for bound in (lo, hi):
            assert _reason(cls, _payload(msg, name, put(bound))) is None, f"{schema}.{name}={bound}"
        if hi < 2**64 - 1:   # msgpack cannot carry more than 2**64 - 1
            assert _reason(cls, _payload(msg, name, put(hi + 1))) == "range"
        assert _reason(cls, _payload(msg, name, put(lo - 1))) == "range"
        assert _reason(cls, _payload(msg, name, put(1.5))) == "type"
        assert _reason(cls, _payload(msg, name, put(True))) == "type"


def _check_length(msg, name: str, cells: dict[str, str]) -> None:
    """Documented lengths: `N`, `a \\| b`, `= other`, or `lo..hi`; others are refused."""
    cls, doc = type(msg), cells["length"]
    if cells["type"] == "bytes":       # the longest documented value passes, one byte more is refused
        hi = int(doc.split("..")[1])
        data = msg.to_dict()[name]
        assert _reason(cls, _payload(msg, name, data + bytes(hi - len(data)))) is None
        assert _reason(cls, _payload(msg, name, data + bytes(hi + 1 - len(data)))) == "length"
        return
    if not cells["type"].endswith("[]"):
        assert doc == "-"
        return
    data = msg.to_dict()
    item = data[name][0] if data[name] else 0
    if doc.startswith("= "):
        n = len(data[doc[2:]])
        allowed = {n}
    elif ".." in doc:
        lo, hi = map(int, doc.split(".."))
        allowed = set(range(lo, hi + 1))
    else:
        allowed = {int(x) for x in doc.split(" \\| ")}
    for n in range(0, 66):
        if n not in allowed:
            assert _reason(cls, _payload(msg, name, [item] * n)) == "length", f"{name} with {n} items"
    assert len(data[name]) in allowed


def test_every_documented_key_has_a_schema_and_vice_versa():
    documented = set(parse_doc())
    in_code = {s.template for s in STREAMS}
    assert documented - in_code == set(), "documented but no schema in code"
    assert in_code - documented == set(), "schema in code but not documented"


@pytest.mark.parametrize("spec", STREAMS, ids=lambda s: s.template)
def test_stream_matches_doc(spec):
    doc = parse_doc()[spec.template]
    cls = spec.schema
    assert doc["schema"] == cls.SCHEMA
    assert doc["version"] == cls.VERSION
    expected_qos = (f"priority {str(spec.priority).split('.')[-1]}, congestion "
                    f"{str(spec.congestion).split('.')[-1]}, express {str(spec.express).lower()}, "
                    f"reliability {'reliable' if spec.reliable else 'best effort'}")
    assert doc["qos"] == expected_qos
    names = [f.name for f in msgspec.structs.fields(cls) if f.name not in HEADER]
    assert list(doc["fields"]) == names, "field names or order differ"
    info = {f.name: f.type for f in msgspec.inspect.type_info(cls).fields}
    msg = _samples()[cls.SCHEMA]
    for name, cells in doc["fields"].items():
        meta = info[name]
        assert cells["meaning"] == (meta.extra_json_schema or {}).get("description"), f"{name} meaning"
        assert cells["unit"] == ((meta.extra or {}).get("unit") or "-"), f"{name} unit"
        _check_length(msg, name, cells)
        _check_range(msg, name, cells, cls.SCHEMA)


def test_header_matches_doc():
    header = parse_header()
    assert list(header) == list(HEADER)
    lo, hi = map(int, header["v"]["range"].split(" .. "))
    msg = _samples()["glove.joints"]
    for spec in STREAMS:
        assert lo <= spec.schema.VERSION <= hi
    assert _reason(type(msg), _payload(msg, "v", msg.VERSION + 1)) == "version"
    for name in HEADER[1:]:
        _check_range(msg, name, header[name], "header")


def test_glove_joint_order_documented():
    text = DOC.read_text()
    rows = re.findall(r"^\| (\d+) \| `([a-z_]+)` \|", text, re.M)
    assert [name for _, name in rows] == list(GLOVE_JOINTS)
    assert [int(i) for i, _ in rows] == list(range(20))
