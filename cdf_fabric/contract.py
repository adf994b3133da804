"""Render the stream registry as the markdown tables of keyexprs.md.

Everything in a field row comes from the message structs' own metadata
(`msgspec.inspect`): type, length, unit, range, meaning.
`python -m cdf_fabric.contract --write keyexprs.md` rewrites the blocks between
the HEADER and CONTRACT markers of keyexprs.md (the rest is hand-written), and
`tests/test_keyexprs_contract.py` checks the document against the code's
behaviour without using this renderer.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import msgspec.inspect as mi

from .schema import FLOAT_MAX, MAX_ARRAY, MAX_PAYLOAD, MAX_VERSION, UINT64_MAX, Message
from .streams import STREAMS, StreamSpec

BEGIN = "<!-- CONTRACT:BEGIN -->"
END = "<!-- CONTRACT:END -->"
HEADER_BEGIN = "<!-- HEADER:BEGIN -->"
HEADER_END = "<!-- HEADER:END -->"
TABLE_HEAD = ["| field | type | length | unit | range | meaning |", "| --- | --- | --- | --- | --- | --- |"]
_SCALARS = {mi.FloatType: "float", mi.IntType: "int", mi.BoolType: "bool", mi.StrType: "str", mi.LiteralType: "str",
            mi.BytesType: "bytes"}


def _num(x: float | None, default: str) -> str:
    if x is None:
        return default
    if abs(x) == FLOAT_MAX:
        return "-max" if x < 0 else "max"
    if isinstance(x, int) or float(x).is_integer():
        return str(int(x))
    return repr(float(x))


def _scalar_range(t: Any) -> str:
    if isinstance(t, mi.LiteralType):
        return " \\| ".join(v if v else "''" for v in t.values)
    if isinstance(t, mi.FloatType):
        return f"{_num(t.ge, '-max')} .. {_num(t.le, 'max')}"
    if isinstance(t, mi.IntType):
        return f"{_num(t.ge, '-9223372036854775808')} .. {_num(t.le, str(UINT64_MAX))}"
    return "-"


def field_cells(info: mi.Field) -> tuple[str, str, str, str, str]:
    """(type, length, unit, range, meaning) of one struct field."""
    t, extra, doc = info.type, {}, ""
    if isinstance(t, mi.Metadata):
        extra = t.extra or {}
        doc = (t.extra_json_schema or {}).get("description", "")
        t = t.type
    length = "-"
    if isinstance(t, mi.ListType):
        if "same_length_as" in extra:
            length = f"= {extra['same_length_as']}"
        elif "lengths" in extra:
            length = " \\| ".join(str(n) for n in extra["lengths"])
        elif t.min_length == t.max_length and t.min_length is not None:
            length = str(t.min_length)
        else:
            length = f"{t.min_length or 0}..{t.max_length or MAX_ARRAY}"
        kind, value = _SCALARS[type(t.item_type)] + "[]", t.item_type
    elif isinstance(t, mi.DictType):
        kind, value = f"map[str,{_SCALARS[type(t.value_type)]}]", t.value_type
    else:
        kind, value = _SCALARS[type(t)], t
        if isinstance(t, mi.BytesType):
            length = f"{t.min_length or 0}..{t.max_length}"
    return kind, length, extra.get("unit") or "-", _scalar_range(value), doc


def field_row(info: mi.Field) -> str:
    kind, length, unit, rng, doc = field_cells(info)
    return f"| `{info.name}` | {kind} | {length} | {unit} | {rng} | {doc} |"


def payload_fields(schema: type[Message]) -> list[mi.Field]:
    """The struct's fields after the header, in wire order."""
    header = {f.name for f in mi.type_info(Message).fields}
    return [f for f in mi.type_info(schema).fields if f.name not in header]


def stream_section(spec: StreamSpec) -> str:
    lines = [
        f"### `{spec.template}`",
        "",
        f"- schema: `{spec.schema.SCHEMA}` version {spec.schema.VERSION}",
        f"- producer: {spec.producer}",
        f"- consumers: {spec.consumers}",
        f"- rate: {spec.rate}",
        f"- qos: priority {_enum(spec.priority)}, congestion {_enum(spec.congestion)}, "
        f"express {str(spec.express).lower()}, reliability {'reliable' if spec.reliable else 'best effort'}",
        *([f"- payload: <= {spec.schema.MAX_PAYLOAD_BYTES} bytes"] if spec.schema.MAX_PAYLOAD_BYTES != MAX_PAYLOAD else []),
        "",
        *TABLE_HEAD,
        *(field_row(f) for f in payload_fields(spec.schema)),
        "",
    ]
    return "\n".join(lines)


def _enum(value: object) -> str:
    return str(value).split(".")[-1]


def header_table() -> str:
    rows = [*TABLE_HEAD, f"| `v` | int | - | - | 0 .. {MAX_VERSION} | schema version |"]
    rows += [field_row(f) for f in mi.type_info(Message).fields]
    return "\n".join(rows)


def render() -> str:
    return "\n".join([BEGIN, "", *(stream_section(s) for s in STREAMS), END])


def splice(text: str) -> str:
    """`text` (keyexprs.md) with its generated blocks replaced; hand-written sections are kept."""
    for begin, end, body in ((HEADER_BEGIN, HEADER_END, f"{HEADER_BEGIN}\n{header_table()}\n{HEADER_END}"),
                             (BEGIN, END, render())):
        head, sep, rest = text.partition(begin)
        _, sep2, tail = rest.partition(end)
        if not (sep and sep2):
            raise SystemExit(f"keyexprs.md lacks the {begin} ... {end} markers")
        text = head + body + tail
    return text


def main(argv: list[str] | None = None) -> int:
    """Print the generated blocks, or rewrite them in place with `--write [keyexprs.md]`."""
    args = sys.argv[1:] if argv is None else argv
    if args[:1] == ["--write"]:
        path = Path(args[1] if len(args) > 1 else "keyexprs.md")
        path.write_text(splice(path.read_text()))
        print(f"wrote {path}")
        return 0
    print(header_table())
    print()
    print(render())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
