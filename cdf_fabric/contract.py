"""Render the stream registry as the markdown tables of keyexprs.md.

`python -m cdf_fabric.contract` prints the per-stream sections; keyexprs.md
embeds them between the CONTRACT markers and a test checks they agree.
"""

from __future__ import annotations

from .schema import HEADER_FIELDS, FieldSpec
from .streams import STREAMS, StreamSpec

BEGIN = "<!-- CONTRACT:BEGIN -->"
END = "<!-- CONTRACT:END -->"


def field_row(spec: FieldSpec) -> str:
    unit = spec.unit or "-"
    return f"| `{spec.name}` | {spec.kind} | {spec.length_text()} | {unit} | {spec.range_text()} | {spec.doc} |"


def stream_section(spec: StreamSpec) -> str:
    lines = [
        f"### `{spec.template}`",
        "",
        f"- schema: `{spec.schema.SCHEMA}` version {spec.schema.VERSION}",
        f"- producer: {spec.producer}",
        f"- consumers: {spec.consumers}",
        f"- rate: {spec.rate}",
        f"- qos: priority {_enum(spec.priority)}, congestion {_enum(spec.congestion)}, "
        f"express {str(spec.express).lower()}",
        "",
        "| field | type | length | unit | range | meaning |",
        "| --- | --- | --- | --- | --- | --- |",
        *(field_row(f) for f in spec.schema.FIELDS),
        "",
    ]
    return "\n".join(lines)


def _enum(value: object) -> str:
    return str(value).split(".")[-1]


def header_table() -> str:
    rows = ["| field | type | length | unit | range | meaning |", "| --- | --- | --- | --- | --- | --- |"]
    rows += [field_row(f) for f in HEADER_FIELDS]
    return "\n".join(rows)


def render() -> str:
    return "\n".join([BEGIN, "", *(stream_section(s) for s in STREAMS), END])


if __name__ == "__main__":
    print(header_table())
    print()
    print(render())
