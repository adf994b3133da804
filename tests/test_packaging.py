"""The built wheel holds every package and every data file of the checkout.

Editable installs and CI read the source tree, so a folder or data file left
out of the packaging would only break the installed package and the image.
This builds the real wheel (pip, isolated build) and compares its contents
with what the checkout holds.
"""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
NOT_SHIPPED = {"tests", "bench", "scripts", "docs", "docker", "rigs", "build", "dist"}


def checkout_package_files() -> set[str]:
    """Every file under each top-level package folder (those with an __init__.py)."""
    files: set[str] = set()
    for top in REPO.iterdir():
        if not top.is_dir() or top.name in NOT_SHIPPED or top.name.startswith("."):
            continue
        if not (top / "__init__.py").exists():
            continue
        for path in top.rglob("*"):
            if path.is_file() and "__pycache__" not in path.parts and path.suffix != ".pyc":
                files.add(path.relative_to(REPO).as_posix())
    return files


@pytest.mark.timeout(300)
def test_wheel_holds_every_package_and_data_file(tmp_path):
    out = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(REPO)],
                         capture_output=True, text=True, timeout=280)
    if out.returncode != 0 and "No matching distribution" in out.stderr + out.stdout:
        pytest.skip(f"build backend not installable here: {out.stderr.strip()[-300:]}")
    assert out.returncode == 0, out.stderr
    wheels = list(tmp_path.glob("cdf_teleop-*.whl"))
    assert len(wheels) == 1, wheels
    with zipfile.ZipFile(wheels[0]) as wheel:
        shipped = {name for name in wheel.namelist() if ".dist-info/" not in name}
    expected = checkout_package_files()
    assert len(expected) > 50, "the checkout's package folders were not found"
    missing = sorted(expected - shipped)
    assert not missing, f"files of the checkout missing from the wheel: {missing}"
    stray = sorted(name for name in shipped if name.split("/")[0] in NOT_SHIPPED)
    assert not stray, f"non-package folders shipped in the wheel: {stray}"
