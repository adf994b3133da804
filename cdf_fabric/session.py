"""Zenoh session from a typed config, and the flags every `cdf` subcommand shares.

Precedence: command line > environment (CDF_ZENOH_*) > config file (--config)
> built-in defaults.  Multicast scouting is off unless asked for
(--multicast-scouting), so a node only talks to the endpoints it is given.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from dataclasses import dataclass, field

import zenoh

from .errors import ConfigError, FabricConnectError

log = logging.getLogger(__name__)

DEFAULT_ROUTER = "tcp/127.0.0.1:7447"
MODES = ("peer", "client", "router")

ENV_MODE = "CDF_ZENOH_MODE"
ENV_CONNECT = "CDF_ZENOH_CONNECT"      # comma-separated endpoints
ENV_LISTEN = "CDF_ZENOH_LISTEN"        # comma-separated endpoints
ENV_NAMESPACE = "CDF_NAMESPACE"
ENV_CONFIG = "CDF_ZENOH_CONFIG"


@dataclass
class ZenohConfig:
    """How a node joins the fabric.

    mode:      peer | client | router.  Nodes default to client of a router.
    connect:   endpoints to connect to (client default: the local router).
    listen:    endpoints to listen on (router default: tcp/127.0.0.1:7447).
    namespace: rig namespace prefixed to every key (e.g. "lab1/rig2").
    config_file: a Zenoh JSON5 file used as the base configuration.
    multicast_scouting: enable Zenoh multicast discovery (off by default).
    """

    mode: str = "client"
    connect: list[str] = field(default_factory=list)
    listen: list[str] = field(default_factory=list)
    namespace: str = ""
    config_file: str = ""
    multicast_scouting: bool = False

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ConfigError(f"--mode must be one of {MODES}, got {self.mode!r}")
        ns = self.namespace.strip("/")
        if any(c in ns for c in "*$?#") or "//" in ns:
            raise ConfigError(f"--namespace {self.namespace!r} must be a plain key (no wildcards)")
        self.namespace = ns

    def effective_connect(self) -> list[str]:
        if self.connect:
            return list(self.connect)
        return [DEFAULT_ROUTER] if self.mode == "client" else []

    def effective_listen(self) -> list[str]:
        if self.listen:
            return list(self.listen)
        return [DEFAULT_ROUTER] if self.mode == "router" else []

    def to_zenoh(self) -> zenoh.Config:
        """Build the zenoh.Config this describes."""
        if self.config_file:
            try:
                conf = zenoh.Config.from_file(self.config_file)
            except Exception as exc:
                raise ConfigError(f"cannot load Zenoh config {self.config_file}: {exc}") from exc
        else:
            conf = zenoh.Config()
        try:
            conf.insert_json5("mode", json.dumps(self.mode))
            conf.insert_json5("scouting/multicast/enabled", json.dumps(self.multicast_scouting))
            # with a config file its endpoints stand unless given explicitly; otherwise the defaults apply
            connect = self.connect if self.config_file else self.effective_connect()
            listen = self.listen if self.config_file else self.effective_listen()
            if connect or not self.config_file:
                conf.insert_json5("connect/endpoints", json.dumps(connect))
            if listen or not self.config_file:
                conf.insert_json5("listen/endpoints", json.dumps(listen))
            if self.namespace:
                conf.insert_json5("namespace", json.dumps(self.namespace))
            if self.mode == "router" and not self.config_file:
                # Zenoh's open waits scouting/delay (500 ms) for peers to be found before it returns: a
                # router originates no data, so it need not wait (peers keep the delay)
                conf.insert_json5("scouting/delay", "0")
        except Exception as exc:
            raise ConfigError(f"invalid Zenoh setting: {exc}") from exc
        return conf

    def describe(self) -> str:
        parts = [f"mode={self.mode}"]
        if self.config_file:
            parts.append(f"config={self.config_file}")
        if self.effective_connect():
            parts.append("connect=" + ",".join(self.effective_connect()))
        if self.effective_listen():
            parts.append("listen=" + ",".join(self.effective_listen()))
        if self.namespace:
            parts.append(f"namespace={self.namespace}")
        return " ".join(parts)


_LOOPBACK_HOSTS = ("localhost", "::1", "[::1]")
_SECURE_PROTOCOLS = ("tls", "quic")


def insecure_listen_endpoints(cfg: ZenohConfig) -> list[str]:
    """Listen endpoints reachable from other hosts without TLS (not loopback, not tls/quic)."""
    out = []
    for ep in cfg.effective_listen():
        proto, _, address = ep.partition("/")
        host = address.split("#")[0].rpartition(":")[0] if ":" in address else address
        loopback = host in _LOOPBACK_HOSTS or host.startswith("127.")
        if proto.lower() not in _SECURE_PROTOCOLS and not loopback:
            out.append(ep)
    return out


def open_session(cfg: ZenohConfig) -> zenoh.Session:
    """Open a Zenoh session; raise FabricConnectError with what to check when it fails.

    Warns (log and stderr) when it listens beyond loopback without TLS.
    """
    for ep in insecure_listen_endpoints(cfg):
        msg = (f"WARNING: listening on {ep} without TLS: any host that reaches this port can read and "
               "command the rig. Use `cdf certs` for TLS with access control (docs/deploy.md), "
               "or listen on 127.0.0.1.")
        log.warning(msg)
        print(f"cdf: {msg}", file=sys.stderr, flush=True)
    conf = cfg.to_zenoh()
    try:
        return zenoh.open(conf)
    except Exception as exc:
        endpoints = cfg.effective_connect() or cfg.effective_listen()
        where = ", ".join(endpoints) or "(no endpoint)"
        if cfg.mode == "client":
            hint = (f"cannot reach a Zenoh router at {where}. Check that `cdf router --listen {endpoints[0] if endpoints else DEFAULT_ROUTER}` "
                    "(or another router) is running there, that the address and port are right, "
                    "and that no firewall blocks the port.")
        else:
            hint = (f"cannot open a {cfg.mode} session on {where}: is the port already in use, "
                    "or the address not one of this machine's?")
        raise FabricConnectError(f"{hint} (zenoh: {exc})") from exc


def _split_env(name: str) -> list[str]:
    value = os.environ.get(name, "")
    return [item.strip() for item in value.split(",") if item.strip()]


def add_zenoh_args(parser: argparse.ArgumentParser, default_mode: str = "client") -> None:
    """Add the shared Zenoh flags to a subcommand's parser."""
    group = parser.add_argument_group("zenoh")
    group.add_argument("--mode", choices=MODES, default=None,
                       help=f"Zenoh session mode (default {default_mode}; env {ENV_MODE})")
    group.add_argument("--connect", action="append", default=None, metavar="ENDPOINT",
                       help=f"endpoint to connect to, repeatable (client default {DEFAULT_ROUTER}; env {ENV_CONNECT})")
    group.add_argument("--listen", action="append", default=None, metavar="ENDPOINT",
                       help=f"endpoint to listen on, repeatable (env {ENV_LISTEN})")
    group.add_argument("--namespace", default=None, metavar="NS",
                       help=f"rig namespace prefixed to every key (env {ENV_NAMESPACE})")
    group.add_argument("--config", dest="zenoh_config", default=None, metavar="FILE.json5",
                       help=f"Zenoh JSON5 config used as the base (env {ENV_CONFIG})")
    group.add_argument("--multicast-scouting", action="store_true",
                       help="enable Zenoh multicast discovery (off by default)")
    parser.set_defaults(_zenoh_default_mode=default_mode)


def zenoh_config_from_args(args: argparse.Namespace) -> ZenohConfig:
    """ZenohConfig from parsed flags, falling back to the environment, then defaults."""
    default_mode = getattr(args, "_zenoh_default_mode", "client")
    return ZenohConfig(
        mode=args.mode or os.environ.get(ENV_MODE) or default_mode,
        connect=args.connect or _split_env(ENV_CONNECT),
        listen=args.listen or _split_env(ENV_LISTEN),
        namespace=args.namespace if args.namespace is not None else os.environ.get(ENV_NAMESPACE, ""),
        config_file=args.zenoh_config or os.environ.get(ENV_CONFIG, ""),
        multicast_scouting=bool(args.multicast_scouting),
    )
