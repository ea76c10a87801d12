"""Which source produced a study's numbers: the git commit of the checkout and its local changes."""

from __future__ import annotations

import subprocess
from pathlib import Path

#: The checkout's root (this file is studies/_provenance.py).
ROOT = Path(__file__).resolve().parent.parent
#: The folders whose uncommitted changes would change a study's numbers.
SOURCE_DIRS = ("ssmr_mj", "controllers", "scenarios", "models", "studies")


def provenance(root: Path = ROOT) -> str:
    """``commit abc1234 (clean)``, ``commit abc1234 with uncommitted changes in ...`` (tracked files
    of ``SOURCE_DIRS``), or a note that ``root`` is not a git checkout."""
    try:
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            timeout=30,
        ).stdout.strip()
        dirty = subprocess.run(
            [
                "git",
                "-C",
                str(root),
                "status",
                "--porcelain",
                "--untracked-files=no",
                "--",
                *SOURCE_DIRS,
            ],
            capture_output=True,
            text=True,
            check=True,
            timeout=30,
        ).stdout.split("\n")
    except (OSError, subprocess.SubprocessError):
        return f"{root} (not a git checkout)"
    changed = sorted(ln[3:] for ln in dirty if ln.strip())
    if changed:
        return f"commit {head} with uncommitted changes in {', '.join(changed)}"
    return f"commit {head} (clean)"
