"""The process leak check itself: a child that ignores SIGTERM, or leaves orphans, is reported."""

from __future__ import annotations

import sys

from .conftest import Procs, wait_for_line

IGNORES_TERM = "import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); print('up', flush=True); time.sleep(60)"


def test_child_ignoring_sigterm_is_a_leak():
    p = Procs(term_timeout_s=0.5)
    wait_for_line(p.start([sys.executable, "-c", IGNORES_TERM]), "up")
    leaked = p.cleanup()
    assert len(leaked) == 1 and "ignored SIGTERM" in leaked[0]


def test_orphaned_grandchild_is_a_leak():
    p = Procs(term_timeout_s=0.5)
    wait_for_line(p.start(["sh", "-c", f'"{sys.executable}" -c "{IGNORES_TERM}" & wait']), "up")
    leaked = p.cleanup()
    assert any("orphan" in item for item in leaked), leaked


def test_child_that_exits_on_sigterm_is_not_a_leak():
    p = Procs(term_timeout_s=2.0)
    wait_for_line(p.start([sys.executable, "-c", "import time; print('up', flush=True); time.sleep(60)"]), "up")
    assert p.cleanup() == []
