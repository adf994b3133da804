"""Stopping a process tree a test started outside the `procs` fixture."""

from __future__ import annotations

import subprocess


def kill_tree(proc: subprocess.Popen) -> None:
    """Kill proc and every process under it (a failed test must not orphan a supervisor's children)."""
    import psutil

    if proc.poll() is not None:
        return
    try:
        tree = psutil.Process(proc.pid).children(recursive=True)
    except psutil.NoSuchProcess:
        tree = []
    proc.kill()
    proc.wait()
    for child in tree:
        try:
            child.kill()
        except psutil.NoSuchProcess:
            pass
    psutil.wait_procs(tree, timeout=5)
