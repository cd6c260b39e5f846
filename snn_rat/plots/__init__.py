"""Figures, drawn from saved runs only (never by re-running a simulation).

Each ``plot_*`` function takes a loaded :class:`~snn_rat.record.Run` and an optional
matplotlib ``Axes`` (or ``Figure`` for multi-panel plots) and returns what it drew on;
each ``save_*_figures`` draws every figure of one kind of run into ``run/figures``.
"""

import matplotlib

matplotlib.use("Agg")  # figures are written to files; no display is needed

from .world import (draw_arena, plot_camera_frames, plot_lidar_views, plot_vibration,  # noqa: E402
                    plot_world_top, save_world_figures)

from .closed_loop import save_loop_figures  # noqa: E402
from .spatial import save_grid_figures  # noqa: E402

FIGURES = {"world_demo": save_world_figures, "grid_cell_fields": save_grid_figures,
           "associative_learning": save_loop_figures}


def save_figures(run):
    """Draw every figure of ``run`` (dispatching on its kind); returns the file paths."""
    try:
        fn = FIGURES[run.kind]
    except KeyError:
        raise ValueError(f"{run.path}: no figures defined for runs of kind {run.kind!r}") from None
    return fn(run)


__all__ = ["draw_arena", "plot_camera_frames", "plot_lidar_views", "plot_vibration",
           "plot_world_top", "save_world_figures", "save_grid_figures", "save_figures", "FIGURES"]
