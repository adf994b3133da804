"""All-or-nothing replacement of a set of dataset files (a roll-back journal).

`commit(root, files)` makes every file of `files` (path relative to root ->
new content) appear at once, or none of them:

1. every new content is written to `<name>.tmp` and fsynced. A full disk or a
   read-only directory fails here; the tmp files are removed and nothing else
   was touched.
2. the journal `.cdf_commit.json` (the targets, and which of them existed) is
   put in place; every existing target is hard-linked to `<name>.bak` (no data
   copied, so no space needed), then every tmp is renamed over its target.
3. removing the journal is the commit point; the backups go after it.

If step 2 fails, or the process dies during it, `recover(root)` (run by the
writer when it opens a dataset and after a failed commit) puts every backup
back and removes the files that did not exist before: the dataset is byte for
byte what it was before the episode started.

A content is bytes, or the Path of a file already written on the same file
system (moved into place, e.g. an encoded video).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

JOURNAL = ".cdf_commit.json"
SCRATCH_DIRS = ("meta", "data")        # where stray .tmp / .bak files of an interrupted commit can be


# indirections so tests can inject a failure at any single file-system step
_replace = os.replace
_link = os.link
_fsync = os.fsync


def _write(path: Path, data: bytes) -> None:
    with open(path, "wb") as f:
        f.write(data)
        f.flush()
        _fsync(f.fileno())


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        _fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _side(path: Path, suffix: str) -> Path:
    return path.with_name(path.name + suffix)


def commit(root: str | Path, files: dict[str, bytes | Path]) -> None:
    """Replace / create every file of `files` under root atomically as a set (see module doc)."""
    root = Path(root)
    written: list[Path] = []
    journal_tmp = _side(root / JOURNAL, ".tmp")
    try:
        for rel, content in files.items():
            target = root / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            tmp = _side(target, ".tmp")
            written.append(tmp)
            if isinstance(content, Path):
                _replace(content, tmp)
            else:
                _write(tmp, content)
        existed = {rel: (root / rel).exists() for rel in files}
        written.append(journal_tmp)
        _write(journal_tmp, json.dumps({"files": existed}).encode())
    except BaseException:
        for tmp in written:
            tmp.unlink(missing_ok=True)
        raise
    try:
        _replace(journal_tmp, root / JOURNAL)
        _fsync_dir(root)
        for rel, was in existed.items():
            if was:
                bak = _side(root / rel, ".bak")
                bak.unlink(missing_ok=True)
                _link(root / rel, bak)
        for rel in files:
            _replace(_side(root / rel, ".tmp"), root / rel)
        for parent in {(root / rel).parent for rel in files}:
            _fsync_dir(parent)
        (root / JOURNAL).unlink()                     # the commit point
        _fsync_dir(root)
    except BaseException:
        recover(root)
        raise
    for rel, was in existed.items():
        if was:
            try:
                _side(root / rel, ".bak").unlink(missing_ok=True)
            except OSError:
                pass                                   # a stale backup is removed by the next recover()


def recover(root: str | Path) -> bool:
    """Undo an interrupted commit (if its journal is there) and remove stray scratch files.

    Returns True when a commit was rolled back.
    """
    root = Path(root)
    journal = root / JOURNAL
    rolled_back = False
    if journal.exists():
        existed = json.loads(journal.read_text())["files"]
        for rel, was in existed.items():
            target = root / rel
            bak = _side(target, ".bak")
            if was:
                if bak.exists():
                    os.replace(bak, target)
            else:
                target.unlink(missing_ok=True)
        journal.unlink()
        _fsync_dir(root)
        rolled_back = True
    _side(journal, ".tmp").unlink(missing_ok=True)
    for sub in SCRATCH_DIRS:
        if (root / sub).is_dir():
            for stray in [*(root / sub).rglob("*.tmp"), *(root / sub).rglob("*.bak")]:
                stray.unlink(missing_ok=True)
    return rolled_back
