"""Who may do what on the fabric: the access-control table of `cdf certs` (cdf_fabric.security).

A module of its own (no cryptography import) so the CLI can list the roles cheaply.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class RoleRights:
    """What the nodes of one role may do on the fabric (everything else is denied).

    devices:  node device names the role runs: it may publish `<device>/*/status`
              and declare the liveliness token `live/<device>/*` of these only
    publish:  keys it may put (and delete)
    serve:    queryables it may declare and answer
    ask:      control queryables it may query
    """

    devices: tuple[str, ...]
    publish: tuple[str, ...] = ()
    serve: tuple[str, ...] = ()
    ask: tuple[str, ...] = ()


# The one table of who may do what. Every role may also subscribe to everything,
# watch liveliness and query liveliness (what the monitor and `cdf doctor` need).
ROLE_RIGHTS: dict[str, RoleRights] = {
    "router": RoleRights(devices=("router",)),
    "glove": RoleRights(devices=("glove", "glove_guardian"), publish=("glove/**",)),
    "haptics": RoleRights(devices=("haptics",), publish=("haptics/**",), serve=("haptics/control",)),
    # a hand bridge; one of the simulated Shadow also commands its hand in the world
    "hand": RoleRights(devices=("hand",), publish=("hand/**", "sim/*/hand/command")),
    "tracker": RoleRights(devices=("tracker",), publish=("tracker/**",)),
    "arm_teleop": RoleRights(devices=("arm_teleop",), publish=("arm/*/command", "teleop/**", "lift/both/command"),
                             serve=("teleop/*/clutch",)),
    "arm": RoleRights(devices=("arm",), publish=("arm/*/state", "lift/both/state")),
    "camera": RoleRights(devices=("camera",), publish=("camera/**",), serve=("camera/*/info",)),
    "recorder": RoleRights(devices=("recorder",), publish=("recorder/**",), serve=("recorder/control",)),
    # `cdf replay`: republishes recorded glove joints, wrist poses and camera images (never commands)
    "replay": RoleRights(devices=("replay",), publish=("glove/*/joints", "tracker/*/pose", "camera/*/color")),
    # the simulated workcell (`cdf sim`) and the hand emulators in front of it (`cdf emulate hand --sim`)
    "sim": RoleRights(devices=("sim",), publish=("sim/*/hand/state", "sim/both/world", "sim/both/event")),
    "hand_emu": RoleRights(devices=("hand_emu",), publish=("sim/*/hand/command",)),
    # a person at a terminal: release/resume haptics, the clutch, start/stop episodes
    "operator": RoleRights(devices=("operator", "doctor", "echo"),
                           ask=("haptics/control", "teleop/*/clutch", "recorder/control")),
    # the monitor, `cdf doctor`, `cdf echo`: watch only
    "observer": RoleRights(devices=("monitor", "doctor", "echo")),
}
ROLES = tuple(ROLE_RIGHTS)
