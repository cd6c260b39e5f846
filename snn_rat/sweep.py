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

Execution is on ``dask.distributed``: a ``LocalCluster`` of ``workers`` processes with one
thread each (default: the machine's cores), or the cluster at ``scheduler``.  A run is one
task; each worker runs it in its own process (Brian2 and pybullet keep global state, so a
worker never runs two at once), with the world in that process too (``parallel = false``
unless ``--set parallel=true``): the sweep's parallelism is across runs, and a world
process per run only competes with the other workers for the cores (on 2 cores, 2
workers with a world process each ran slower than 1).  The results are the same bit for
bit either way, and ``parallel`` is not part of the config hash.  Brian2 compiles its code into a shared cache directory
under a file lock (``brian2.utils.filelock``), so workers starting from a cold cache
compile each module once and the others wait for it.

Resumable and fault tolerant:

- ``run.json`` of each run keeps the hash of its resolved config
  (:func:`snn_rat.experiment.config_hash`).  A run folder that is complete with the same
  hash is kept and not simulated again; one that is complete with another hash stops the
  sweep before anything runs (nothing complete is rewritten; choose another ``--out``);
- a run folder left ``running`` (its worker was killed), ``interrupted`` or ``failed`` is
  removed and the run done again: the same seed gives the same result bit for bit;
- when a worker dies mid-run, the scheduler hands its task to another worker (Dask's
  ``allowed-failures``, 3 by default), which redoes the run from scratch;
- Ctrl-C (or SIGTERM) stops the sweep: the workers are shut down, every finished run stays
  loadable, and ``results.csv`` and ``sweep.json`` hold every run finished so far;
- one sweep at a time uses a folder (a lock file, ``DIR/.sweep.lock``).
"""

from __future__ import annotations

import csv
import io
import itertools
import math
import os
import re
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .core.config import ConfigError, to_dict
from .results import atomic_write, store

MARKER = ".snn-rat-sweep"
LOCK = ".sweep.lock"
BOOTSTRAP_SEED = 0


class SweepError(ValueError):
    """A sweep cannot start or continue (a used folder, a conflicting run, a bad grid)."""


# ----------------------------------------------------------------------- the grid

def parse_seeds(text: str, flag: str = "--seeds") -> list[int]:
    """``"0-4"``, ``"0,2,5"`` or ``"1-2,7"`` as a sorted list of distinct seeds >= 0."""
    out: list[int] = []
    for part in str(text).split(","):
        part = part.strip()
        if not part:
            continue
        m = re.fullmatch(r"(\d+)\s*-\s*(\d+)|(\d+)", part)
        if not m:
            raise ConfigError(flag, "seeds", f"must list seeds >= 0, like 0-4 or 0,2,5 (got {text!r})")
        if m.group(3) is not None:
            out.append(int(m.group(3)))
        else:
            a, b = int(m.group(1)), int(m.group(2))
            if b < a:
                raise ConfigError(flag, "seeds", f"range {part!r} runs backwards (write {b}-{a})")
            out.extend(range(a, b + 1))
    if not out:
        raise ConfigError(flag, "seeds", f"must name at least one seed, like 0-4 or 0,2,5 (got {text!r})")
    return sorted(set(out))


def parse_vary(items) -> dict[str, list[str]]:
    """``["circuit.plastic[0].eta=1e-4,3e-4"]`` as ``{key: [values]}`` (values as written,
    parsed later as any ``--set`` value is)."""
    out: dict[str, list[str]] = {}
    for item in items or ():
        key, sep, values = str(item).partition("=")
        key = key.strip()
        vals = [v.strip() for v in values.split(",") if v.strip()]
        if not sep or not key or not vals:
            raise ConfigError("--vary", key or str(item), f"must be KEY=V1,V2,... (got {item!r})")
        if key in out:
            raise ConfigError("--vary", key, "is varied twice")
        if len(set(vals)) != len(vals):
            raise ConfigError("--vary", key, f"repeats a value ({values})")
        out[key] = vals
    return out


def _key(item: str) -> str:
    return str(item).split("=", 1)[0].strip()


def _short(key: str) -> str:
    """The last part of a dotted key, without an index: ``circuit.plastic[0].eta`` -> ``eta``."""
    return re.sub(r"\[\d+\]", "", key.split(".")[-1])


@dataclass(frozen=True)
class Point:
    """One grid point: the value of each varied key."""

    index: int
    values: dict

    @property
    def overrides(self) -> tuple[str, ...]:
        return tuple(f"{k}={v}" for k, v in self.values.items())

    @property
    def label(self) -> str:
        if not self.values:
            return "base"
        shorts = [_short(k) for k in self.values]
        names = shorts if len(set(shorts)) == len(shorts) else list(self.values)
        text = ",".join(f"{n}={v}" for n, v in zip(names, self.values.values()))
        return re.sub(r"[^A-Za-z0-9_.,=+-]", "_", text)


def grid(vary: dict[str, list[str]]) -> list[Point]:
    """Every combination of the varied values, the first key slowest."""
    keys = list(vary)
    return [Point(i, dict(zip(keys, combo))) for i, combo in enumerate(itertools.product(*vary.values()))]


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: what a worker needs to make it."""

    experiment: str
    point: int
    label: str
    seed: int
    overrides: tuple[str, ...]
    folder: str
    config_hash: str
    figures: bool = False


def plan(experiment, seeds, vary: dict[str, list[str]], sets=(), out: str | Path = ".",
         figures: bool = False) -> tuple[list[Point], list[RunSpec], object, dict]:
    """Every run of the sweep, checked before anything runs: each grid point's config is
    loaded (a bad key or value fails here, naming it) and hashed per seed.  Returns the
    points, the runs, the experiment's task and the first point's resolved config."""
    from .experiment import check_seed, config_hash, load_experiment

    sets = tuple(sets)
    base = load_experiment(experiment, sets)[0]
    if hasattr(base, "parallel") and not any(_key(o) == "parallel" for o in sets):
        # the sweep's parallelism is across runs: a world process per run would only
        # compete with the other workers for the cores (same results bit for bit)
        sets = sets + ("parallel=false",)
    points = grid(vary)
    # absolute paths: a worker on another machine or in another folder finds the same files
    ref = str(Path(experiment).resolve()) if Path(experiment).is_file() else str(experiment)
    out = Path(out).resolve()
    labels = [p.label for p in points]
    if len(set(labels)) != len(labels):
        raise SweepError(f"two grid points would share a folder name ({labels})")
    specs, first = [], None
    for p in points:
        overrides = tuple(sets) + p.overrides
        cfg, path, task, files = load_experiment(experiment, overrides, resolved=True)
        first = first or to_dict(cfg)
        for seed in seeds:
            check_seed(seed)
            folder = Path(out) / "runs" / p.label / f"seed-{seed}"
            specs.append(RunSpec(ref, p.index, p.label, int(seed), overrides, str(folder),
                                 config_hash(cfg, files, seed), figures))
    return points, specs, task, first


# ----------------------------------------------------------------------- one run

def folder_state(spec: RunSpec) -> str:
    """``new`` (nothing there), ``done`` (complete, same config), ``redo`` (running,
    interrupted, failed or unreadable: to be made again) or ``conflict`` (complete, with
    another config: never touched)."""
    folder = Path(spec.folder)
    if not folder.exists() or (folder.is_dir() and not any(folder.iterdir())):
        return "new"
    try:
        info = store.read_json(folder / store.RUN_FILE)
    except store.RunError:
        return "redo"
    if not isinstance(info, dict) or info.get("status") != "complete":
        return "redo"
    if info.get("config_hash") != spec.config_hash:
        return "conflict"
    if not (folder / "summary.json").exists():
        return "redo"
    return "done"


def run_one(spec: RunSpec) -> dict:
    """Make one run (on a worker): keep it if it is already complete with the same config,
    else clear what a dead or interrupted attempt left and run it.  Returns ``{status,
    wall_s, simulated}``; a run that fails is reported, not raised (its folder says why)."""
    from .experiment import RunFailed, run_experiment

    state = folder_state(spec)
    if state == "conflict":
        raise SweepError(f"{spec.folder}: a complete run of another config; refusing to overwrite it")
    if state == "done":
        return {"status": "complete", "wall_s": 0.0, "simulated": False}
    if state == "redo":
        shutil.rmtree(spec.folder)
    t0 = time.perf_counter()
    try:
        run_experiment(spec.experiment, out=spec.folder, seed=spec.seed, overrides=spec.overrides,
                       figures=spec.figures)
        status = "complete"
    except RunFailed as exc:
        status = f"failed: {exc.error}"
    return {"status": status, "wall_s": time.perf_counter() - t0, "simulated": True}


# ----------------------------------------------------------------------- results

def flatten(d: dict, prefix: str = "") -> dict:
    """Every scalar of a nested summary under a dotted key (lists by index, bools as 0/1,
    ``None`` left out)."""
    out: dict = {}
    items = d.items() if isinstance(d, dict) else enumerate(d)
    for k, v in items:
        key = f"{prefix}{k}"
        if isinstance(v, (dict, list, tuple)):
            out.update(flatten(v, key + "."))
        elif isinstance(v, bool):
            out[key] = int(v)
        elif isinstance(v, (int, float)):
            out[key] = v
    return out


@dataclass
class Row:
    spec: RunSpec
    status: str
    values: dict = field(default_factory=dict)


def read_row(spec: RunSpec) -> Row:
    """The results row of a run from its folder (its status, and its summary when complete)."""
    folder = Path(spec.folder)
    try:
        info = store.read_json(folder / store.RUN_FILE)
        status = info.get("status", "unknown") if isinstance(info, dict) else "corrupt"
    except store.RunError:
        return Row(spec, "missing")
    values = {}
    if status == "complete":
        values = flatten(store.read_json(folder / "summary.json"))
    return Row(spec, status, values)


def write_results_csv(path: Path, rows: list[Row], vary_keys: list[str], out: Path) -> None:
    """``results.csv``: one row per run, in grid then seed order; written atomically."""
    cols: list[str] = []
    seen = set()
    for r in rows:
        for k in r.values:
            if k not in seen:
                seen.add(k)
                cols.append(k)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["point", "label", *vary_keys, "seed", "status", "run", *cols])
    for r in sorted(rows, key=lambda r: (r.spec.point, r.spec.seed)):
        values = dict(zip(vary_keys, _point_values(r.spec, vary_keys)))
        w.writerow([r.spec.point, r.spec.label, *values.values(), r.spec.seed, r.status,
                    os.path.relpath(r.spec.folder, Path(out).resolve()), *[_cell(r.values.get(c)) for c in cols]])
    text = buf.getvalue()
    atomic_write(path, lambda fh: fh.write(text.encode("utf-8")))


def _point_values(spec: RunSpec, keys: list[str]) -> list[str]:
    own = dict(o.split("=", 1) for o in spec.overrides)
    return [own.get(k, "") for k in keys]


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("nan" if math.isnan(v) else ("inf" if v > 0 else "-inf"))
    return str(v)


def statistics(points: list[Point], rows: list[Row], pairs: list[tuple[str, str]], headline: list[str],
               *, resamples: int = 10_000, seed: int = BOOTSTRAP_SEED) -> list[dict]:
    """Per grid point: every numeric outcome over its complete runs (:func:`describe`) and
    every paired outcome ``phases.A.X - phases.B.X`` for the phase pairs (:func:`paired`).
    Each outcome's bootstrap draws from its own stream (seed, point, outcome), so adding
    an outcome or a point leaves the others' intervals as they were."""
    from .analysis.stats import describe, paired
    from .core.seeding import rng as stream

    out = []
    for p in points:
        done = sorted((r for r in rows if r.spec.point == p.index and r.status == "complete"),
                      key=lambda r: r.spec.seed)
        keys: list[str] = []
        for r in done:
            keys += [k for k in r.values if k not in keys]
        keys = [k for k in headline if k in keys] + [k for k in keys if k not in headline]

        def col(k):
            return np.array([float(r.values.get(k, math.nan)) for r in done])

        outcomes = {k: describe(col(k), stream(seed, f"sweep/{p.label}/{k}"), resamples=resamples).as_dict()
                    for k in keys}
        paired_out = {}
        for a, b in pairs:
            pa, pb = f"phases.{a}.", f"phases.{b}."
            sub = {}
            for k in keys:
                if k.startswith(pa) and (pb + k[len(pa):]) in keys:
                    name = k[len(pa):]
                    sub[name] = paired(col(k), col(pb + name),
                                       stream(seed, f"sweep/{p.label}/{a}-{b}/{name}"), resamples=resamples).as_dict()
            paired_out[f"{a}-{b}"] = sub
        out.append({"index": p.index, "label": p.label, "values": p.values,
                    "seeds": [r.spec.seed for r in done], "runs_complete": len(done),
                    "outcomes": outcomes, "paired": paired_out})
    return out


# ----------------------------------------------------------------------- the sweep

@dataclass
class SweepResult:
    out: Path
    points: list[Point]
    rows: list[Row]
    stats: list[dict]
    simulated: int
    figures: list[Path]
    headline: list[str]
    pairs: list[tuple[str, str]]
    dashboard: str | None = None


class _Lock:
    """An exclusive ``flock`` on ``DIR/.sweep.lock`` for the sweep's lifetime."""

    def __init__(self, folder: Path):
        self.path = folder / LOCK
        self.fh = None

    def __enter__(self):
        import fcntl

        self.fh = open(self.path, "a+")
        try:
            fcntl.flock(self.fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self.fh.close()
            raise SweepError(f"{self.path.parent}: another sweep is using this folder") from None
        return self

    def __exit__(self, *exc):
        self.fh.close()


def prepare_folder(out: Path) -> None:
    """``out`` must be absent, empty, or a sweep folder (it holds the marker file): a
    folder of anything else is never written into."""
    if out.exists():
        if not out.is_dir():
            raise SweepError(f"{out}: exists and is not a folder; choose another --out")
        if any(out.iterdir()) and not (out / MARKER).exists():
            raise SweepError(f"{out}: folder is not empty and holds no sweep; refusing to write into it "
                             f"(choose another --out)")
    out.mkdir(parents=True, exist_ok=True)
    marker = out / MARKER
    if not marker.exists():
        marker.write_text("snn-rat sweep folder: runs/, results.csv, sweep.json, figures/\n")


def sweep(experiment, seeds, vary: dict[str, list[str]] | None = None, sets=(), out: str | Path = "sweep",
          *, workers: int | None = None, scheduler: str | None = None, run_figures: bool = False,
          figures: bool = True, log=None, resamples: int = 10_000) -> SweepResult:
    """Run (or finish) a sweep into ``out`` and write its results; see the module's text.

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
    with _Lock(out):
        states = {s.folder: folder_state(s) for s in specs}
        clash = [f for f, st in states.items() if st == "conflict"]
        if clash:
            raise SweepError(f"{clash[0]}: a complete run of another config (its run.json hash differs); "
                             f"refusing to overwrite it (choose another --out)"
                             + (f"; {len(clash) - 1} more like it" if len(clash) > 1 else ""))
        todo = [s for s in specs if states[s.folder] != "done"]
        log(f"{len(specs)} runs: {len(specs) - len(todo)} complete, {len(todo)} to run")
        dashboard = None
        interrupted = None
        simulated = 0
        rows = {s.folder: read_row(s) for s in specs}

        def checkpoint(spec: RunSpec) -> None:   # a run finished: its row, then results.csv
            rows[spec.folder] = read_row(spec)
            write_results_csv(out / "results.csv", list(rows.values()), list(vary), out)

        if todo:
            try:
                simulated, dashboard = _execute(todo, workers, scheduler, log, checkpoint)
            except _Stopped as stop:
                interrupted = stop
                simulated = stop.simulated
        for s in specs:   # a run may have finished after its last report (a stop, a lost worker)
            if rows[s.folder].status != "complete":
                rows[s.folder] = read_row(s)
        rows, stats, reused = _write(out, points, specs, list(rows.values()), vary, pairs, headline,
                                     resamples=resamples)
        figs: list[Path] = []
        if figures and interrupted is None and task.sweep_figures:
            info = store.read_json(out / "sweep.json")
            drawn = [out / f for f in info.get("figures", [])]
            if reused and drawn and all(f.exists() for f in drawn):
                figs = drawn                     # drawn from these very runs already
            else:
                figs = task.sweep_figures(out, points, rows, stats, headline)
                info["figures"] = [str(f.relative_to(out)) for f in figs]
                store.write_json(out / "sweep.json", info)
    result = SweepResult(out, points, rows, stats, simulated, figs, headline, pairs, dashboard)
    if interrupted is not None:
        raise SweepInterrupted(result, interrupted.signum)
    return result


def _digest(specs, rows, vary, pairs, headline, resamples: int) -> str:
    """What the statistics and figures are made of: every run's folder, config hash,
    status and summary file (size and time), and the sweep's own settings."""
    import hashlib
    import json

    parts = []
    for spec, row in zip(specs, rows):
        f = Path(spec.folder) / "summary.json"
        st = f.stat() if f.exists() else None
        parts.append([spec.folder, spec.config_hash, row.status, st.st_size if st else 0, st.st_mtime_ns if st else 0])
    text = json.dumps([parts, vary, [list(p) for p in pairs], headline, resamples, BOOTSTRAP_SEED], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _write(out: Path, points, specs, rows: list[Row], vary, pairs, headline, *, resamples: int):
    """``results.csv`` and ``sweep.json``, unless the ``sweep.json`` there was made from
    exactly these runs (then its statistics are reused)."""
    write_results_csv(out / "results.csv", rows, list(vary), out)
    digest = _digest(specs, rows, vary, pairs, headline, resamples)
    try:
        old = store.read_json(out / "sweep.json")
        if old.get("inputs_digest") == digest:
            return rows, old["points"], True
    except (store.RunError, KeyError, AttributeError):
        pass
    st = statistics(points, rows, pairs, headline, resamples=resamples)
    store.write_json(out / "sweep.json", {
        "experiment": str(specs[0].experiment), "seeds": sorted({s.seed for s in specs}),
        "vary": vary, "set": list(specs[0].overrides[:len(specs[0].overrides) - len(vary)]),
        "runs": len(specs), "runs_complete": sum(r.status == "complete" for r in rows),
        "bootstrap": {"resamples": resamples, "level": 0.95, "seed": BOOTSTRAP_SEED, "statistic": "median"},
        "headline": headline, "pairs": [f"{a}-{b}" for a, b in pairs], "inputs_digest": digest, "points": st})
    return rows, st, False


class _Stopped(Exception):
    def __init__(self, signum: int, simulated: int):
        self.signum, self.simulated = signum, simulated


class SweepInterrupted(KeyboardInterrupt):
    """A sweep stopped by SIGINT or SIGTERM; ``result`` holds what was written (every run
    finished before is in ``results.csv``); ``exit_code`` is 130 or 143."""

    def __init__(self, result: SweepResult, signum: int):
        from .core.signals import exit_code, signal_name

        self.result, self.signum, self.exit_code = result, signum, exit_code(signum)
        done = sum(r.status == "complete" for r in result.rows)
        super().__init__(f"sweep stopped by {signal_name(signum)}: {done} of {len(result.rows)} runs complete "
                         f"in {result.out}; run the same command again to finish it")


def prepare_worker():
    """Run on each worker before its first task, in the worker's main thread: import
    Brian2 there (it installs its SIGINT handler at import, which only the main thread
    may do; tasks run in a worker thread)."""
    from .backends import prepare_worker as prepare

    prepare()


def _plugin():
    from dask.distributed import WorkerPlugin

    class ImportBrian2(WorkerPlugin):
        name = "snn-rat-import-brian2"

        def setup(self, worker):
            prepare_worker()

    return ImportBrian2()


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def _execute(todo: list[RunSpec], workers: int | None, scheduler: str | None, log, checkpoint) -> tuple[int, str | None]:
    """Run ``todo`` on Dask; ``checkpoint(spec)`` after every finished run.  Returns (runs
    simulated, dashboard address)."""
    import logging
    import signal

    from dask.distributed import Client, LocalCluster, as_completed

    from .core.signals import StopRequest

    cluster = None
    logging.getLogger("distributed").setLevel(logging.ERROR)
    if scheduler:
        client = Client(scheduler)
    else:
        n = workers or default_workers()
        if n < 1:
            raise SweepError(f"--workers must be >= 1 (got {n})")
        cluster = LocalCluster(n_workers=min(n, len(todo)), threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.ERROR)
        client = Client(cluster)
    client.register_plugin(_plugin())
    dashboard = client.dashboard_link
    log(f"dashboard {dashboard}")
    simulated = 0
    with StopRequest() as stop:
        try:
            futures = {client.submit(run_one, s, key=f"run-{s.label}-seed-{s.seed}-{s.config_hash[:8]}",
                                     pure=False, retries=0): s for s in todo}
            done = 0
            pending = as_completed(futures)
            while not pending.is_empty():
                if stop():
                    raise _Stopped(stop.signum, simulated)
                batch = pending.next_batch(block=False)
                if not batch:
                    time.sleep(0.1)
                    continue
                for fut in batch:
                    spec = futures[fut]
                    try:
                        res = fut.result()
                    except SweepError:
                        raise
                    except Exception as exc:  # noqa: BLE001 - KilledWorker and the like: reported, not fatal
                        res = {"status": f"failed: {type(exc).__name__}: {exc}", "wall_s": 0.0, "simulated": True}
                    done += 1
                    simulated += int(res["simulated"])
                    log(f"[{done}/{len(todo)}] {spec.label} seed {spec.seed}: {res['status']}"
                        + (f" ({res['wall_s']:.0f} s)" if res["wall_s"] else ""))
                    checkpoint(spec)
        except KeyboardInterrupt:
            raise _Stopped(stop.signum or signal.SIGINT, simulated) from None
        finally:
            try:
                client.close(timeout=10)
            finally:
                if cluster is not None:
                    cluster.close(timeout=10)
    return simulated, dashboard


def summary_lines(result: SweepResult) -> list[str]:
    """Per point: the headline outcomes' median and CI, and the paired tests."""
    lines = []
    for st in result.stats:
        head = f"{st['label']} ({st['runs_complete']} runs)"
        lines.append(head)
        for k in result.headline:
            o = st["outcomes"].get(k)
            if o and o["n"]:
                lines.append(f"  {k}: median {o['median']:.4g}, 95% CI [{o['ci_low']:.4g}, {o['ci_high']:.4g}]")
        for pair, sub in st["paired"].items():
            for name in ("red_zone_entries", "avoidances.color"):
                o = sub.get(name)
                if o and o["n"]:
                    lines.append(f"  {pair} {name}: median difference {o['median_difference']:.4g}, "
                                 f"95% CI [{o['ci_low']:.4g}, {o['ci_high']:.4g}], Wilcoxon p = {o['wilcoxon_p']:.3g}")
    return lines


def main_log(line: str) -> None:
    print(line, file=sys.stderr, flush=True)
