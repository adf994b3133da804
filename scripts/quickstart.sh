#!/usr/bin/env bash
# Quick start: the best end-to-end path that exists today, all on loopback.
# A router, an emulated CDF glove board on a pseudo-terminal, the glove bridge
# reading it over Modbus RTU, then `cdf doctor` (live nodes, stream rates) and
# a few decoded joint messages with `cdf echo`.
set -euo pipefail
PORT="${CDF_QUICKSTART_PORT:-7447}"
EP="tcp/127.0.0.1:${PORT}"
TMP="$(mktemp -d)"
pids=()
cleanup() {
  # stop in reverse start order: the bridge leaves the glove safe before its board goes away
  for ((i=${#pids[@]}-1; i>=0; i--)); do
    kill -TERM "${pids[i]}" 2>/dev/null || true
    wait "${pids[i]}" 2>/dev/null || true
  done
  rm -rf "$TMP"
}
trap cleanup EXIT INT TERM

cdf router --listen "$EP" & pids+=($!)
cdf emulate glove --link "$TMP/glove-left" & pids+=($!)
sleep 1.5
cdf glove --side left --port "$TMP/glove-left" --connect "$EP" & pids+=($!)
sleep 2
cdf doctor --connect "$EP" --duration 3 --expect router/both --expect glove/left
echo "--- three glove/left/joints messages (20 joint angles, rad) ---"
cdf echo glove/left/joints --count 3 --connect "$EP"
echo "quickstart: OK"
