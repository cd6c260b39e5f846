"""Wall time of a whole sweep on each physics world: MuJoCo against pybullet, per backend.

Run: ``python benchmarks/world_sweep.py [--seeds 0-19] [--workers 2] [--backends brian2,fixed_point]
[--keep DIR] [--out FILE.md]``.

For each backend in turn, a fresh ``snn-rat sweep`` of the default experiment
(``experiments/associative_learning.toml`` at its full length: 720 s of robot time a seed)
over ``--seeds`` on ``--workers`` local Dask workers, first with ``world=pybullet`` and then
with ``world=mujoco``, one after the other.  Each sweep is timed from the command's start to
its end (cluster start-up, every run, the statistics and the figures), with each world
running in the mode its factory chooses (pybullet in a process of its own, MuJoCo in the
worker's process).  Brian2's cache is warmed first by one short run on each world, so that
compiling is not counted.  Prints each wall time, the robot time over wall time of the whole
sweep, and the ratio ``mujoco / pybullet`` per backend.

``--keep DIR`` keeps the sweep folders (``DIR/<backend>_<world>``: their ``sweep.json``
hold each world's medians and 95% intervals over the seeds); without it they go to a
temporary folder; ``--out`` also writes what is printed, headed by the command and the
commit.  A measurement, not a test: quote it with the machine, and compare only
figures from one run of this script (machines of one kind differ up to 2.5x between days).
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from report import Tee, check_new, write_markdown

WORLDS = ("pybullet", "mujoco")


def sweep_cmd(out: Path, seeds: str, workers: int, backend: str, world: str, extra: tuple[str, ...] = ()) -> list[str]:
    """The ``snn-rat sweep`` command line for one backend on one world."""
    return [sys.executable, "-m", "snn_rat", "sweep", "--seeds", seeds, "--out", str(out),
            "--workers", str(workers), "--quiet",
            "--set", f"circuit_backend={backend}", "--set", f"world={world}",
            "--set", "record_sensors=false", *extra]


def timed(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    done = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        sys.exit(f"world_sweep: {' '.join(cmd)} ended with exit {done.returncode}:\n{done.stderr[-2000:]}")
    return wall


def n_seeds(spec: str) -> int:
    total = 0
    for part in spec.split(","):
        lo, _, hi = part.partition("-")
        total += (int(hi) - int(lo) + 1) if hi else 1
    return total


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0-19")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--backends", default="brian2,fixed_point")
    ap.add_argument("--keep", type=Path, help="keep the sweep folders under this folder (must not exist)")
    ap.add_argument("--out", type=Path, help="also write what is printed to this Markdown file (must not exist)")
    args = ap.parse_args()
    check_new(args.out)
    say = Tee()
    backends = args.backends.split(",")
    if args.keep is not None and args.keep.exists():
        sys.exit(f"world_sweep: {args.keep} exists; give a new folder, nothing there is overwritten")
    seeds = n_seeds(args.seeds)
    robot_s = 720.0 * seeds
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    say(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
          f"load average {load:.2f} at the start")
    say(f"the default experiment, {seeds} seeds ({robot_s:g} s of robot time a sweep), "
          f"{args.workers} workers, record_sensors=false")
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep if args.keep is not None else Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        for world in WORLDS:   # warm Brian2's cache on each world
            timed(sweep_cmd(Path(tmp) / f"warm-{world}", "0", 1, "brian2", world,
                            ("--set", "phases.training.duration_s=2", "--set", "phases.test.duration_s=1",
                             "--set", "phases.control.duration_s=1")))
        walls: dict[tuple[str, str], float] = {}
        for backend in backends:
            for world in WORLDS:
                wall = timed(sweep_cmd(root / f"{backend}_{world}", args.seeds, args.workers, backend, world))
                walls[backend, world] = wall
                say(f"  {backend:12s} {world:9s} {wall:7.1f} s wall, {robot_s / wall:5.1f}x real time "
                    f"over the sweep")
        say("\nmujoco / pybullet wall time:")
        for backend in backends:
            say(f"  {backend:12s} {walls[backend, 'mujoco'] / walls[backend, 'pybullet']:.2f}")
    if args.out is not None:
        write_markdown(args.out, "A whole sweep's wall time on each physics world", say.lines)


if __name__ == "__main__":
    main()
