"""CPU priority for the loops that act on a person: ask for it, never require it.

A glove bridge starved of CPU for a second is killed by its guardian (the
safe outcome: a servo that holds a stale target pulls against the finger).
On a busy operator laptop (a browser, the monitor, a recorder) that happens
to a bridge at the default priority, so the bridge and its guardian ask for
a higher one. Raising priority needs CAP_SYS_NICE (root, or `ulimit -e` /
`limits.conf` "rtprio"/"nice" for the user). Without it the process keeps
its priority and says so once.

Call it before any thread exists: Linux priorities are per thread, and a
thread inherits its creator's.
"""

from __future__ import annotations

import os

GLOVE_NICE = -5      # the glove bridge and its guardian: ahead of everything at the default 0


def raise_priority(nice: int) -> str:
    """Set this process's nice value to `nice` if that raises its priority; returns what happened."""
    current = os.getpriority(os.PRIO_PROCESS, 0)
    if nice >= current:
        return f"nice {current}"
    try:
        os.setpriority(os.PRIO_PROCESS, 0, nice)
    except PermissionError:
        return (f"nice {current} (asked for {nice}: not permitted; grant CAP_SYS_NICE or a 'nice' limit "
                "for a loop that keeps its CPU on a busy machine)")
    return f"nice {nice}"
