"""Rig files: which nodes run on which host, and the argv each becomes.

    [rig]
    name = "bimanual-ry-h2"
    namespace = "lab1/rig1"          # optional

    [hosts.robot]
    listen = ["tcp/0.0.0.0:7447"]    # the router's endpoints (router host)
    [hosts.laptop]
    connect = ["tcp/192.168.10.2:7447"]

    [[nodes]]
    name = "glove-left"              # unique
    kind = "glove"                   # router | glove | hand | haptics | tracker | camera | monitor | record
                                     # | arm (source = its backend: zenoh | emulated)
                                     # | emulate-glove | emulate-hand | emulate-arm
    host = "laptop"
    side = "left"
    port = "/dev/ttyUSB0"
    calibration = "calib/glove-left.json"
    args = ["--follow-rate", "100"]  # any extra flags, passed through

Every node of a host connects to that host's `connect` endpoints (the
router node listens on its host's `listen` endpoints); `--connect` /
`--listen` / `--namespace` given to `cdf launch` override the file.
Every value is type-checked (cdf_fabric.config_check): a wrong type, a
missing `side` on a glove or hand, or an unknown key is one ConfigError line.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from cdf_fabric import config_check as cc
from cdf_fabric.errors import ConfigError
from cdf_fabric.hands import DEFAULT_HAND
from cdf_fabric.heartbeat import heartbeat_path
from cdf_fabric.node import NodeIdentity
from cdf_fabric.streams import check_name

from .supervisor import ChildSpec, cdf_argv

KINDS = ("router", "glove", "hand", "haptics", "tracker", "camera", "monitor", "record", "arm", "emulate-glove",
         "emulate-hand", "emulate-arm")
READY = {"router": "listening", "emulate-glove": "ready", "emulate-hand": "ready", "glove": "running",
         "hand": "running", "haptics": "running", "tracker": "running", "camera": "-> camera/",
         "monitor": "cdf monitor", "record": "ready", "arm": "running", "emulate-arm": "running"}
# Hang timeouts that differ from the supervisor's: the monitor runs niced and drops what it cannot
# draw, so on a saturated machine its loop may get no CPU for seconds; that is starvation, not a hang.
# Its stop (the last rows written, rerun and Zenoh closed) is as slow, for the same reason.
# cdf sim is CPU-bound (physics): on a saturated machine it is starved, not hung, for seconds at a time.
# The monitor's 30 s: twice a demo on a saturated 2-core machine (tests running beside it) saw its niced
# loop go 15 s without a beat and be killed, losing the recording; it drives nothing, so a real hang may
# take that long to be caught.
HANG_TIMEOUT_S = {"monitor": 30.0, "sim": 10.0,
                  "sim-camera": 10.0}    # niced, and one render of a starved sim camera took over 3 s
# Ready times that differ from the supervisor's 20 s: a niced sim camera compiles the scene (hands, arms) and
# its renderers before its first frame; among the sim rig's ~18 starting processes on 2 cores that took longer.
READY_TIMEOUT_S = {"sim-camera": 60.0}
# The recorder's stop writes the episode still queued (its videos drained from the encoders first).
STOP_TIMEOUT_S = {"monitor": 15.0, "record": 60.0}
# The fabric identity (device name) of each kind that runs a node; emulators are not on the fabric.
DEVICE = {"router": "router", "glove": "glove", "hand": "hand", "haptics": "haptics", "tracker": "tracker",
          "camera": "camera", "monitor": "monitor", "record": "recorder", "arm": "arm_teleop"}
# Which sides a kind accepts, and whether it needs one.
SIDES = {"glove": (("left", "right"), True), "hand": (("left", "right"), True), "arm": (("left", "right"), True),
         "emulate-arm": (("left", "right"), True),
         "haptics": (("left", "right", "both"), False)}
OPTIONAL_TEXT = ("port", "hand", "calibration", "source", "link")


@dataclass
class NodeEntry:
    name: str
    kind: str
    host: str
    side: str | None = None
    port: str | None = None
    hand: str | None = None
    calibration: str | None = None
    source: str | None = None
    link: str | None = None
    args: list[str] = field(default_factory=list)


@dataclass
class Rig:
    name: str
    namespace: str
    hosts: dict[str, dict]
    nodes: list[NodeEntry]


def load_rig(path: str | Path) -> Rig:
    """Read and check a rig file; ConfigError (one line naming the place) on anything malformed."""
    text = cc.read_text(path, "rig file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"rig file {path} is not valid TOML: {exc}") from exc
    return parse_rig(data, str(path))


def parse_rig(data: dict, path: str) -> Rig:
    """Check the content of a rig file (`path` names it in errors)."""
    cc.known_keys(data, ("rig", "hosts", "nodes"), f"{path}")
    rig = cc.table(data.get("rig", {}), f"{path}: [rig]")
    cc.known_keys(rig, ("name", "namespace"), f"{path}: [rig]")
    hosts: dict[str, dict] = {}
    for host, raw in cc.table(data.get("hosts", {}), f"{path}: [hosts]").items():
        where = f"{path}: [hosts.{cc.show(host)}]"
        h = cc.table(raw, where)
        cc.known_keys(h, ("connect", "listen"), where)
        hosts[host] = {k: cc.string_list(v, f"{where} {k}") for k, v in h.items()}
    nodes = []
    names = set()
    for i, raw in enumerate(cc.table_list(data.get("nodes", []), f"{path}: nodes")):
        entry = _node_entry(raw, f"{path}: node {cc.show(raw['name'])}" if isinstance(raw.get("name"), str)
                            else f"{path}: node #{i + 1}")
        if entry.host not in hosts:
            raise ConfigError(f"{path}: node {cc.show(entry.name)} runs on unknown host {entry.host!r} "
                              f"(hosts: {sorted(hosts)})")
        if entry.name in names:
            raise ConfigError(f"{path}: node name {cc.show(entry.name)} used twice")
        names.add(entry.name)
        nodes.append(entry)
    name = cc.string(rig.get("name", Path(path).stem), f"{path}: [rig] name")
    namespace = cc.string(rig.get("namespace", ""), f"{path}: [rig] namespace")
    return Rig(name=name, namespace=namespace, hosts=hosts, nodes=nodes)


def _node_entry(raw: dict, where: str) -> NodeEntry:
    cc.known_keys(raw, NodeEntry.__dataclass_fields__, where)
    for key in ("name", "kind", "host"):
        if key not in raw:
            raise ConfigError(f"{where}: `{key}` is missing")
    kind = cc.choice(raw["kind"], KINDS, f"{where} kind")
    entry = NodeEntry(name=cc.string(raw["name"], f"{where} name"), kind=kind,
                      host=cc.string(raw["host"], f"{where} host"),
                      args=cc.string_list(raw.get("args", []), f"{where} args"),
                      **{k: cc.optional_string(raw.get(k), f"{where} {k}") for k in OPTIONAL_TEXT})
    if kind == "camera":                 # a camera's name fills the side slot: camera/<name>/color
        if "side" not in raw:
            raise ConfigError(f"{where}: a camera node needs `side`, the camera's name (e.g. head)")
        try:
            entry.side = check_name(cc.string(raw["side"], f"{where} side"))
        except ConfigError as exc:
            raise ConfigError(f"{where} side: {exc}") from exc
    elif "side" in raw:
        if kind not in SIDES:
            raise ConfigError(f"{where}: `side` is not used by a {kind} node")
        entry.side = cc.choice(raw["side"], SIDES[kind][0], f"{where} side")
    elif kind in SIDES and SIDES[kind][1]:
        raise ConfigError(f"{where}: a {kind} node needs `side` ({' or '.join(SIDES[kind][0])})")
    return entry


def node_argv(node: NodeEntry, connect: list[str], listen: list[str], namespace: str) -> list[str]:
    """The `cdf` command line of one node."""
    ns = ["--namespace", namespace] if namespace else []
    zc = [a for ep in connect for a in ("--connect", ep)] + ns
    side = ["--side", node.side] if node.side else []
    k = node.kind
    if k == "router":
        args = ["router", *[a for ep in listen for a in ("--listen", ep)], *ns]
    elif k == "emulate-glove":
        args = ["emulate", "glove", "--link", _need(node, "link")]
    elif k == "emulate-hand":
        args = ["emulate", "hand", node.hand or DEFAULT_HAND, "--link", _need(node, "link")]
    elif k == "glove":
        args = ["glove", *side, "--port", _need(node, "port"), *zc]
        if node.calibration:
            args += ["--calibration", node.calibration]
    elif k == "hand":
        args = ["hand", node.hand or DEFAULT_HAND, *side, *zc]
        if node.port:
            args += ["--port", node.port]
    elif k == "haptics":
        args = ["haptics", *side, *zc]
    elif k == "tracker":
        args = ["tracker", "--source", node.source or "emulated", *zc]
    elif k == "camera":     # the camera's name is the node's `side` slot: camera/<side>/color
        args = ["camera", "--name", _need(node, "side"), "--source", node.source or "emulated", *zc]
    elif k == "arm":        # `source` is the backend: emulated (in-process arm) or zenoh (the lab's driver)
        args = ["arm", *side, "--backend", node.source or "zenoh", *zc]
    elif k == "emulate-arm":
        args = ["emulate", "arm", *side, *zc]
    elif k == "monitor":
        args = ["monitor", *zc]
    else:  # record
        args = ["record", *zc]
    return cdf_argv(*args, *node.args)


def allowances(kind: str, source: str | None = None) -> dict[str, float | None]:
    """ChildSpec's ready, hang and stop timeouts for a node (None: the supervisor's own), keyed by its
    kind; a simulated camera (a renderer) has its own."""
    key = "sim-camera" if kind == "camera" and source == "sim" else kind
    return {"ready_timeout_s": READY_TIMEOUT_S.get(key), "hang_timeout_s": HANG_TIMEOUT_S.get(key),
            "stop_timeout_s": STOP_TIMEOUT_S.get(key)}


def _need(node: NodeEntry, what: str) -> str:
    value = getattr(node, what)
    if not value:
        raise ConfigError(f"node {node.name} ({node.kind}) needs `{what}`")
    return value


def host_children(rig: Rig, host: str, connect: list[str] | None = None, listen: list[str] | None = None,
                  namespace: str | None = None) -> list[ChildSpec]:
    """This host's share of the rig, emulators and the router first."""
    if host not in rig.hosts:
        raise ConfigError(f"host {host!r} is not in the rig (hosts: {sorted(rig.hosts)})")
    h = rig.hosts[host]
    connect = connect or list(h.get("connect", [])) or ["tcp/127.0.0.1:7447"]
    listen = listen or list(h.get("listen", [])) or ["tcp/127.0.0.1:7447"]
    ns = rig.namespace if namespace is None else namespace
    order = {"router": 0, "emulate-glove": 1, "emulate-hand": 1}
    nodes = sorted((n for n in rig.nodes if n.host == host), key=lambda n: order.get(n.kind, 2))
    if not nodes:
        raise ConfigError(f"no node of the rig runs on host {host!r}")
    return [ChildSpec(n.name, node_argv(n, connect, listen, ns), ready=READY[n.kind], heartbeat=node_heartbeat(n, ns),
                      **allowances(n.kind, n.source))
            for n in nodes]


def node_heartbeat(node: NodeEntry, namespace: str) -> Path | None:
    """The heartbeat file the node will write (None for emulators, which are not fabric nodes)."""
    device = DEVICE.get(node.kind)
    return None if device is None else heartbeat_path(NodeIdentity(device, node.side or "both"), namespace)
