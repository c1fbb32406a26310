"""Which code produced a result: the git commit of the source tree, recorded next to figures and runs."""
from __future__ import annotations

import subprocess
from pathlib import Path

_SRC = Path(__file__).resolve().parent


def code_version() -> str:
    """Short commit of the checkout this package runs from, ``-dirty`` when tracked files of the package have
    uncommitted changes; ``"unknown"`` outside a git checkout (an installed wheel) or without git."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=_SRC, capture_output=True, text=True,
                              check=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "."], cwd=_SRC, capture_output=True,
                               text=True, check=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("-dirty" if dirty else "") if head else "unknown"
