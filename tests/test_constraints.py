"""docker/constraints.txt pins every runtime dependency of pyproject.toml (the image build needs it)."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _name(req: str) -> str:
    return re.split(r"[<>=!~;\[ ]", req, maxsplit=1)[0].strip().lower().replace("_", "-")


def test_every_dependency_is_pinned_for_the_image():
    deps = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["dependencies"]
    pinned = {_name(line) for line in (REPO / "docker" / "constraints.txt").read_text().splitlines()
              if line.strip() and not line.startswith("#") and "==" in line}
    missing = sorted(_name(d) for d in deps if _name(d) not in pinned)
    assert not missing, f"add to docker/constraints.txt (the image installs only what it pins): {missing}"
