"""Cost of the spatial-cell models and of the analysis, vectorised over many positions.

Run: ``python benchmarks/spatial.py``.  Prints the median wall time of each operation over
repeated calls.  The target for the spiking circuit's grid drive is a grid cell's rate at
10^6 positions in under 0.2 s on a 2-core machine.  A measurement, not a test.
"""

from __future__ import annotations

import math
import os
import platform
import time

import numpy as np

from snn_rat.core import seeding
from snn_rat.analysis import grid_stats, ideal_rate_map, square_edges
from snn_rat.spatial import GridCell, RandomWalkSpec, place_cell_at, random_walk


def median_time(fn, reps: int = 7) -> float:
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main() -> None:
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"numpy {np.__version__}")
    n = 10 ** 6
    p = seeding.rng(0, "bench").uniform(-1.3, 1.3, (n, 2))
    cell = GridCell.from_vector([1.0, math.pi / 4, 0.5, 0.0])
    robot_cell = GridCell.from_vector([8.8, math.pi / 4, 0.5, 1.2])
    pc = place_cell_at((0.3, 0.2), [1.2, 1.53, 1.94, 2.47, 3.14, 4.0], np.radians([0, 10, 20, 30, 40, 50]))
    rows = [
        ("grid cell rate, G = [1.0, pi/4, 0.5, 0]", lambda: cell.rate(p)),
        ("grid cell rate, G = [8.8, pi/4, 0.5, 1.2]", lambda: robot_cell.rate(p)),
        ("interference model rate", lambda: cell.interference(p)),
        ("place cell from 6 grid cells", lambda: pc.rate(p)),
    ]
    for name, fn in rows:
        t = median_time(fn)
        print(f"{name:<44s} 10^6 positions: {t * 1e3:7.1f} ms  ({t / n * 1e9:5.1f} ns/position)")
    edges = square_edges(1.3, 0.02)
    rm = ideal_rate_map(cell.rate, edges, 1.3)
    t = median_time(lambda: grid_stats(rm))
    print(f"{'gridness + spacing + orientation, 130x130':<44s} {t * 1e3:7.1f} ms")
    t = median_time(lambda: random_walk(RandomWalkSpec(), 600.0, 0.02, seeding.rng(0, "walk")), 3)
    print(f"{'random walk, 10 min at dt = 20 ms':<44s} {t * 1e3:7.1f} ms")


if __name__ == "__main__":
    main()
