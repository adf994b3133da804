"""Bad rig files, calibration files and --port values: one clear line and exit 2, never a traceback."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cdf_cli.launch.rig import NodeEntry, Rig, load_rig, parse_rig
from cdf_fabric.errors import ConfigError
from glove_bridge.calibration import GloveCalibration, load_calibration
from hand_bridges.transport import CanPort

REPO = Path(__file__).resolve().parents[1]
GOOD_RIG = (REPO / "rigs" / "bimanual-ry-h2.toml").read_text()


def cdf(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cdf_cli", *args], capture_output=True, text=True, timeout=60)


def write_rig(tmp_path: Path, text: str | bytes) -> Path:
    path = tmp_path / "rig.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path


MINIMAL = '[hosts.local]\nconnect = ["tcp/127.0.0.1:7447"]\n'

BAD_RIGS = {
    "nodes given as numbers": ("nodes = [1, 2]\n" + MINIMAL, "nodes[0]: expected a table, got int 1"),
    "side a number": (MINIMAL + '[[nodes]]\nname = "g"\nkind = "glove"\nhost = "local"\nside = 5\nport = "/dev/x"\n',
                      "side: expected one of left, right, got int 5"),
    "args a string": (MINIMAL + '[[nodes]]\nname = "m"\nkind = "monitor"\nhost = "local"\nargs = "--save x.rrd"\n',
                      "args: expected a list of strings"),
    "connect a string": ('[hosts.local]\nconnect = "tcp/127.0.0.1:7447"\n'
                         '[[nodes]]\nname = "m"\nkind = "monitor"\nhost = "local"\n',
                         "[hosts.local] connect: expected a list of strings"),
    "glove without side": (MINIMAL + '[[nodes]]\nname = "g"\nkind = "glove"\nhost = "local"\nport = "/dev/x"\n',
                           "a glove node needs `side`"),
    "side on a monitor": (MINIMAL + '[[nodes]]\nname = "m"\nkind = "monitor"\nhost = "local"\nside = "left"\n',
                          "`side` is not used by a monitor node"),
    "port a number": (MINIMAL + '[[nodes]]\nname = "g"\nkind = "glove"\nhost = "local"\nside = "left"\nport = 3\n',
                      "port: expected a string, got int 3"),
    "typo in a key": (MINIMAL + '[[nodes]]\nname = "m"\nkind = "monitor"\nhost = "local"\narg = ["-v"]\n',
                      "unknown key(s) arg"),
    "rig a string": ('rig = "x"\n' + MINIMAL, "[rig]: expected a table"),
}


@pytest.mark.parametrize("case", sorted(BAD_RIGS))
def test_bad_rig_files_raise_one_clear_config_error(tmp_path: Path, case: str) -> None:
    text, message = BAD_RIGS[case]
    with pytest.raises(ConfigError) as err:
        load_rig(write_rig(tmp_path, text))
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_non_utf8_rig_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="is not UTF-8 text"):
        load_rig(write_rig(tmp_path, MINIMAL.encode() + b'# caf\xe9\n'))


@pytest.mark.parametrize("text", [BAD_RIGS["args a string"][0], b"\xff\xfe not utf-8"])
def test_cdf_launch_exits_2_with_one_line(tmp_path: Path, text) -> None:
    run = cdf("launch", str(write_rig(tmp_path, text)), "--host", "local", "--dry-run")
    assert run.returncode == 2, run.stdout + run.stderr
    assert run.stderr.startswith("cdf launch: error: ") and run.stderr.count("\n") == 1, run.stderr
    assert run.stdout == ""


@pytest.mark.parametrize("port", ["can:", "can:virtual", "can::can0", "can:virtual:", "can"])
def test_can_port_parser_names_the_expected_form(port: str) -> None:
    with pytest.raises(ConfigError, match="a CAN port is can:INTERFACE:CHANNEL"):
        CanPort.parse(port)
    assert CanPort.parse("can:virtual:bench") == CanPort("virtual", "bench")
    assert CanPort.parse("can:socketcan:can0:x") == CanPort("socketcan", "can0:x")


def test_can_port_without_interface_and_channel_exits_2() -> None:
    port = "can:"
    run = cdf("hand", "ry-h2", "--side", "left", "--port", port)
    assert run.returncode == 2, run.stdout + run.stderr
    assert "a CAN port is can:INTERFACE:CHANNEL" in run.stderr and "Traceback" not in run.stderr
    assert run.stderr.count("\n") == 1


def _calibration(tmp_path: Path) -> tuple[Path, dict]:
    path = tmp_path / "cal.json"
    GloveCalibration(side="left").save(path)
    return path, json.loads(path.read_text())


@pytest.mark.parametrize("value,message", [("1.5", "expected a number, got str '1.5'"),
                                           ([1.0], "expected a number, got list [1.0]"),
                                           (True, "expected a number, got bool True"),
                                           ("abc", "expected a number, got str 'abc'")])
def test_calibration_with_a_non_number_is_refused(tmp_path: Path, value, message: str) -> None:
    path, data = _calibration(tmp_path)
    data["joints"]["index_mcp"]["scale"] = value
    path.write_text(json.dumps(data))
    with pytest.raises(ConfigError) as err:
        load_calibration(path)
    assert f"joints.index_mcp.scale: {message}" in str(err.value)


def test_calibration_joint_given_as_a_list_is_refused(tmp_path: Path) -> None:
    path, data = _calibration(tmp_path)
    data["joints"]["index_mcp"] = [1.0, 0.0]
    path.write_text(json.dumps(data))
    with pytest.raises(ConfigError, match="joints.index_mcp: expected a table"):
        load_calibration(path)


# --- property tests: any mutation of a valid file parses or raises ConfigError, nothing else ----------

JSONISH = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=8),
                       lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner,
                                                                                   max_size=3), max_leaves=6)


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, (*prefix, i))


def _mutate(doc, path, value, delete: bool):
    if not path:
        return value
    parent = doc
    for key in path[:-1]:
        parent = parent[key]
    if delete:
        del parent[path[-1]]
    else:
        parent[path[-1]] = value
    return doc


def _check_rig(rig: Rig) -> None:
    assert isinstance(rig.name, str) and isinstance(rig.namespace, str)
    for host in rig.hosts.values():
        assert all(isinstance(ep, str) for eps in host.values() for ep in eps)
    for node in rig.nodes:
        assert isinstance(node, NodeEntry)
        assert all(isinstance(a, str) for a in node.args)
        for name in ("name", "kind", "host"):
            assert isinstance(getattr(node, name), str)
        for name in ("side", "port", "hand", "calibration", "source", "link"):
            assert getattr(node, name) is None or isinstance(getattr(node, name), str)


@settings(max_examples=300, deadline=None)
@given(data=st.data(), value=JSONISH, delete=st.booleans())
def test_mutated_rig_content_parses_or_raises_config_error(data, value, delete: bool) -> None:
    """Any value anywhere in a valid rig (or a key removed): a well-typed Rig or one ConfigError line."""
    doc = tomllib.loads(GOOD_RIG)
    path = data.draw(st.sampled_from(list(_paths(doc))[1:]))
    try:
        rig = parse_rig(_mutate(doc, path, value, delete), "rig.toml")
    except ConfigError as exc:
        assert "\n" not in str(exc)
        return
    _check_rig(rig)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(raw=st.binary(max_size=64), at=st.integers(min_value=0, max_value=10_000))
def test_byte_mutated_rig_files_parse_or_raise_config_error(tmp_path_factory, raw: bytes, at: int) -> None:
    blob = GOOD_RIG.encode()
    at %= len(blob)
    file = tmp_path_factory.mktemp("rig") / "rig.toml"
    file.write_bytes(blob[:at] + raw + blob[at + len(raw):])
    try:
        _check_rig(load_rig(file))
    except ConfigError:
        pass


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data(), value=JSONISH, delete=st.booleans())
def test_mutated_calibration_files_load_or_raise_config_error(tmp_path_factory, data, value, delete: bool) -> None:
    base = tmp_path_factory.mktemp("cal") / "cal.json"
    GloveCalibration(side="right").save(base)
    doc = json.loads(base.read_text())
    path = data.draw(st.sampled_from(list(_paths(doc))[1:]))
    base.write_text(json.dumps(_mutate(doc, path, value, delete)))
    try:
        cal = load_calibration(base)
    except ConfigError:
        return
    assert isinstance(cal.side, str)
    assert all(isinstance(getattr(c, f), float) for c in cal.joints.values() for f in ("scale", "offset", "lo", "hi"))


def test_number_records_refuses_missing_unknown_and_non_numbers():
    from dataclasses import dataclass

    from cdf_fabric.config_check import number_records

    @dataclass
    class Fit:
        scale: float = 1.0
        offset: float = 0.0

    assert number_records({"a": {"scale": 2}, "b": {}}, ("a", "b"), Fit, "f: fits", "finger") == \
        {"a": Fit(2.0, 0.0), "b": Fit()}
    for data, match in (({"a": {}}, r"f: fits: table incomplete \(finger b missing\)"),
                        ({"a": {}, "b": {"scal": 1}}, r"f: fits.b: unknown key\(s\) scal"),
                        ({"a": {}, "b": {"scale": "2"}}, r"f: fits.b.scale: expected a number"),
                        ({"a": {}, "b": {"scale": float("nan")}}, r"f: fits.b.scale: expected a finite number"),
                        ({"a": {}, "b": [1]}, r"f: fits.b: expected a table"),
                        ([1], r"f: fits: expected a table")):
        with pytest.raises(ConfigError, match=match):
            number_records(data, ("a", "b"), Fit, "f: fits", "finger")
