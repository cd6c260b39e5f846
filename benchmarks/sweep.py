"""Speed-up of ``snn-rat sweep`` with 2 workers over 1, for both world modes.

Run: ``python benchmarks/sweep.py [--runs 8] [--training-s 60] [--workers 1,2]``.

For each world mode (``parallel = false``: the world steps in the worker's own process;
``parallel = true``: in a process of its own) and each worker count, a fresh sweep of
``--runs`` seeds of the default experiment (training ``--training-s`` s, test and control
half of it) into a temporary folder, timed from the command's start to its end (cluster
start-up, runs, statistics and figures included).  Brian2's cache is warmed first by one
short run, so that compiling is not counted.  Prints the wall time and the speed-up.  A
measurement, not a test; quote it with the machine.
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


def timed_sweep(out: Path, runs: int, training_s: float, workers: int, parallel: bool) -> float:
    cmd = [sys.executable, "-m", "snn_rat", "sweep", "--seeds", f"0-{runs - 1}", "--out", str(out),
           "--workers", str(workers), "--quiet",
           "--set", f"phases.training.duration_s={training_s}",
           "--set", f"phases.test.duration_s={training_s / 2}",
           "--set", f"phases.control.duration_s={training_s / 2}",
           "--set", f"parallel={'true' if parallel else 'false'}"]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--training-s", type=float, default=60.0)
    ap.add_argument("--workers", default="1,2", help="worker counts to compare (default 1,2)")
    args = ap.parse_args()
    counts = [int(w) for w in args.workers.split(",")]
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    robot_s = args.training_s * 2
    print(f"{args.runs} runs of {robot_s:g} s of robot time each (training {args.training_s:g} s, "
          f"test and control {args.training_s / 2:g} s)")
    with tempfile.TemporaryDirectory() as tmp:
        timed_sweep(Path(tmp) / "warm", 1, 2.0, 1, False)
        for parallel in (False, True):
            mode = "separate-process world" if parallel else "in-process world"
            wall = {}
            for w in counts:
                wall[w] = timed_sweep(Path(tmp) / f"{mode[:3]}-{w}", args.runs, args.training_s, w, parallel)
                print(f"  {mode:24s} {w} worker(s): {wall[w]:6.1f} s wall, "
                      f"{args.runs * robot_s / wall[w]:5.1f}x real time over the sweep", flush=True)
            base = wall[counts[0]]
            for w in counts[1:]:
                print(f"  {mode:24s} speed-up {counts[0]} -> {w} workers: {base / wall[w]:.2f}x")


if __name__ == "__main__":
    main()
