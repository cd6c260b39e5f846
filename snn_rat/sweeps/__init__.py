"""Sweeps: one experiment over seeds and a grid of parameter values, on Dask.

``snn-rat sweep EXPERIMENT --seeds 0-19 --vary KEY=V1,V2 --out DIR`` makes every
(grid point, seed) an ordinary run folder::

    DIR/runs/<point>/seed-<N>/    a run folder (snn_rat.results.store), as snn-rat run makes
    DIR/results.csv               one row per run: point, varied keys, seed, status, and
                                  every scalar of its summary.json (dotted keys)
    DIR/sweep.json                per point and outcome: n, median, mean, bootstrap 95% CI
                                  (10,000 resamples, seeded); per paired phases (test vs
                                  control of one seed) the median difference, its CI and
                                  the Wilcoxon signed-rank p (snn_rat.analysis.stats)
    DIR/figures/                  acquisition.png, outcomes.png (closed-loop experiments)

A point is named by its values (``eta=0.001``), or ``base`` when nothing is varied.

The modules, each with its own part:

- :mod:`.plan`: seeds and ``--vary`` parsed, the grid, every run checked and hashed
  before anything runs (:class:`RunSpec`, :func:`plan`), a run folder's state;
- :mod:`.folder`: the sweep folder (its marker file) and its lock;
- :mod:`.execute`: the runs on Dask (:func:`run_one`, the worker plugin); the only
  module importing ``dask``;
- :mod:`.table`: ``results.csv`` (:func:`flatten`, :class:`Row`, :func:`read_row`);
- :mod:`.statistics`: ``sweep.json`` (through :mod:`snn_rat.analysis.stats`);
- :mod:`.report`: the text ``snn-rat sweep`` prints;
- :mod:`.markdown`: a sweep folder as a Markdown result file (``snn-rat report``);
- :mod:`.orchestrate`: :func:`sweep`, start to end, resumable and fault tolerant.
"""

from .execute import default_workers, run_one
from .folder import LOCK, MARKER, prepare_folder
from .orchestrate import SweepInterrupted, SweepResult, sweep
from .plan import Point, RunSpec, SweepError, folder_state, grid, parse_seeds, parse_vary, plan
from .report import main_log, summary_lines
from .statistics import BOOTSTRAP_SEED, statistics
from .table import Row, flatten, read_row, write_results_csv

__all__ = [
    "BOOTSTRAP_SEED", "LOCK", "MARKER", "Point", "Row", "RunSpec", "SweepError", "SweepInterrupted",
    "SweepResult", "default_workers", "flatten", "folder_state", "grid", "main_log", "parse_seeds",
    "parse_vary", "plan", "prepare_folder", "read_row", "run_one", "statistics", "summary_lines", "sweep",
    "write_results_csv",
]
