"""Where a result was made: the commit of the package's own checkout."""

from __future__ import annotations

import subprocess
from pathlib import Path


def package_commit() -> str | None:
    """The commit of the checkout this package runs from (``--dirty`` when it has
    uncommitted changes), or ``None`` when it is not a git checkout of its own."""
    root = Path(__file__).resolve().parents[2]
    try:
        top = subprocess.run(["git", "-C", str(root), "rev-parse", "--show-toplevel"], capture_output=True,
                             text=True, timeout=10)
        if top.returncode != 0 or Path(top.stdout.strip()).resolve() != root:
            return None
        described = subprocess.run(["git", "-C", str(root), "describe", "--always", "--dirty"],
                                   capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    if described.returncode != 0:
        return None
    return described.stdout.strip() or None
