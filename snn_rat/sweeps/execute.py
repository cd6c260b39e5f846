"""Running a sweep's runs on Dask: the one module of the package that imports
``dask.distributed``.

Execution is on ``dask.distributed``: a ``LocalCluster`` of ``workers`` processes with one
thread each (default: the machine's cores), or the cluster at ``scheduler``.  A run is one
task (:func:`run_one`); each worker runs it in its own process (Brian2 and pybullet keep
global state, so a worker never runs two at once), with the world in that process too
(``parallel = false`` unless ``--set parallel=true``): the sweep's parallelism is across
runs, and a world process per run only competes with the other workers for the cores (on
2 cores, 2 workers with a world process each ran slower than 1).  The results are the
same bit for bit either way, and ``parallel`` is not part of the config hash.  Brian2
compiles its code into a shared cache directory under a file lock
(``brian2.utils.filelock``), so workers starting from a cold cache compile each module
once and the others wait for it.

Tasks run in a worker thread, where no signal handler may be installed: a worker plugin
(:func:`worker_plugin`) calls :func:`snn_rat.backends.prepare_worker` in each worker's
main thread before its first task (Brian2 installs its SIGINT handler at import).  The
driver owns the signals: Ctrl-C or SIGTERM raises :class:`Stopped` after shutting the
workers down.  When a worker dies mid-run, the scheduler hands its task to another
worker (Dask's ``allowed-failures``, 3 by default), which redoes the run from scratch; a
run lost that way is reported as failed, not raised.
"""

from __future__ import annotations

import os
import shutil
import time
from dataclasses import dataclass

from .plan import RunSpec, SweepError, folder_state


class Stopped(Exception):
    """The sweep was stopped by ``signum`` after ``simulated`` runs were made."""

    def __init__(self, signum: int, simulated: int):
        self.signum, self.simulated = signum, simulated


def run_one(spec: RunSpec) -> dict:
    """Make one run (on a worker): keep it if it is already complete with the same config,
    else clear what a dead or interrupted attempt left and run it.  Returns ``{status,
    wall_s, simulated}``; a run that fails is reported, not raised (its folder says why)."""
    from ..experiment import RunFailed, run_experiment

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


def worker_plugin():
    """A Dask worker plugin that prepares each worker for the backends in its main thread
    (:func:`snn_rat.backends.prepare_worker`), before its first task."""
    from dask.distributed import WorkerPlugin

    from ..backends import prepare_worker

    class PrepareWorker(WorkerPlugin):
        name = "snn-rat-prepare-worker"

        def setup(self, worker):
            prepare_worker()

    return PrepareWorker()


def default_workers() -> int:
    """The cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def connect(todo: list[RunSpec], workers: int | None, scheduler: str | None):
    """A client of the cluster at ``scheduler``, or of a new ``LocalCluster`` of
    ``workers`` single-thread processes (no more than there are runs).  Returns
    (client, the local cluster or ``None``)."""
    import logging

    from dask.distributed import Client, LocalCluster

    logging.getLogger("distributed").setLevel(logging.ERROR)
    if scheduler:
        return Client(scheduler), None
    n = workers or default_workers()
    if n < 1:
        raise SweepError(f"--workers must be >= 1 (got {n})")
    cluster = LocalCluster(n_workers=min(n, len(todo)), threads_per_worker=1, processes=True,
                           dashboard_address=":0", silence_logs=logging.ERROR)
    return Client(cluster), cluster


@dataclass
class Progress:
    """Runs finished (reported) and runs simulated so far."""

    total: int
    done: int = 0
    simulated: int = 0


def outcome(fut) -> dict:
    """A finished task's ``{status, wall_s, simulated}``; a task lost to a dead worker (and
    the like) as a failed run.  A :class:`SweepError` is raised."""
    try:
        return fut.result()
    except SweepError:
        raise
    except Exception as exc:  # noqa: BLE001 - KilledWorker and the like: reported, not fatal
        return {"status": f"failed: {type(exc).__name__}: {exc}", "wall_s": 0.0, "simulated": True}


def collect(futures: dict, progress: Progress, stop, log, checkpoint) -> None:
    """Wait for every task, reporting each finished run (``log``, then ``checkpoint``);
    raise :class:`Stopped` when ``stop()`` says a signal came."""
    from dask.distributed import as_completed

    pending = as_completed(futures)
    while not pending.is_empty():
        if stop():
            raise Stopped(stop.signum, progress.simulated)
        batch = pending.next_batch(block=False)
        if not batch:
            time.sleep(0.1)
            continue
        for fut in batch:
            spec = futures[fut]
            res = outcome(fut)
            progress.done += 1
            progress.simulated += int(res["simulated"])
            log(f"[{progress.done}/{progress.total}] {spec.label} seed {spec.seed}: {res['status']}"
                + (f" ({res['wall_s']:.0f} s)" if res["wall_s"] else ""))
            checkpoint(spec)


def execute(todo: list[RunSpec], workers: int | None, scheduler: str | None, log, checkpoint) -> tuple[int, str | None]:
    """Run ``todo`` on Dask; ``checkpoint(spec)`` after every finished run.  Returns (runs
    simulated, dashboard address); raises :class:`Stopped` on Ctrl-C or SIGTERM."""
    import signal

    from ..core.signals import StopRequest

    client, cluster = connect(todo, workers, scheduler)
    client.register_plugin(worker_plugin())
    dashboard = client.dashboard_link
    log(f"dashboard {dashboard}")
    progress = Progress(len(todo))
    with StopRequest() as stop:
        try:
            futures = {client.submit(run_one, s, key=f"run-{s.label}-seed-{s.seed}-{s.config_hash[:8]}",
                                     pure=False, retries=0): s for s in todo}
            collect(futures, progress, stop, log, checkpoint)
        except KeyboardInterrupt:
            raise Stopped(stop.signum or signal.SIGINT, progress.simulated) from None
        finally:
            try:
                client.close(timeout=10)
            finally:
                if cluster is not None:
                    cluster.close(timeout=10)
    return progress.simulated, dashboard
