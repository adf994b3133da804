"""keyexprs.md and the code's stream registry must describe the same contract."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from cdf_fabric.contract import field_row
from cdf_fabric.joints import GLOVE_JOINTS
from cdf_fabric.streams import STREAMS

DOC = Path(__file__).resolve().parent.parent / "keyexprs.md"


def parse_doc() -> dict[str, dict]:
    """Map key template -> {schema, version, qos, fields: {name: row}} from keyexprs.md."""
    text = DOC.read_text()
    sections = re.split(r"^### `([^`]+)`\s*$", text, flags=re.M)
    out: dict[str, dict] = {}
    for key, body in zip(sections[1::2], sections[2::2], strict=True):
        schema = re.search(r"^- schema: `([^`]+)` version (\d+)", body, re.M)
        qos = re.search(r"^- qos: (.+)$", body, re.M)
        rows = [line.strip() for line in body.splitlines() if line.startswith("| `")]
        fields = {re.match(r"\| `([^`]+)`", row).group(1): row for row in rows}
        out[key] = {
            "schema": schema.group(1) if schema else None,
            "version": int(schema.group(2)) if schema else None,
            "qos": qos.group(1).strip() if qos else None,
            "fields": fields,
        }
    return out


def test_every_documented_key_has_a_schema_and_vice_versa():
    documented = set(parse_doc())
    in_code = {s.template for s in STREAMS}
    assert documented - in_code == set(), "documented but no schema in code"
    assert in_code - documented == set(), "schema in code but not documented"


@pytest.mark.parametrize("spec", STREAMS, ids=lambda s: s.template)
def test_stream_matches_doc(spec):
    doc = parse_doc()[spec.template]
    assert doc["schema"] == spec.schema.SCHEMA
    assert doc["version"] == spec.schema.VERSION
    expected_qos = (f"priority {str(spec.priority).split('.')[-1]}, congestion "
                    f"{str(spec.congestion).split('.')[-1]}, express {str(spec.express).lower()}")
    assert doc["qos"] == expected_qos
    assert list(doc["fields"]) == [f.name for f in spec.schema.FIELDS], "field names or order differ"
    for f in spec.schema.FIELDS:
        assert doc["fields"][f.name] == field_row(f), f"{spec.template} field {f.name} differs"


def test_glove_joint_order_documented():
    text = DOC.read_text()
    rows = re.findall(r"^\| (\d+) \| `([a-z_]+)` \|", text, re.M)
    assert [name for _, name in rows] == list(GLOVE_JOINTS)
    assert [int(i) for i, _ in rows] == list(range(20))
