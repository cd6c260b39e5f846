"""What a world hands the loop each tick, whatever simulates it (or a real robot).

Frames: the arena frame has its origin at the centre of the floor, z up, bearings
counter-clockwise from +x; the robot frame has x forward, y left, z up.  Metres, seconds,
radians, m/s^2 and rad/s throughout.

An :class:`Observation` holds only what the robot's own sensors report; the ground truth
a simulator knows beside it (true pose, contacts, tilt) is in :class:`StepInfo`, which a
real robot would not have.  Tasks may read ``info`` for their metrics; the circuit never
sees it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

G_STANDARD = 9.81  # m/s^2, the paper's g in a = sqrt(x^2 + y^2 + (z - g)^2)


def vibration(accel: np.ndarray, g: float = G_STANDARD) -> np.ndarray:
    """The paper's vibration magnitude ``a = sqrt(x^2 + y^2 + (z - g)^2)`` (m/s^2).

    ``accel`` is specific force in the robot frame, ``(..., 3)``; a robot at rest reads
    ``(0, 0, g)`` and so a vibration of 0.
    """
    accel = np.asarray(accel, dtype=float)
    return np.sqrt(accel[..., 0] ** 2 + accel[..., 1] ** 2 + (accel[..., 2] - g) ** 2)


@dataclass
class Pose:
    """Planar pose in the arena frame: metres and radians (yaw wrapped to (-pi, pi])."""

    x: float
    y: float
    yaw: float

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.yaw])


@dataclass
class LidarScan:
    """One scan: ``angles`` (rad, robot frame) and ``ranges`` (m; ``inf`` = no valid return)."""

    t: float
    angles: np.ndarray
    ranges: np.ndarray


@dataclass
class CameraFrame:
    """An RGB frame, ``HxWx3 uint8``, taken at ``t`` with horizontal field of view ``hfov_deg``."""

    t: float
    image: np.ndarray
    hfov_deg: float


@dataclass
class ImuReading:
    """IMU samples of the last control period.

    ``accel`` is specific force in the robot frame (m/s^2, gravity included: a robot at
    rest reads about (0, 0, 9.81)), ``gyro`` the angular rate in the robot frame (rad/s),
    ``vibration`` the paper's magnitude of each sample; shape ``(n,)`` or ``(n, 3)``.
    """

    t: np.ndarray
    accel: np.ndarray
    gyro: np.ndarray
    vibration: np.ndarray

    @property
    def peak(self) -> float:
        """Largest vibration in the period (m/s^2)."""
        return float(self.vibration.max()) if self.vibration.size else 0.0


@dataclass
class Observation:
    """What the robot senses at the end of a tick.

    ``imu`` holds the samples of the tick just ended; ``lidar`` and ``camera`` the latest
    scan and frame (their ``t`` says when they were taken; a sensor not due keeps its last
    reading); ``odom_pose`` the robot's dead-reckoned pose; ``wheel_speeds`` the wheel
    surface speeds (m/s) the motor controller applied.
    """

    tick: int
    t: float
    lidar: LidarScan
    camera: CameraFrame
    imu: ImuReading
    odom_pose: Pose
    wheel_speeds: tuple[float, float]


@dataclass
class StepInfo:
    """Ground truth beside an observation: the true pose, whether any robot link touched a
    wall or a bumper during the tick, and the robot's tilt from the vertical (rad)."""

    true_pose: Pose
    wall_contact: bool
    bumper_contact: bool
    tilt_rad: float
