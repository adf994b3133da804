"""Shared test helpers (tests import from here, never from another test module).

- wait.py: `wait_until(condition, timeout)` and `Lines` / `wait_live`: tests wait
  for a condition with a deadline, never sleep to synchronise.
- fabric.py: `Collector` (every message of one key, with arrival times) and `LineLog`.
- glove.py, hand.py: emulator processes on PTYs and what they print; glove.py also
  starts the glove bridge and builds haptics commands (`command`, `index_command`, `Keepalive`).
- recorder.py: `EventLog` of `recorder/event`.
- messages.py: one valid sample of every wire schema.
- glove_budget.py: the glove model's error budget against the emulator's geometry.
- procs.py: `kill_tree` for process trees started outside the `procs` fixture.
- talker.py: a stand-alone publisher process (run as a script).
- viewer_probe.py: headless Chromium on a web viewer URL, its lag and a screenshot (run as a script;
  the browser test and bench/viewer.py).
- netns.py: `veth_namespace`, another host on a veth pair (the browser test, bench/viewer.py --remote).
How fast things run is for bench/, not for tests: tests count work, not time.
"""
