"""What every kind of run's figures share."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable

import matplotlib.pyplot as plt

from ..results.store import Run


def save_figure(fig, path: Path, dpi: int = 110) -> Path:
    """Write ``fig`` to ``path`` (PNG) through a temporary file, then close it: a figure
    on disk is never half written."""
    path = Path(path)
    tmp = path.parent / f".{path.name}.tmp"
    try:
        fig.savefig(tmp, dpi=dpi, format="png")
        os.replace(tmp, path)
    except BaseException:
        if tmp.exists():
            tmp.unlink()
        raise
    finally:
        plt.close(fig)
    return path


def save_all(run: Run, figures: dict[str, Callable], dpi: int = 110) -> list[Path]:
    """Draw ``figures`` (name -> ``fn(run) -> Figure``) into ``run/figures/<name>.png``."""
    out = run.path / "figures"
    out.mkdir(exist_ok=True)
    return [save_figure(fn(run), out / f"{name}.png", dpi) for name, fn in figures.items()]
