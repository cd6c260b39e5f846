"""The fastest the closed loop could run on this machine: the floors of its two halves.

Run: ``python benchmarks/loop_floor.py [--repeats 5] [--dt 0.001]``.

Within one control tick (50 ms of robot time) the world process steps the robot under
the command of the last tick while the main process runs the neural steps; the command
of the next tick needs the observation this step makes.  Whatever the code around them,
a tick therefore costs at least the largest of

- **the world's own C++ work** of a tick: ``steps_per_tick`` bare ``stepSimulation``
  calls, plus the LiDAR's ``rayTestBatch`` and the camera's ``getCameraImage`` each
  times the share of ticks that take them (10 Hz of a 20 Hz tick: one half), with no
  Python around them; the main process's per-tick work (perception, the pose estimate,
  the controller) comes on top of it, since the next command needs it;
- **the neural network alone**: the default circuit's Brian2 network run for 10 s with
  a do-nothing tick, no world, no coding;
- and, since the loop keeps two processes busy at once, **their sum** shared perfectly
  between (at most) two cores.

The LiDAR is timed on one thread: that is its work, and the loop's other core is running
the network.  Each floor is printed as milliseconds per tick and as the real-time factor
it bounds (50 ms divided by it), best and median of ``--repeats`` repetitions, to be put
beside a measured loop (``benchmarks/closed_loop.py``, one after the other: this
machine's speed varies by up to 2x within an hour).  The sensor
rates, the LiDAR's ray count and cast length and the camera's size are the robot
file's.  A measurement, not a test: it asserts nothing.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from snn_rat.backends.brian2 import Brian2Backend
from snn_rat.model.circuit import load_circuit
from snn_rat.worlds.pybullet.world import World


def per_call(fn, n: int, repeats: int) -> np.ndarray:
    """Mean wall time of one call of ``fn`` (s), over ``n`` calls, ``repeats`` times."""
    out = np.empty(repeats)
    for r in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        out[r] = (time.perf_counter() - t0) / n
    return out


def world_floor(repeats: int) -> tuple[dict[str, np.ndarray], np.ndarray, tuple]:
    """Per-call cost of the world's C++ calls (the robot driven onto the arena first),
    their cost per tick, and the tick's make-up (steps, LiDAR and camera every n ticks, period)."""
    with World("open_field") as w:
        w.reset(0, {})
        for _ in range(20):
            w.step(0.2, 0.2)
        c, robot = w.client, w.robot
        starts, ends = w.lidar.rays(c, robot)
        view = w.camera.view_matrix(c, robot)
        parts = {
            "physics step": per_call(c.stepSimulation, 2000, repeats),
            # one thread: the work of the scan (the loop's other core runs the network)
            "LiDAR rayTestBatch": per_call(lambda: c.rayTestBatch(starts, ends, numThreads=1), 100, repeats),
            "camera getCameraImage": per_call(lambda: w.camera.raw_image(c, view), 100, repeats),
        }
        tick = parts["physics step"] * w.steps_per_tick + parts["LiDAR rayTestBatch"] / w.lidar_every \
            + parts["camera getCameraImage"] / w.camera_every
        info = (w.steps_per_tick, w.lidar_every, w.camera_every, w.control_period_s)
    return parts, tick, info


def network_floor(repeats: int, dt_s: float, period_s: float) -> np.ndarray:
    """Wall time per control tick of the default circuit's network alone (s)."""
    b = Brian2Backend(load_circuit("associative"), dt_s=dt_s, tick_period_s=period_s)
    b.run(0.5, tick=lambda t: None)  # Brian2 compiles its code once
    out = np.empty(repeats)
    for r in range(repeats):
        t0 = time.perf_counter()
        b.run(10.0, tick=lambda t: None)
        out[r] = (time.perf_counter() - t0) * period_s / 10.0
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--dt", type=float, default=0.001, help="neural time step (s)")
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    parts, tick, (steps, lidar_every, camera_every, period) = world_floor(args.repeats)
    print(f"\nworld, per call (best / median of {args.repeats}):")
    for name, v in parts.items():
        print(f"  {name:<24s} {v.min() * 1e3:7.3f} / {np.median(v) * 1e3:7.3f} ms")
    print(f"  per {period * 1e3:.0f} ms tick: {steps} steps + LiDAR / {lidar_every} + camera / {camera_every}"
          f" = {tick.min() * 1e3:.2f} / {np.median(tick) * 1e3:.2f} ms"
          f"  -> at most {period / tick.min():.1f}x / {period / np.median(tick):.1f}x real time")
    net = network_floor(args.repeats, args.dt, period)
    print(f"\nnetwork alone at dt = {args.dt * 1e3:g} ms ({round(period / args.dt)} steps per tick): "
          f"{net.min() * 1e3:.2f} / {np.median(net) * 1e3:.2f} ms per tick"
          f"  -> at most {period / net.min():.1f}x / {period / np.median(net):.1f}x real time")
    cores = os.cpu_count() or 1
    both = (tick.min() + net.min()) / min(cores, 2), (np.median(tick) + np.median(net)) / min(cores, 2)
    print(f"\nboth on {min(cores, 2)} cores, perfectly shared: {both[0] * 1e3:.2f} / {both[1] * 1e3:.2f} ms per tick"
          f"  -> at most {period / both[0]:.1f}x / {period / both[1]:.1f}x real time")


if __name__ == "__main__":
    main()
