"""The World protocol: what the closed loop needs from a world, simulated or real.

A world is reset under a seed with options a task chooses (which props stand, where the
robot starts), then stepped asynchronously: ``start_step(left, right)`` holds the wheel
speeds (m/s at the tyre) for one control period and returns at once; ``result()`` waits
for the step and returns ``(Observation, StepInfo)``.  The split lets the neural backend
simulate the tick while the world steps.  Same seed, same options, same commands: the
same observations, bit for bit (:func:`snn_rat.worlds.check.check_world`).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from .observation import Observation, StepInfo


@runtime_checkable
class WorldProtocol(Protocol):
    control_period_s: float
    sensor_periods: dict[str, float]   # lidar, camera, imu, odometry: seconds

    def reset(self, seed: int, options: dict | None = None) -> tuple[Observation, StepInfo]: ...

    def start_step(self, left: float, right: float) -> None: ...

    def result(self) -> tuple[Observation, StepInfo]: ...

    def timing(self) -> dict[str, float]: ...

    def close(self) -> None: ...
