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
                                     # | emulate-glove | emulate-hand
    host = "laptop"
    side = "left"
    port = "/dev/ttyUSB0"
    calibration = "calib/glove-left.json"
    args = ["--rate", "250"]         # any extra flags, passed through

Every node of a host connects to that host's `connect` endpoints (the
router node listens on its host's `listen` endpoints); `--connect` /
`--listen` / `--namespace` given to `cdf launch` override the file.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from cdf_fabric.errors import ConfigError

from .supervisor import ChildSpec, cdf_argv

KINDS = ("router", "glove", "hand", "haptics", "tracker", "camera", "monitor", "record", "emulate-glove",
         "emulate-hand")
READY = {"router": "listening", "emulate-glove": "ready", "emulate-hand": "ready", "glove": "running",
         "hand": "running", "haptics": "running", "tracker": "running", "camera": "-> camera/", "monitor": "cdf monitor", "record": "ready"}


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
    try:
        data = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"cannot read rig file {path}: {exc}") from exc
    hosts = data.get("hosts", {})
    nodes = []
    names = set()
    for raw in data.get("nodes", []):
        try:
            entry = NodeEntry(**raw)
        except TypeError as exc:
            raise ConfigError(f"{path}: node {raw.get('name', '?')}: {exc}") from exc
        if entry.kind not in KINDS:
            raise ConfigError(f"{path}: node {entry.name}: kind {entry.kind!r} is not one of {KINDS}")
        if entry.host not in hosts:
            raise ConfigError(f"{path}: node {entry.name} runs on unknown host {entry.host!r} (hosts: {sorted(hosts)})")
        if entry.name in names:
            raise ConfigError(f"{path}: node name {entry.name} used twice")
        names.add(entry.name)
        nodes.append(entry)
    rig = data.get("rig", {})
    return Rig(name=rig.get("name", Path(path).stem), namespace=rig.get("namespace", ""), hosts=hosts, nodes=nodes)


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
        args = ["emulate", "hand", node.hand or "ry-h2", "--link", _need(node, "link")]
    elif k == "glove":
        args = ["glove", *side, "--port", _need(node, "port"), *zc]
        if node.calibration:
            args += ["--calibration", node.calibration]
    elif k == "hand":
        args = ["hand", node.hand or "ry-h2", *side, *zc]
        if node.port:
            args += ["--port", node.port]
    elif k == "haptics":
        args = ["haptics", *side, *zc]
    elif k == "tracker":
        args = ["tracker", "--source", node.source or "emulated", *zc]
    elif k == "camera":     # the camera's name is the node's `side` slot: camera/<side>/color
        args = ["camera", "--name", _need(node, "side"), "--source", node.source or "emulated", *zc]
    elif k == "monitor":
        args = ["monitor", *zc]
    else:  # record
        args = ["record", *zc]
    return cdf_argv(*args, *node.args)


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
    return [ChildSpec(n.name, node_argv(n, connect, listen, ns), ready=READY[n.kind]) for n in nodes]
