"""The robot as data: a small differential-drive robot (:class:`RobotSpec`), its physics
time steps and its sensors (LiDAR, camera, IMU, wheel odometry), engine-free (no engine is
imported here); :func:`snn_rat.worlds.spec.load_robot` reads one from ``sim/robots``.
Lengths are in metres, angles in degrees (``*_deg``), times in seconds, speeds in m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..core.config import Check
from ..core.timebase import is_multiple


@dataclass(frozen=True)
class PhysicsSpec:
    """Time steps of the world: ``control_period_s`` must be a whole number of ``step_s``."""

    step_s: float = 0.005
    control_period_s: float = 0.05
    gravity_m_s2: float = 9.81
    solver_iterations: int = 50

    def validate(self, check: Check) -> None:
        check.positive(self, "step_s", "control_period_s", "gravity_m_s2", "solver_iterations")
        check.that(is_multiple(self.control_period_s, self.step_s), "control_period_s",
                   f"must be a whole number of physics steps step_s={self.step_s} "
                   f"(got {self.control_period_s!r})")


@dataclass(frozen=True)
class LidarSpec:
    """A 2-D scanning LiDAR (the paper's EAI X2L): 270 deg field of view, 90 deg blind behind."""

    link: str = "lidar_link"
    period_s: float = 0.1
    fov_deg: float = 270.0
    resolution_deg: float = 1.0
    range_min_m: float = 0.1
    range_max_m: float = 8.0
    noise_std_m: float = 0.003

    def validate(self, check: Check) -> None:
        check.positive(self, "period_s", "resolution_deg", "range_max_m")
        check.non_negative(self, "range_min_m", "noise_std_m")
        check.that(0 < self.fov_deg <= 360, "fov_deg", f"must be in (0, 360] (got {self.fov_deg!r})")
        check.that(self.range_min_m < self.range_max_m, "range_min_m",
                   f"must be below range_max_m={self.range_max_m} (got {self.range_min_m!r})")

    @property
    def n_rays(self) -> int:
        n = int(round(self.fov_deg / self.resolution_deg))
        return n if self.fov_deg >= 360 else n + 1

    def angles(self) -> np.ndarray:
        """Every ray's bearing in the robot frame (rad): a full circle from -pi in equal
        steps, or ``fov_deg`` centred on the heading, both ends included."""
        if self.fov_deg >= 360:
            return -math.pi + np.arange(self.n_rays) * 2 * math.pi / self.n_rays
        half = math.radians(self.fov_deg) / 2
        return np.linspace(-half, half, self.n_rays)


@dataclass(frozen=True)
class CameraSpec:
    """Forward RGB camera rendered by pybullet's CPU renderer."""

    link: str = "camera_link"
    period_s: float = 0.1
    width_px: int = 64
    height_px: int = 48
    hfov_deg: float = 60.0
    near_m: float = 0.02
    far_m: float = 10.0
    noise_std: float = 2.0  # Gaussian pixel noise, in 8-bit intensity units

    def validate(self, check: Check) -> None:
        check.positive(self, "period_s", "width_px", "height_px", "near_m")
        check.non_negative(self, "noise_std")
        check.that(0 < self.hfov_deg < 180, "hfov_deg", f"must be in (0, 180) (got {self.hfov_deg!r})")
        check.that(self.far_m > self.near_m, "far_m", f"must exceed near_m={self.near_m} (got {self.far_m!r})")

    @property
    def vfov_deg(self) -> float:
        """Vertical field of view (pybullet's projection takes this one)."""
        t = math.tan(math.radians(self.hfov_deg) / 2) * self.height_px / self.width_px
        return math.degrees(2 * math.atan(t))


@dataclass(frozen=True)
class ImuSpec:
    """Accelerometer and gyro; ``period_s`` must be a whole number of physics steps."""

    link: str = "imu_link"
    period_s: float = 0.005
    accel_noise_std_m_s2: float = 0.05
    gyro_noise_std_rad_s: float = 0.005

    def validate(self, check: Check) -> None:
        check.positive(self, "period_s")
        check.non_negative(self, "accel_noise_std_m_s2", "gyro_noise_std_rad_s")


@dataclass(frozen=True)
class OdometrySpec:
    """Wheel odometry: dead reckoning from the wheel encoders.

    The estimate believes wheel radius ``wheel_radius_m * (1 + radius_error_left/right)``
    (a calibration error, the main source of drift on a real robot), and each encoder
    increment carries a random slip factor ``1 + N(0, slip_std)``.  Encoders count
    ``ticks_per_rev`` ticks per revolution (0: no quantisation).

    ``heading = "gyro"`` fuses the IMU: the heading integrates the gyro's z rate (with its
    noise) and the wheels give the distance, as a ROS robot's odometry filter does; a
    wheel-only heading (``"wheels"``) drifts by ``(e_r - e_l) / b`` rad per metre, about
    1.5 deg per metre at the default calibration errors.
    """

    radius_error_left: float = 0.003
    radius_error_right: float = -0.003
    slip_std: float = 0.02
    ticks_per_rev: int = 2048
    heading: str = "gyro"

    def validate(self, check: Check) -> None:
        check.non_negative(self, "slip_std", "ticks_per_rev")
        check.that(self.heading in ("gyro", "wheels"), "heading",
                   f"must be 'gyro' or 'wheels' (got {self.heading!r})")
        for name in ("radius_error_left", "radius_error_right"):
            check.that(abs(getattr(self, name)) < 0.5, name, f"must be within +-0.5 (got {getattr(self, name)!r})")


@dataclass(frozen=True)
class RobotSpec:
    """A small differential-drive robot and its sensors."""

    urdf: str = "rat_bot.urdf"
    left_wheel_joint: str = "left_wheel_joint"
    right_wheel_joint: str = "right_wheel_joint"
    caster_link: str = "caster_link"
    wheel_radius_m: float = 0.04
    wheel_separation_m: float = 0.23
    max_wheel_torque_nm: float = 0.3
    max_wheel_speed_m_s: float = 0.5
    max_wheel_accel_m_s2: float = 1.0
    cruise_speed_m_s: float = 0.25
    wheel_friction: float = 1.0
    physics: PhysicsSpec = field(default_factory=PhysicsSpec)
    lidar: LidarSpec = field(default_factory=LidarSpec)
    camera: CameraSpec = field(default_factory=CameraSpec)
    imu: ImuSpec = field(default_factory=ImuSpec)
    odometry: OdometrySpec = field(default_factory=OdometrySpec)

    def validate(self, check: Check) -> None:
        check.positive(self, "wheel_radius_m", "wheel_separation_m", "max_wheel_torque_nm",
                       "max_wheel_speed_m_s", "max_wheel_accel_m_s2", "cruise_speed_m_s",
                       "wheel_friction")
        check.that(self.cruise_speed_m_s <= self.max_wheel_speed_m_s, "cruise_speed_m_s",
                   f"must not exceed max_wheel_speed_m_s={self.max_wheel_speed_m_s}")
        ctl = self.physics.control_period_s
        for name, period in (("lidar.period_s", self.lidar.period_s),
                             ("camera.period_s", self.camera.period_s)):
            check.that(is_multiple(period, ctl), name,
                       f"must be a whole number of control periods {ctl} s (got {period!r})")
        check.that(is_multiple(self.imu.period_s, self.physics.step_s), "imu.period_s",
                   f"must be a whole number of physics steps {self.physics.step_s} s "
                   f"(got {self.imu.period_s!r})")
        check.that(is_multiple(ctl, self.imu.period_s), "imu.period_s",
                   f"must divide the control period {ctl} s (got {self.imu.period_s!r})")
