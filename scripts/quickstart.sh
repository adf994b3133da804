#!/usr/bin/env bash
# Quick start: the best end-to-end path that exists today, all on loopback.
# Starts a router and then checks the fabric with `cdf doctor`.
set -euo pipefail
PORT="${CDF_QUICKSTART_PORT:-7447}"
EP="tcp/127.0.0.1:${PORT}"
pids=()
cleanup() { for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; }
trap cleanup EXIT INT TERM

cdf router --listen "$EP" & pids+=($!)
sleep 1
cdf doctor --connect "$EP" --duration 3 --expect router/both
echo "quickstart: OK"
