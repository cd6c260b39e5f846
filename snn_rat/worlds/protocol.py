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


class InProcessWorld:
    """What a world stepped in the caller's process shares: the control period and the
    sensor periods from its ``robot_spec``, the time of its ``tick``, the protocol's two
    halves over its own ``step(left, right)`` (``start_step`` steps at once, ``result``
    hands the step back), and ``with world:`` closing it.  The pybullet and the kinematic
    engines both use it."""

    robot_spec = None   # a snn_rat.worlds.spec.RobotSpec, set by the world
    tick = 0
    _pending = None

    @property
    def control_period_s(self) -> float:
        return self.robot_spec.physics.control_period_s

    @property
    def sensor_periods(self) -> dict[str, float]:
        """Sampling period (s) of each sensor."""
        s = self.robot_spec
        return {"lidar": s.lidar.period_s, "camera": s.camera.period_s, "imu": s.imu.period_s,
                "odometry": s.physics.control_period_s}

    @property
    def t(self) -> float:
        return self.tick * self.control_period_s

    def step(self, left: float, right: float) -> tuple[Observation, StepInfo]:
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def start_step(self, left: float, right: float) -> None:
        """Step now; :meth:`result` hands back what it produced."""
        if self._pending is not None:
            raise RuntimeError("start_step() twice without result()")
        self._pending = self.step(left, right)

    def result(self) -> tuple[Observation, StepInfo]:
        out, self._pending = self._pending, None
        if out is None:
            raise RuntimeError("result() without a started step")
        return out
