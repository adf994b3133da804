"""Test helper: `cdf ...` with every haptics/*/release put stuck, as on a congested blocking link.

A Zenoh put with blocking congestion control waits while the link to a slow
subscriber is full; this helper makes that wait last for the life of the
process, so a test can show the haptics path does not depend on it.
"""

from __future__ import annotations

import sys
import threading

from cdf_fabric import pubsub

_real_put = pubsub.Publisher.put
_never = threading.Event()


def _put(self, msg):
    if self.key.endswith("/release"):
        print(f"congested: {self.key} put blocked", flush=True)
        _never.wait()
    return _real_put(self, msg)


pubsub.Publisher.put = _put

if __name__ == "__main__":
    from cdf_cli.main import main

    sys.exit(main(sys.argv[1:]))
