"""Least privilege per role (cdf certs): a real TLS router with access control, one client per role.

Every check is made on the wire: a put must (or must not) reach a watcher, a
query must (or must not) be answered, a liveliness token must (or must not)
be seen. A denial is proven with a marker: the same client then does
something it is allowed to, and once the marker has arrived the denied
message, sent before it on the same link, has been judged by the router.
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time

import pytest
import zenoh

from cdf_fabric.security import ROLE_RIGHTS
from cdf_fabric.session import ZenohConfig, open_session

from .conftest import free_port, wait_for_line

NODES = {"router": "router", "glove": "glove", "haptics": "haptics", "hand": "hand", "tracker": "tracker",
         "armteleop": "arm_teleop", "armdriver": "arm", "camera": "camera", "recorder": "recorder",
         "replay": "replay", "sim": "sim", "handemu": "hand_emu", "operator": "operator", "monitor": "observer", "watcher": "observer",
         "laptop": "glove+haptics+tracker"}
OWN_STATUS = {"glove": "glove/left/status", "haptics": "haptics/both/status", "hand": "hand/left/status",
              "tracker": "tracker/both/status", "armteleop": "arm_teleop/left/status", "armdriver": "arm/left/status",
              "camera": "camera/head/status", "recorder": "recorder/both/status", "replay": "replay/both/status",
              "sim": "sim/both/status", "handemu": "hand_emu/left/status",
              "operator": "operator/both/status",
              "monitor": "monitor/both/status", "laptop": "glove/right/status"}


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("acl")
    port = free_port()
    args = [a for name, role in NODES.items() for a in ("--node", f"{name}:{role}")]
    out = subprocess.run([sys.executable, "-m", "cdf_cli", "certs", "--out", str(tmp / "lab"), *args,
                          "--listen", f"tls/127.0.0.1:{port}", "--connect", f"tls/localhost:{port}"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    router = subprocess.Popen([sys.executable, "-m", "cdf_cli", "router", "--config", str(tmp / "lab" / "router.json5")],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for_line(router, "listening", timeout=20)
        sessions: dict[str, zenoh.Session] = {}

        def session(name: str) -> zenoh.Session:
            if name not in sessions:
                sessions[name] = open_session(ZenohConfig(config_file=str(tmp / "lab" / f"{name}.json5")))
            return sessions[name]

        yield session
        for s in sessions.values():
            s.close()
    finally:
        router.terminate()
        router.wait(10)


class Watcher:
    """A subscriber to everything (observer certificate), ready once its own probe comes back."""

    def __init__(self, session: zenoh.Session):
        self.keys: list[str] = []
        self.lock = threading.Lock()
        # a channel, not a callback: no callback thread outlives a test, and `seen` drains it
        self.sub = session.declare_subscriber("**", zenoh.handlers.RingChannel(4096))
        deadline = time.monotonic() + 15
        while not self.seen("echo/both/status") and time.monotonic() < deadline:
            session.put("echo/both/status", b"probe")
            time.sleep(0.1)
        assert self.seen("echo/both/status"), "the watcher's subscription never became active"

    def seen(self, key: str) -> bool:
        with self.lock:
            while (sample := self.sub.try_recv()) is not None:
                self.keys.append(str(sample.key_expr))
            return key in self.keys

    def wait(self, key: str, timeout: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.seen(key):
                return True
            time.sleep(0.02)
        return False


@pytest.fixture(scope="module")
def watcher(lab):
    w = Watcher(lab("watcher"))   # its own session: a session delivers its own puts locally
    yield w
    w.sub.undeclare()


def put_allowed(lab, watcher, name: str, key: str) -> bool:
    """Put `key` from node `name`, then its own status as a marker; whether `key` got through."""
    session = lab(name)
    marker = OWN_STATUS[name]
    watcher.seen("")
    with watcher.lock:
        watcher.keys.clear()
    session.put(key, b"x")
    session.put(marker, b"marker")
    assert watcher.wait(marker), f"{name}'s own status (the marker) never arrived"
    return watcher.seen(key)


PUTS = [
    # role may publish its own family ...
    ("glove", "glove/left/joints", True), ("haptics", "haptics/left/command", True),
    ("hand", "hand/left/command", True), ("tracker", "tracker/left/pose", True),
    ("armteleop", "arm/left/command", True), ("armteleop", "teleop/left/clutch/state", True),
    ("armteleop", "lift/both/command", True), ("armdriver", "arm/left/state", True),
    ("camera", "camera/head/color", True), ("recorder", "recorder/events", True),
    ("laptop", "haptics/right/command", True), ("laptop", "glove/right/joints", True),
    ("replay", "glove/left/joints", True), ("replay", "tracker/right/pose", True),
    ("replay", "camera/head/color", True),
    ("sim", "sim/left/hand/state", True), ("sim", "sim/both/world", True), ("handemu", "sim/left/hand/command", True),
    # ... and nothing else
    ("monitor", "haptics/left/command", False), ("monitor", "hand/left/command", False),
    ("monitor", "arm/left/command", False), ("monitor", "glove/left/status", False),
    ("operator", "haptics/left/command", False), ("operator", "teleop/left/clutch/state", False),
    ("glove", "haptics/left/command", False), ("glove", "hand/left/command", False),
    ("haptics", "glove/left/joints", False), ("hand", "glove/left/joints", False),
    ("tracker", "arm/left/command", False), ("armdriver", "arm/left/command", False),
    ("camera", "hand/left/command", False), ("recorder", "glove/left/joints", False),
    ("laptop", "hand/left/command", False), ("laptop", "arm/left/command", False),
    ("replay", "haptics/left/command", False), ("replay", "hand/left/command", False),
    ("replay", "glove/left/raw", False), ("replay", "recorder/events", False),
    ("sim", "sim/left/hand/command", False), ("sim", "hand/left/current", False),
    ("handemu", "sim/left/hand/state", False), ("handemu", "hand/left/command", False),
    # status and tokens: only a node's own device names
    ("monitor", "monitor/left/status", True), ("hand", "glove/left/status", False),
    ("monitor", "haptics/both/status", False),
]


@pytest.mark.parametrize("name, key, allowed", PUTS)
def test_put_rights(lab, watcher, name, key, allowed):
    if key == OWN_STATUS.get(name):
        pytest.fail("a check cannot use its own marker")
    assert put_allowed(lab, watcher, name, key) is allowed


class Server:
    """A queryable answering `text`, served from a daemon thread (no callback thread outlives the test)."""

    def __init__(self, session: zenoh.Session, key: str, text: str):
        self.queryable = session.declare_queryable(key, zenoh.handlers.FifoChannel(64))
        self.text = text.encode()
        self.running = True
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        while self.running:
            query = self.queryable.try_recv()
            if query is None:
                time.sleep(0.01)
                continue
            try:
                query.reply(query.key_expr, self.text)
            except Exception:
                pass        # a denied reply: the router refuses it
            finally:
                query.drop()

    def undeclare(self) -> None:
        self.running = False
        self.queryable.undeclare()


def answers(lab, asker: str, key: str) -> list[str]:
    return [r.ok.payload.to_bytes().decode() for r in lab(asker).get(key, timeout=2.0) if r.ok is not None]


def answered(lab, asker: str, key: str, want: str, timeout: float = 10.0) -> list[str]:
    """Ask until `want` is among the answers (the queryable may still be propagating) or time runs out."""
    deadline = time.monotonic() + timeout
    got: list[str] = []
    while time.monotonic() < deadline and want not in got:
        got = answers(lab, asker, key)
    return got


@pytest.mark.parametrize("server, key", [("haptics", "haptics/control"), ("armteleop", "teleop/left/clutch"),
                                         ("recorder", "recorder/control")])
def test_only_the_role_serves_a_control_queryable_and_only_operators_ask(lab, server, key):
    genuine = Server(lab(server), key, f"genuine {server}")
    fake = Server(lab("monitor"), key, "impostor")
    try:
        assert answered(lab, "operator", key, f"genuine {server}") == [f"genuine {server}"], \
            "the operator must reach the real service, and only it"
        assert answers(lab, "watcher", key) == [], "an observer asked a control queryable"
        assert answers(lab, "glove", key) == [], "a device node asked a control queryable"
    finally:
        genuine.undeclare()
        fake.undeclare()


def test_camera_info_is_open_to_everyone_but_served_by_cameras_only(lab):
    genuine = Server(lab("camera"), "camera/head/info", "intrinsics")
    fake = Server(lab("hand"), "camera/head/info", "impostor")
    try:
        assert answered(lab, "monitor", "camera/head/info", "intrinsics") == ["intrinsics"]
    finally:
        genuine.undeclare()
        fake.undeclare()


def test_liveliness_tokens_only_for_own_device(lab):
    tokens = []
    try:
        tokens.append(lab("monitor").liveliness().declare_token("live/glove/left"))    # someone else's: denied
        tokens.append(lab("monitor").liveliness().declare_token("live/monitor/both"))  # its own: allowed
        # producer tokens (single-producer binding): only for keys the role may publish
        tokens.append(lab("glove").liveliness().declare_token("producer/glove/left/joints/77"))
        tokens.append(lab("monitor").liveliness().declare_token("producer/haptics/left/command/66"))
        deadline = time.monotonic() + 15
        alive: list[str] = []
        want = {"live/monitor/both", "producer/glove/left/joints/77"}
        while time.monotonic() < deadline and not want <= set(alive):
            alive = [str(r.ok.key_expr) for r in lab("operator").liveliness().get("**", timeout=2.0) if r.ok]
        assert want <= set(alive), f"own node and producer tokens must be visible: {alive}"
        assert "live/glove/left" not in alive, "an observer faked a glove bridge's presence"
        assert "producer/haptics/left/command/66" not in alive, "an observer posed as the haptics producer"
    finally:
        for t in tokens:
            t.undeclare()


def test_every_role_has_rules():
    assert set(NODES.values()) - {"glove+haptics+tracker"} <= set(ROLE_RIGHTS)
    assert set(OWN_STATUS) == set(NODES) - {"router", "watcher"}
    for role, rights in ROLE_RIGHTS.items():
        assert rights.devices, f"role {role} names no device"
