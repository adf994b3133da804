"""`cdf monitor --save`: the .rrd read back with rerun.chunk.RrdReader."""

from __future__ import annotations

from collections import Counter

from rerun.chunk import RrdReader

from rig_monitor.rerun_log import TIMELINE

from .conftest import wait_for_line
from .helpers.glove import start_glove_emulator
from .helpers.hand import start_hand_emulator

DECIMATED = {"/left/glove/joints_rad": 50, "/left/hand/position_rad/command": 50, "/world/left/wrist": 50,
             "/world/left/operator": 10}      # entity: its most rows per second of source time


def test_monitor_rrd_has_every_stream_at_consistent_rates(procs, router, tmp_path):
    _, glove_link = start_glove_emulator(procs, tmp_path)
    _, hand_link = start_hand_emulator(procs, tmp_path, "ry-h2", "--object", "index:0.4")
    nodes = [procs.cdf("glove", "--side", "left", "--port", glove_link, "--connect", router),
             procs.cdf("hand", "ry-h2", "--side", "left", "--port", hand_link, "--connect", router),
             procs.cdf("haptics", "--side", "left", "--connect", router),
             procs.cdf("tracker", "--connect", router)]
    for node in nodes:
        wait_for_line(node, "running")
    rrd = tmp_path / "rig.rrd"
    monitor = procs.cdf("monitor", "--save", str(rrd), "--duration", "4", "--max-hz", "50", "--connect", router)
    out, err = monitor.communicate(timeout=40)
    assert monitor.returncode == 0, err
    rows: Counter[str] = Counter()
    static: set[str] = set()
    series: dict[str, list[str]] = {}
    status_lines: list[tuple[int, str]] = []
    source_ns: dict[str, list[int]] = {}
    for chunk in RrdReader(rrd).stream().collect().stream():
        if chunk.is_static:
            static.add(chunk.entity_path)
            names = chunk.to_record_batch().to_pydict().get("SeriesLines:names")
            if names:
                series[chunk.entity_path] = names[-1]
        else:
            rows[chunk.entity_path] += chunk.num_rows
            if chunk.entity_path in DECIMATED:
                stamps = chunk.to_record_batch().column(TIMELINE).cast("int64").to_pylist()
                source_ns.setdefault(chunk.entity_path, []).extend(stamps)
        if chunk.entity_path == "/log/status":
            batch = chunk.to_record_batch()
            stamps = batch.column("log_time").cast("int64").to_pylist()
            status_lines += [(t, text) for t, texts in zip(stamps, batch.column("TextLog:text").to_pylist(),
                                                           strict=True) for text in texts]
    expected = ["/left/glove/joints_rad", "/left/hand/position_rad/command", "/left/hand/position_rad/measured",
                "/left/hand/current_A", "/left/hand/force_N", "/left/haptics/level", "/left/haptics/ff_mode",
                "/left/haptics/tension_N", "/left/tracker/valid", "/world/left/operator", "/world/left/robot",
                "/world/left/wrist", "/world/right/wrist", "/log/status",
                "/stats/rate_hz", "/stats/latency_ms"]
    missing = [e for e in expected if rows[e] == 0]
    assert not missing, f"missing entities: {missing}; have {sorted(rows)}"
    assert "/left/glove/joints_rad" in static, "series names are logged once, statically"
    # <= 50 Hz per stream (the glove publishes 250 Hz, the monitor decimates), over the span of the rows'
    # own source times: a monitor that a loaded machine keeps past its 4 s logs for longer, not faster.
    # Upper bounds only, a loaded machine may log less (how much: bench/monitor_recorder.py)
    for entity, hz in DECIMATED.items():      # 3D skeletons at 10 Hz, one entity per hand
        stamps = sorted(source_ns.get(entity, []))
        assert len(stamps) == rows[entity] > 1, f"{entity}: {rows[entity]} rows"
        span_s = (stamps[-1] - stamps[0]) / 1e9
        assert rows[entity] <= hz * span_s * 1.05 + 5, f"{entity}: {rows[entity]} rows in {span_s:.2f} s"
    assert 0 < rows["/stats/rate_hz"] <= 5, "stats once a second, one entity for every stream's rate"
    assert "glove/left/joints" in series["/stats/rate_hz"] and "hand/left/current" in series["/stats/latency_ms"]
    assert not [k for k in series["/stats/rate_hz"] if k.endswith("/status")], "status is not plotted"
    # status lines only on a health change, not one per node per second: no node says the same twice in
    # a row (a node whose health flaps on a loaded machine may say more, each one a change)
    health: dict[str, str] = {}
    for _, text in sorted(status_lines):
        node, said = text.split(": ", 1)
        now = said.split(",", 1)[0]
        assert health.get(node) != now, f"{node} logged {now} twice in a row: {sorted(status_lines)}"
        health[node] = now
    assert {"glove/left", "hand/left", "haptics/left", "tracker/both"} <= set(health), health
    assert "dropped by the monitor 0" in out
