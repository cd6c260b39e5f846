"""What the world is, as data: the arena and the robot with its sensors.

Engine-free dataclasses, which every world engine turns into its own bodies (no engine is
imported here): :func:`load_arena` and :func:`load_robot` read the TOML
files in ``sim/`` strictly (see :mod:`snn_rat.core.config`).  Lengths are in metres, angles in
the files in degrees (``*_deg``), times in seconds, speeds in m/s.

Arena frame: origin at the centre of the floor, z up; a bearing of 0 deg points along +x
and bearings grow counter-clockwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

import numpy as np

from ..core.config import Check, ConfigError
from ..core.resources import load_spec
from ..core.timebase import is_multiple

# Colours the arena may use, as RGBA for the renderer.  Colour *detection* thresholds live
# in :mod:`snn_rat.perception.color` (HSV); the two tables share these names.
COLORS_RGBA: dict[str, tuple[float, float, float, float]] = {
    "red": (0.85, 0.08, 0.08, 1.0),
    "green": (0.10, 0.65, 0.15, 1.0),
    "blue": (0.10, 0.20, 0.85, 1.0),
    "yellow": (0.90, 0.85, 0.10, 1.0),
    "white": (0.88, 0.88, 0.86, 1.0),
    "grey": (0.55, 0.55, 0.55, 1.0),
    "dark_grey": (0.30, 0.30, 0.32, 1.0),
    "black": (0.08, 0.08, 0.08, 1.0),
    "orange": (0.95, 0.55, 0.10, 1.0),
}


def _check_color(check: Check, name: str, value: str) -> None:
    check.that(value in COLORS_RGBA, name,
               f"must be one of {', '.join(sorted(COLORS_RGBA))} (got {value!r})")


@dataclass(frozen=True)
class WallArc:
    """A coloured stretch of the wall: the visual cue (red by default)."""

    color: str = "red"
    center_deg: float = 0.0
    width_deg: float = 60.0

    def validate(self, check: Check) -> None:
        _check_color(check, "color", self.color)
        check.that(0 < self.width_deg <= 360, "width_deg",
                   f"must be in (0, 360] (got {self.width_deg!r})")


@dataclass(frozen=True)
class BumperField:
    """A field of ``count`` parallel road-bumper bars.

    The field's centre lies at ``distance_m`` from the arena centre on bearing
    ``center_deg``.  Bars run across that radial line (rotated by ``orientation_deg``) and
    follow each other ``spacing_m`` apart (centre to centre) along it.  Each bar is a
    trapezoidal prism: ``height_m`` high, ``width_m`` wide at the floor, ``top_width_m`` at
    the top, ``length_m`` long.
    """

    center_deg: float = 0.0
    distance_m: float = 0.7
    count: int = 3
    spacing_m: float = 0.2
    height_m: float = 0.025
    width_m: float = 0.14
    top_width_m: float = 0.02
    length_m: float = 0.9
    orientation_deg: float = 0.0

    def validate(self, check: Check) -> None:
        check.positive(self, "height_m", "width_m", "length_m", "count")
        check.non_negative(self, "distance_m", "top_width_m")
        check.that(self.height_m <= 0.05, "height_m",
                   f"must be <= 0.05 m: a road bumper is a low bar (got {self.height_m!r})")
        check.that(self.top_width_m < self.width_m, "top_width_m",
                   f"must be smaller than width_m={self.width_m} (got {self.top_width_m!r})")
        if self.count > 1:
            check.that(self.spacing_m >= self.width_m, "spacing_m",
                       f"must be >= width_m={self.width_m} so bars do not overlap (got {self.spacing_m!r})")

    def bars(self) -> list[tuple[float, float, float]]:
        """Centre ``(x, y)`` and yaw (rad) of every bar; the bar's length runs along its local y."""
        b = math.radians(self.center_deg)
        yaw = b + math.radians(self.orientation_deg)
        ux, uy = math.cos(yaw), math.sin(yaw)  # along the direction of travel over the bars
        cx, cy = self.distance_m * math.cos(b), self.distance_m * math.sin(b)
        out = []
        for i in range(self.count):
            off = (i - (self.count - 1) / 2) * self.spacing_m
            out.append((cx + off * ux, cy + off * uy, yaw))
        return out

    def corners(self) -> list[tuple[float, float]]:
        """Floor-level corners of every bar (for the inside-the-arena check and plots)."""
        pts = []
        for x, y, yaw in self.bars():
            c, s = math.cos(yaw), math.sin(yaw)
            for dx in (-self.width_m / 2, self.width_m / 2):
                for dy in (-self.length_m / 2, self.length_m / 2):
                    pts.append((x + c * dx - s * dy, y + s * dx + c * dy))
        return pts


@dataclass(frozen=True)
class RedZone:
    """The area where the bumpers of field ``bumper_field`` lie, grown by ``margin_m``.

    Entries into it are what an experiment counts, also in phases that remove the bars.
    With ``arc`` (an index into the arena's ``arcs``) the zone keeps that shape but stands in
    front of that arc instead: rotated about the centre by the arc's bearing less the
    bumper field's (``blue_zone``: the place in front of a second cue that has no bars).
    """

    bumper_field: int = 0
    margin_m: float = 0.12  # about the robot's half-length: touching a bar counts as entering
    arc: int = -1           # -1: where the bumper field lies

    def validate(self, check: Check) -> None:
        check.non_negative(self, "margin_m", "bumper_field")
        check.that(self.arc >= -1, "arc", f"must be -1 (the bumpers' place) or an index into arcs (got {self.arc})")


ZONES = ("red_zone", "blue_zone")  # the arena's zones; entries into each are counted


def zone_frame(bf: BumperField, margin_m: float) -> tuple[float, float, float, float, float]:
    """Centre ``(x, y)``, yaw and half-extents (along the travel, across it) of a zone."""
    bars = bf.bars()
    cx = sum(b[0] for b in bars) / len(bars)
    cy = sum(b[1] for b in bars) / len(bars)
    half_along = (bf.count - 1) * bf.spacing_m / 2 + bf.width_m / 2 + margin_m
    half_across = bf.length_m / 2 + margin_m
    return cx, cy, bars[0][2], half_along, half_across


@dataclass(frozen=True)
class Start:
    """The robot's start pose (the paper starts it at the centre)."""

    x_m: float = 0.0
    y_m: float = 0.0
    yaw_deg: float = 0.0


@dataclass(frozen=True)
class ArenaSpec:
    """A round open field with a coloured cue arc and road bumpers."""

    name: str = "open_field"
    radius_m: float = 1.3
    wall_height_m: float = 0.4
    wall_thickness_m: float = 0.05
    segments: int = 72
    wall_color: str = "white"
    floor_color: str = "dark_grey"
    floor_friction: float = 1.0
    arcs: tuple[WallArc, ...] = (WallArc(),)
    bumpers_enabled: bool = True
    bumpers: tuple[BumperField, ...] = (BumperField(),)
    start: Start = field(default_factory=Start)
    red_zone: RedZone | None = field(default_factory=RedZone)
    blue_zone: RedZone | None = None   # a second zone, e.g. in front of a second cue (``arc = 1``)

    def validate(self, check: Check) -> None:
        check.positive(self, "radius_m", "wall_thickness_m", "floor_friction")
        for name in ZONES:
            z = getattr(self, name)
            if z is None:
                continue
            check.that(z.bumper_field < len(self.bumpers), f"{name}.bumper_field",
                       f"names bumper field {z.bumper_field}, but the arena has {len(self.bumpers)}")
            check.that(z.arc < len(self.arcs), f"{name}.arc",
                       f"names arc {z.arc}, but the arena has {len(self.arcs)}")
        check.that(self.wall_height_m >= 0.3, "wall_height_m",
                   f"must be >= 0.3 m so the LiDAR sees the wall (got {self.wall_height_m!r})")
        check.that(self.segments >= 48, "segments",
                   f"must be >= 48 so the wall reads as a circle (got {self.segments!r})")
        _check_color(check, "wall_color", self.wall_color)
        _check_color(check, "floor_color", self.floor_color)
        for i, bf in enumerate(self.bumpers):
            for x, y in bf.corners():
                r = math.hypot(x, y)
                check.that(r < self.radius_m, f"bumpers[{i}]",
                           f"lies outside the arena: a bar corner at ({x:.2f}, {y:.2f}) m is "
                           f"{r:.2f} m from the centre, radius_m is {self.radius_m}")
        r0 = math.hypot(self.start.x_m, self.start.y_m)
        check.that(r0 < self.radius_m - 0.15, "start",
                   f"must leave room for the robot inside the wall (start is {r0:.2f} m from the "
                   f"centre, radius_m is {self.radius_m})")

    def zones(self) -> tuple[str, ...]:
        """Names of the zones this arena defines, of :data:`ZONES`."""
        return tuple(n for n in ZONES if getattr(self, n) is not None)

    def _zone_frame(self, zone: str):
        z = getattr(self, zone) if zone in ZONES else None
        if z is None:
            return None
        bf = self.bumpers[z.bumper_field]
        cx, cy, yaw, a, b = zone_frame(bf, z.margin_m)
        if z.arc >= 0:
            rot = math.radians(self.arcs[z.arc].center_deg - bf.center_deg)
            c, s = math.cos(rot), math.sin(rot)
            cx, cy, yaw = c * cx - s * cy, s * cx + c * cy, yaw + rot
        return cx, cy, yaw, a, b

    def zone_polygon(self, zone: str = "red_zone") -> list[tuple[float, float]]:
        """Corners of a zone (empty if the arena defines none of that name)."""
        fr = self._zone_frame(zone)
        if fr is None:
            return []
        cx, cy, yaw, a, b = fr
        c, s = math.cos(yaw), math.sin(yaw)
        return [(cx + c * u - s * v, cy + s * u + c * v) for u, v in ((-a, -b), (a, -b), (a, b), (-a, b))]

    def distance_to_zone(self, x: float, y: float, zone: str = "red_zone") -> float:
        """Distance (m) from ``(x, y)`` to the zone's rectangle, 0 inside (inf: no such zone)."""
        fr = self._zone_frame(zone)
        if fr is None:
            return math.inf
        cx, cy, yaw, a, b = fr
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = x - cx, y - cy
        return math.hypot(max(abs(c * dx + s * dy) - a, 0.0), max(abs(-s * dx + c * dy) - b, 0.0))

    def in_zone(self, x: float, y: float, zone: str = "red_zone") -> bool:
        """Whether the point ``(x, y)`` lies in the zone (the red zone by default)."""
        fr = self._zone_frame(zone)
        if fr is None:
            return False
        cx, cy, yaw, a, b = fr
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = x - cx, y - cy
        return abs(c * dx + s * dy) <= a and abs(-s * dx + c * dy) <= b

    def segment_colors(self) -> list[str]:
        """Colour name of each wall segment; segment k spans bearings [k, k+1] * 360/segments."""
        out = []
        for k in range(self.segments):
            mid = (k + 0.5) * 360.0 / self.segments
            color = self.wall_color
            for arc in self.arcs:  # later arcs paint over earlier ones
                d = (mid - arc.center_deg + 180.0) % 360.0 - 180.0
                if abs(d) <= arc.width_deg / 2:
                    color = arc.color
            out.append(color)
        return out


# --------------------------------------------------------------------------- robot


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


# --------------------------------------------------------------------------- loading


def load_arena(name: str | Path = "open_field", overrides: Iterable[str] = ()) -> ArenaSpec:
    """Load an arena file (a path, or a name in ``sim/arenas``), with ``arena.*`` overrides."""
    return load_spec(ArenaSpec, name, "sim/arenas", "arena", overrides)[0]


def load_robot(name: str | Path = "rat_bot", overrides: Iterable[str] = ()) -> tuple[RobotSpec, Path]:
    """Load a robot file (a path, or a name in ``sim/robots``), with ``robot.*`` overrides.

    Returns the spec and the path of its URDF (resolved next to the robot file).
    """
    spec, path = load_spec(RobotSpec, name, "sim/robots", "robot", overrides)
    urdf = (path.parent / spec.urdf).resolve()
    if not urdf.is_file():
        raise ConfigError(str(path), "robot.urdf", f"names a file that does not exist: {urdf}")
    return spec, urdf


def link_offset_m(urdf: str | Path, link: str) -> tuple[float, float, float]:
    """Position (m) of ``link`` in the base frame: the sum of the fixed joints' origins from
    the base to it, read from the URDF (rotations of the chain are not applied: the
    sensors of the bundled robots sit on unrotated joints)."""
    import xml.etree.ElementTree as ET

    root = ET.parse(urdf).getroot()
    parent = {j.find("child").get("link"): j for j in root.iter("joint")}
    if link not in parent and link not in {lk.get("name") for lk in root.iter("link")}:
        raise ConfigError(str(urdf), "link", f"no link named {link!r}")
    total = np.zeros(3)
    while link in parent:
        joint = parent[link]
        origin = joint.find("origin")
        if origin is not None:
            total += np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
        link = joint.find("parent").get("link")
    return tuple(float(v) for v in total)


__all__ = [
    "ArenaSpec", "BumperField", "WallArc", "Start", "RobotSpec", "PhysicsSpec", "LidarSpec",
    "CameraSpec", "ImuSpec", "OdometrySpec", "COLORS_RGBA", "load_arena", "load_robot", "link_offset_m",
    "ConfigError",
]
