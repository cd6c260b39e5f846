"""What every kind of run's figures share."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable

import matplotlib.pyplot as plt

from ..results.store import Run


def save_all(run: Run, figures: dict[str, Callable], dpi: int = 110) -> list[Path]:
    """Draw ``figures`` (name -> ``fn(run) -> Figure``) into ``run/figures/<name>.png``."""
    out = run.path / "figures"
    out.mkdir(exist_ok=True)
    paths = []
    for name, fn in figures.items():
        fig = fn(run)
        path = out / f"{name}.png"
        tmp = out / f".{name}.png.tmp"
        try:
            fig.savefig(tmp, dpi=dpi, format="png")  # then renamed: never half a figure
            os.replace(tmp, path)
        except BaseException:
            if tmp.exists():
                tmp.unlink()
            raise
        finally:
            plt.close(fig)
        paths.append(path)
    return paths
