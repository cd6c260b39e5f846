"""The sweep, start to end: plan, guard the folder, run what is left, write the results.

:func:`sweep` plans every run (:mod:`.plan`: a bad key fails before any folder exists),
takes the folder (:mod:`.folder`), sorts the runs into kept and to do, runs those on Dask
(:mod:`.execute`), rewrites ``results.csv`` after each finished run (:mod:`.table`), and
writes ``sweep.json`` (:mod:`.statistics`) and the task's sweep figures at the end.

Resumable and fault tolerant:

- ``run.json`` of each run keeps the hash of its resolved config
  (:func:`snn_rat.experiment.config_hash`).  A run folder that is complete with the same
  hash is kept and not simulated again; one that is complete with another hash stops the
  sweep before anything runs (nothing complete is rewritten; choose another ``--out``);
- a run folder left ``running`` (its worker was killed), ``interrupted`` or ``failed`` is
  removed and the run done again: the same seed gives the same result bit for bit;
- when a worker dies mid-run, the scheduler hands its task to another worker, which
  redoes the run from scratch (:mod:`.execute`);
- Ctrl-C (or SIGTERM) stops the sweep: the workers are shut down, every finished run stays
  loadable, and ``results.csv`` and ``sweep.json`` hold every run finished so far
  (:class:`SweepInterrupted`);
- one sweep at a time uses a folder (a lock file, ``DIR/.sweep.lock``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..results import store
from .execute import Stopped, execute
from .folder import FolderLock, prepare_folder
from .plan import Point, RunSpec, SweepError, folder_state, plan
from .statistics import SWEEP_FILE, update_sweep_json
from .table import Row, read_row, write_results_csv

RESULTS_FILE = "results.csv"


@dataclass
class SweepResult:
    """What a sweep wrote: its points, every run's row, the per-point statistics, how
    many runs were simulated now, the figures, and what the task reports first."""

    out: Path
    points: list[Point]
    rows: list[Row]
    stats: list[dict]
    simulated: int
    figures: list[Path]
    headline: list[str]
    pairs: list[tuple[str, str]]
    dashboard: str | None = None


class SweepInterrupted(KeyboardInterrupt):
    """A sweep stopped by SIGINT or SIGTERM; ``result`` holds what was written (every run
    finished before is in ``results.csv``); ``exit_code`` is 130 or 143."""

    def __init__(self, result: SweepResult, signum: int):
        from ..core.signals import exit_code, signal_name

        self.result, self.signum, self.exit_code = result, signum, exit_code(signum)
        done = sum(r.status == "complete" for r in result.rows)
        super().__init__(f"sweep stopped by {signal_name(signum)}: {done} of {len(result.rows)} runs complete "
                         f"in {result.out}; run the same command again to finish it")


def runs_to_do(specs: list[RunSpec]) -> list[RunSpec]:
    """The runs not already complete with their config; refuses (before anything runs) a
    folder holding a complete run of another config."""
    states = {s.folder: folder_state(s) for s in specs}
    clash = [f for f, st in states.items() if st == "conflict"]
    if clash:
        raise SweepError(f"{clash[0]}: a complete run of another config (its run.json hash differs); "
                         f"refusing to overwrite it (choose another --out)"
                         + (f"; {len(clash) - 1} more like it" if len(clash) > 1 else ""))
    return [s for s in specs if states[s.folder] != "done"]


def run_all(out: Path, specs: list[RunSpec], todo: list[RunSpec], vary_keys: list[str], *,
            workers, scheduler, log) -> tuple[list[Row], int, str | None, Stopped | None]:
    """Run ``todo``, rewriting ``results.csv`` after each finished run.  Returns every
    run's row (in plan order), the runs simulated, the dashboard address and the stop
    (``None`` when the sweep was not stopped)."""
    rows = {s.folder: read_row(s) for s in specs}

    def checkpoint(spec: RunSpec) -> None:   # a run finished: its row, then results.csv
        rows[spec.folder] = read_row(spec)
        write_results_csv(out / RESULTS_FILE, list(rows.values()), vary_keys, out)

    simulated, dashboard, interrupted = 0, None, None
    if todo:
        try:
            simulated, dashboard = execute(todo, workers, scheduler, log, checkpoint)
        except Stopped as stop:
            interrupted = stop
            simulated = stop.simulated
    for s in specs:   # a run may have finished after its last report (a stop, a lost worker)
        if rows[s.folder].status != "complete":
            rows[s.folder] = read_row(s)
    return list(rows.values()), simulated, dashboard, interrupted


def draw_figures(out: Path, task, points, rows, stats, headline, reused: bool) -> list[Path]:
    """The task's figures over the sweep, listed in ``sweep.json``; those already drawn
    from these very runs are kept."""
    info = store.read_json(out / SWEEP_FILE)
    drawn = [out / f for f in info.get("figures", [])]
    if reused and drawn and all(f.exists() for f in drawn):
        return drawn
    figs = task.sweep_figures(out, points, rows, stats, headline)
    info["figures"] = [str(f.relative_to(out)) for f in figs]
    store.write_json(out / SWEEP_FILE, info)
    return figs


def sweep(experiment, seeds, vary: dict[str, list[str]] | None = None, sets=(), out: str | Path = "sweep",
          *, workers: int | None = None, scheduler: str | None = None, run_figures: bool = False,
          figures: bool = True, log=None, resamples: int = 10_000) -> SweepResult:
    """Run (or finish) a sweep into ``out`` and write its results; see the package's text.

    ``log(line)`` receives progress lines (the dashboard address, one line per finished
    run).  Raises :class:`SweepInterrupted` on Ctrl-C or SIGTERM after writing the results
    of every run finished so far.
    """
    log = log or (lambda line: None)
    out = Path(out)
    vary = dict(vary or {})
    points, specs, task, config = plan(experiment, seeds, vary, sets, out, run_figures)  # fails before any folder
    pairs = task.pairs(config) if task.pairs else []
    headline = task.headline(config) if task.headline else []
    prepare_folder(out)
    with FolderLock(out):
        todo = runs_to_do(specs)
        log(f"{len(specs)} runs: {len(specs) - len(todo)} complete, {len(todo)} to run")
        rows, simulated, dashboard, interrupted = run_all(out, specs, todo, list(vary), workers=workers,
                                                          scheduler=scheduler, log=log)
        write_results_csv(out / RESULTS_FILE, rows, list(vary), out)
        stats, reused = update_sweep_json(out, points, specs, rows, vary, pairs, headline, resamples=resamples)
        figs: list[Path] = []
        if figures and interrupted is None and task.sweep_figures:
            figs = draw_figures(out, task, points, rows, stats, headline, reused)
    result = SweepResult(out, points, rows, stats, simulated, figs, headline, pairs, dashboard)
    if interrupted is not None:
        raise SweepInterrupted(result, interrupted.signum)
    return result
