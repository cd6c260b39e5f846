"""Side environments: virtual environments of their own for toolchains that cannot share
the project's (Lava on Python 3.10; Rockpool and NeuroBench, which pin ``nir <= 1.0.4`` or
pull torch).  Where one lives (:func:`env_dir`) and whether its interpreter imports what it
is for (:func:`importing_python`); each toolchain's module (``backends/lava_env.py``,
``backends/xylo_env.py``, ``analysis/neurobench_env.py``) makes its own."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parents[1]          # .../snn_rat


def env_dir(variable: str, folder: str) -> Path:
    """``$variable``, else ``folder`` in the project checkout (or the current directory
    when the package is installed elsewhere)."""
    if os.environ.get(variable):
        return Path(os.environ[variable])
    root = PACKAGE_DIR.parent
    return (root if (root / "pyproject.toml").exists() else Path.cwd()) / folder


def importing_python(env: Path, check: str, label: str, module: str, what: str,
                     timeout_s: float = 600) -> tuple[str | None, str]:
    """``(interpreter, "ok")`` when ``env``'s Python runs ``check`` (a line of imports), else
    ``(None, why)``: no environment at ``env`` (made by ``python -m module``), or ``what``
    does not import there (with the last line of its error).  ``label`` names the
    environment in the message (e.g. "Xylo")."""
    py = env / "bin" / "python"
    if not py.exists():
        return None, f"no {label} side environment at {env} (make it with: python -m {module})"
    out = subprocess.run([str(py), "-c", check], capture_output=True, text=True, timeout=timeout_s)
    if out.returncode != 0:
        last = (out.stderr.strip().splitlines() or ["no message"])[-1]
        return None, f"{py}: {what} does not import ({last})"
    return str(py), "ok"
