"""Worlds: the World protocol, the observation types, ``check_world``, and the pybullet
world in :mod:`snn_rat.worlds.pybullet`.  This package's top level imports no simulator."""

from .check import check_world
from .observation import CameraFrame, ImuReading, LidarScan, Observation, Pose, StepInfo, vibration, wrap_angle
from .protocol import WorldProtocol

__all__ = ["CameraFrame", "ImuReading", "LidarScan", "Observation", "Pose", "StepInfo", "WorldProtocol",
           "check_world", "vibration", "wrap_angle"]
