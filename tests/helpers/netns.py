"""A network namespace joined to the host by a veth pair: another machine on the LAN, made on this one.

Used by the browser test and `bench/viewer.py --remote`, so a browser reaches
the monitor through the host's address as a remote operator's would.  The
addresses exist only on the pair this makes (needs root and iproute2); it is
removed on exit.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager

HOST_IP, REMOTE_IP = "10.232.0.1", "10.232.0.2"


class NamespaceUnavailable(RuntimeError):
    """This machine cannot make the namespace (not root, no iproute2, or the kernel refused)."""


@contextmanager
def veth_namespace(host_ip: str = HOST_IP, remote_ip: str = REMOTE_IP) -> Iterator[str]:
    """Yield the name of a namespace at `remote_ip` that reaches this host at `host_ip`."""
    if os.geteuid() != 0 or shutil.which("ip") is None:
        raise NamespaceUnavailable("needs root and iproute2 to create a network namespace")
    taken = subprocess.run(["ip", "-o", "addr", "show", "to", host_ip], capture_output=True, text=True, timeout=10)
    if taken.stdout.strip():        # two pairs on one subnet would make the routing ambiguous
        raise NamespaceUnavailable(f"{host_ip} is already on this host (another run's namespace?): "
                                   f"{taken.stdout.split()[1]}")
    ns, host_if, ns_if = f"cdfbr{os.getpid()}", f"cdfh{os.getpid()}", f"cdfr{os.getpid()}"
    steps = [["netns", "add", ns], ["link", "add", host_if, "type", "veth", "peer", "name", ns_if],
             ["link", "set", ns_if, "netns", ns], ["addr", "add", f"{host_ip}/24", "dev", host_if],
             ["link", "set", host_if, "up"], ["-n", ns, "addr", "add", f"{remote_ip}/24", "dev", ns_if],
             ["-n", ns, "link", "set", ns_if, "up"], ["-n", ns, "link", "set", "lo", "up"]]
    try:
        for step in steps:
            result = subprocess.run(["ip", *step], capture_output=True, text=True, timeout=10)
            if result.returncode != 0:
                raise NamespaceUnavailable(f"cannot create a network namespace here: ip {' '.join(step)}: "
                                           f"{result.stderr.strip()}")
        yield ns
    finally:
        subprocess.run(["ip", "link", "del", host_if], capture_output=True, timeout=10)
        subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=10)
