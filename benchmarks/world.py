"""Cost of the simulated world's parts, and its real-time factor with every sensor on.

Run: ``python benchmarks/world.py [--ticks N]``.  Prints, per operation, the median and
the 90th percentile of the wall time over many repetitions, then the real-time factor
(robot seconds per wall second) of ``World.step`` driving a circle across the bumpers
with the LiDAR at 10 Hz, the camera at 10 Hz and the IMU at 200 Hz.

This is a measurement, not a test: it asserts nothing.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from snn_rat.perception.color import detect_colors
from snn_rat.worlds.pybullet.world import World


def timeit(fn, n: int) -> np.ndarray:
    out = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        fn()
        out[i] = time.perf_counter() - t0
    return out


def report(name: str, samples: np.ndarray, unit: float = 1e-3, label: str = "ms") -> None:
    med, p90 = np.median(samples) / unit, np.percentile(samples, 90) / unit
    print(f"{name:<40s} median {med:8.3f} {label}   p90 {p90:8.3f} {label}   (n={len(samples)})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=1200, help="control ticks for the real-time factor")
    ap.add_argument("--reps", type=int, default=300, help="repetitions per micro-benchmark")
    args = ap.parse_args()

    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    with World() as world:
        world.reset(0)
        c, robot = world.client, world.robot
        spec = world.robot_spec
        print(f"physics step {spec.physics.step_s * 1e3:.1f} ms, control period "
              f"{spec.physics.control_period_s * 1e3:.0f} ms, LiDAR {world.lidar.spec.n_rays} rays, "
              f"camera {spec.camera.width_px}x{spec.camera.height_px}, IMU {1 / spec.imu.period_s:.0f} Hz")
        report("physics step (stepSimulation)", timeit(c.stepSimulation, args.reps * 3))
        world.reset(0)
        report("LiDAR scan (one rayTestBatch + numpy)", timeit(lambda: world.lidar.scan(c, robot, 0.0), args.reps))
        report("camera frame (render only)", timeit(lambda: world.camera.render(c, robot), args.reps))
        img = world.camera.render(c, robot)
        report("colour detection (OpenCV HSV)", timeit(lambda: detect_colors(img, ("red",), 60.0), args.reps * 3))
        report("camera frame + colour detection", timeit(lambda: detect_colors(world.camera.capture(c, robot, 0.0).image, ("red",), 60.0), args.reps))
        report("reset (rebuild arena and robot)", timeit(lambda: world.reset(1), 10))

        world.reset(0)
        ticks = args.ticks
        t0 = time.perf_counter()
        for _ in range(ticks):
            world.step(0.30, 0.20)
        wall = time.perf_counter() - t0
        robot_time = ticks * world.control_period_s
        print(f"World.step, all sensors at their rates     {wall / ticks * 1e3:8.3f} ms per "
              f"{world.control_period_s * 1e3:.0f} ms tick")
        print(f"real-time factor                           {robot_time / wall:8.1f}x "
              f"({robot_time:.0f} s of robot time in {wall:.1f} s)")


if __name__ == "__main__":
    main()
