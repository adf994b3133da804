#!/usr/bin/env bash
# Set up LeRobot's own dataset loader in a side venv (about 6 GB of wheels) and run the loader test.
set -euo pipefail
VENV="${1:-/tmp/lerobot-check}"
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
# torchvision 0.23 still has the video reader behind LeRobot's PyAV video backend (0.24+ removed it)
"$VENV/bin/pip" install -q lerobot-dataset torch==2.8.0 torchvision==0.23.0
CDF_LEROBOT_PYTHON="$VENV/bin/python" .venv/bin/python -m pytest -q tests/test_recorder.py tests/test_camera_recording.py -k lerobot_own_loader
