#!/usr/bin/env bash
# Set up LeRobot's own dataset loader in a side venv (about 6 GB of wheels) and run the loader test.
set -euo pipefail
VENV="${1:-/tmp/lerobot-check}"
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
"$VENV/bin/pip" install -q lerobot-dataset torch==2.14.1 torchvision==0.29.1
CDF_LEROBOT_PYTHON="$VENV/bin/python" .venv/bin/python -m pytest -q tests/test_recorder.py -k lerobot_own_loader
