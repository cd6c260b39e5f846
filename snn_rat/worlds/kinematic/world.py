"""The kinematic world: the World protocol over a unicycle in a round arena, no physics.

Per physics step ``dt`` (``robot.physics.step_s``) each wheel's speed moves towards its
command by at most ``max_wheel_accel_m_s2 dt`` (the motor controller's ramp), and the
base moves as a unicycle,

    v = (v_l + v_r) / 2,   omega = (v_r - v_l) / b,
    x += v cos(psi) dt,    y += v sin(psi) dt,    psi += omega dt,

``b`` the wheel separation.  The wall stops the base at ``radius_m - BODY_RADIUS_M`` from
the centre (a wall contact).  A road bar is a trapezoid in height along the direction of
travel (``BumperField``: ``height_m``, ``width_m`` at the floor, ``top_width_m`` on top);
the base rides at the mean height ``z`` of the bars under its two wheels, and the IMU
reads the specific force ``(dv/dt, v omega, g + d^2z/dt^2)`` in the robot frame (second
differences over the steps) with Gaussian noise, so crossing the bars at cruise speed
gives vibrations of tens of m/s^2 and flat driving well under the paper's threshold.

The LiDAR casts each ray from its link's position against the wall's inner circle,
``|p + t d| = radius_m``; the camera casts one ray per pixel column the same way and
paints the rows between the floor and the wall's top by the wall's colour at the hit
bearing (the arcs of the arena, turned by ``cue_offset_deg``; a banded arc paints only the
rows of its half of the wall's height), the floor below and a grey background above, with
pixel noise.  Odometry integrates the wheels with the robot's
calibration errors and slip, the heading from the gyro (or the wheels), as the pybullet
engine's does.  Not modelled: inertia, friction and tipping, the bars as obstacles to
the LiDAR, shadows and lighting.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from ...core import seeding
from ...core.timebase import ratio
from ..protocol import InProcessWorld
from ...core.angles import wrap_angle
from ..observation import CameraFrame, ImuReading, LidarScan, Observation, Pose, StepInfo, vibration
from ..spec import COLORS_RGBA, ArenaSpec, RobotSpec, link_offset_m

RESET_OPTIONS = ("bumpers", "start", "cue_offset_deg", "cues_off_at_s", "cues", "floor_color")
BODY_RADIUS_M = 0.15   # the base's footprint, for the wall
BACKGROUND_RGB = (200, 200, 200)


def make_world(arena: ArenaSpec, robot: RobotSpec, urdf: Path, *, parallel: bool = False, gui: bool = False):
    """The registry's factory: a :class:`KinematicWorld` (``parallel`` is ignored: the
    world is cheaper than a process switch; there is no window to show, so ``gui`` is
    refused)."""
    if gui:
        raise ValueError("the kinematic world has no window (gui = true needs world = \"pybullet\")")
    return KinematicWorld(arena, robot, urdf)


def _ray_circle(px: float, py: float, dx: np.ndarray, dy: np.ndarray, radius: float) -> np.ndarray:
    """Distance along unit rays ``(dx, dy)`` from ``(px, py)`` (inside the circle) to the circle."""
    b = px * dx + py * dy
    c = px * px + py * py - radius * radius
    return -b + np.sqrt(np.maximum(b * b - c, 0.0))


class KinematicWorld(InProcessWorld):
    """See the module.  Same seed, same options, same commands: the same observations."""

    def __init__(self, arena: ArenaSpec, robot: RobotSpec, urdf: str | Path):
        self.arena, self.robot_spec, self.urdf = arena, robot, Path(urdf)
        s = robot
        self.steps_per_tick = ratio(s.physics.control_period_s, s.physics.step_s)
        self.lidar_every = ratio(s.lidar.period_s, s.physics.control_period_s)
        self.camera_every = ratio(s.camera.period_s, s.physics.control_period_s)
        self.imu_every = ratio(s.imu.period_s, s.physics.step_s)
        self.o_lidar = link_offset_m(self.urdf, s.lidar.link)
        self.o_cam = link_offset_m(self.urdf, s.camera.link)
        self.angles = s.lidar.angles()
        w, h = s.camera.width_px, s.camera.height_px
        self.focal = (w / 2) / math.tan(math.radians(s.camera.hfov_deg) / 2)
        self.col_angles = np.arctan((w / 2 - (np.arange(w) + 0.5)) / self.focal)
        self.row_tan = (h / 2 - (np.arange(h) + 0.5)) / self.focal
        self._last: tuple[Observation, StepInfo] | None = None
        self._pending = None
        self._timing = {"physics": 0.0, "lidar": 0.0, "camera": 0.0, "other": 0.0}

    def reset(self, seed: int, options: dict | None = None) -> tuple[Observation, StepInfo]:
        """Options as the pybullet engine's: ``bumpers`` (bool), ``start`` (a :class:`Pose`),
        ``cue_offset_deg`` (the arcs turned counter-clockwise), ``cues_off_at_s`` (the arcs
        painted in the wall's colour from that time on), ``cues`` (colour names: the arcs
        of other colours in the wall's colour for the whole phase), ``floor_color`` (the
        floor repainted)."""
        options = dict(options or {})
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset options {unknown}; known: {', '.join(RESET_OPTIONS)}")
        off = options.get("cues_off_at_s")
        if off is not None and not (isinstance(off, (int, float)) and off >= 0):
            raise ValueError(f"reset option cues_off_at_s must be a time >= 0 s (got {off!r})")
        a = self.arena
        self.shown = a.showing(options.get("cues"), floor_color=options.get("floor_color"))
        self.bumpers = a.bumpers_enabled if options.get("bumpers") is None else bool(options["bumpers"])
        start = options.get("start") or Pose(a.start.x_m, a.start.y_m, math.radians(a.start.yaw_deg))
        self.x, self.y, self.yaw = float(start.x), float(start.y), float(start.yaw)
        self.cue_offset_deg = float(options.get("cue_offset_deg", 0.0))
        self.cues_off_at = off
        self.rng = {k: seeding.rng(seed, k) for k in ("lidar", "camera", "imu", "odometry")}
        self.wheels = np.zeros(2)          # the speeds the motors run at (m/s)
        self.target = np.zeros(2)
        self.v_prev = 0.0
        self.z_hist = [self._height()] * 3
        self.odom = [self.x, self.y, self.yaw]
        self.tick = 0
        self._imu: list[tuple[float, np.ndarray, np.ndarray]] = []
        self._last = self._observe(lidar=True, camera=True, wall=False, bumper=False)
        return self._last

    def timing(self) -> dict[str, float]:
        return dict(self._timing)

    def close(self) -> None:
        self._last = None

    # ------------------------------------------------------------------ motion

    def step(self, left: float, right: float) -> tuple[Observation, StepInfo]:
        if self._last is None:
            raise RuntimeError("call reset(seed) before step()")
        if not (math.isfinite(left) and math.isfinite(right)):
            raise ValueError(f"wheel speeds must be finite (got {left!r}, {right!r})")
        s = self.robot_spec
        c0 = time.perf_counter()
        vmax, dt = s.max_wheel_speed_m_s, s.physics.step_s
        self.target = np.clip([left, right], -vmax, vmax)
        dv = s.max_wheel_accel_m_s2 * dt
        wall = bumper = False
        dist = np.zeros(2)
        for k in range(self.steps_per_tick):
            self.wheels = self.wheels + np.clip(self.target - self.wheels, -dv, dv)
            vl, vr = float(self.wheels[0]), float(self.wheels[1])
            v, omega = (vl + vr) / 2, (vr - vl) / s.wheel_separation_m
            self.x += v * math.cos(self.yaw) * dt
            self.y += v * math.sin(self.yaw) * dt
            self.yaw = wrap_angle(self.yaw + omega * dt)
            wall = self._stop_at_wall() or wall
            dist += self.wheels * dt
            z = self._height()
            bumper = bumper or z > 0.0
            self.z_hist = [self.z_hist[1], self.z_hist[2], z]
            az = (z - 2 * self.z_hist[1] + self.z_hist[0]) / (dt * dt)
            if (k + 1) % self.imu_every == 0:
                self._sample_imu((self.tick * self.steps_per_tick + k + 1) * dt, v, omega, az, dt)
            self.v_prev = v
        self._odometry(dist)
        self.tick += 1
        c1 = time.perf_counter()
        self._last = self._observe(lidar=self.tick % self.lidar_every == 0,
                                   camera=self.tick % self.camera_every == 0, wall=wall, bumper=bumper)
        self._timing["physics"] += c1 - c0
        return self._last

    def _stop_at_wall(self) -> bool:
        r, lim = math.hypot(self.x, self.y), self.arena.radius_m - BODY_RADIUS_M
        if r <= lim:
            return False
        self.x, self.y = self.x * lim / r, self.y * lim / r
        return True

    def _height(self) -> float:
        """Mean height (m) of the bars under the two wheels, 0 off the bars."""
        if not self.bumpers:
            return 0.0
        half_b = self.robot_spec.wheel_separation_m / 2
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        wheels = ((self.x - s * half_b, self.y + c * half_b), (self.x + s * half_b, self.y - c * half_b))
        return sum(self._bar_height(px, py) for px, py in wheels) / 2

    def _bar_height(self, px: float, py: float) -> float:
        h = 0.0
        for bf in self.arena.bumpers:
            ramp = (bf.width_m - bf.top_width_m) / 2
            for bx, by, yaw in bf.bars():
                c, s = math.cos(yaw), math.sin(yaw)
                u, w = c * (px - bx) + s * (py - by), -s * (px - bx) + c * (py - by)
                if abs(w) > bf.length_m / 2 or abs(u) > bf.width_m / 2:
                    continue
                top = bf.top_width_m / 2
                h = max(h, bf.height_m if abs(u) <= top else bf.height_m * (bf.width_m / 2 - abs(u)) / ramp)
        return h

    def _sample_imu(self, t: float, v: float, omega: float, az: float, dt: float) -> None:
        s, g = self.robot_spec, self.robot_spec.physics.gravity_m_s2
        rng = self.rng["imu"]
        accel = np.array([(v - self.v_prev) / dt, v * omega, g + az]) + rng.normal(0, s.imu.accel_noise_std_m_s2, 3)
        gyro = np.array([0.0, 0.0, omega]) + rng.normal(0, s.imu.gyro_noise_std_rad_s, 3)
        self._imu.append((t, accel, gyro))

    def _odometry(self, dist: np.ndarray) -> None:
        o, s = self.robot_spec.odometry, self.robot_spec
        rng = self.rng["odometry"]
        slip = 1.0 + rng.normal(0.0, o.slip_std, 2)
        dl, dr = dist * np.array([1 + o.radius_error_left, 1 + o.radius_error_right]) * slip
        d = (dl + dr) / 2
        if o.heading == "gyro":
            dpsi = sum(float(gz[2]) for _, _, gz in self._imu) * s.imu.period_s
        else:
            dpsi = (dr - dl) / s.wheel_separation_m
        x, y, psi = self.odom
        self.odom = [x + d * math.cos(psi + dpsi / 2), y + d * math.sin(psi + dpsi / 2), wrap_angle(psi + dpsi)]

    # ------------------------------------------------------------------ sensing

    def _sensor_xy(self, offset) -> tuple[float, float]:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return self.x + c * offset[0] - s * offset[1], self.y + s * offset[0] + c * offset[1]

    def _scan(self, t: float) -> LidarScan:
        sp = self.robot_spec.lidar
        px, py = self._sensor_xy(self.o_lidar)
        a = self.yaw + self.angles
        r = _ray_circle(px, py, np.cos(a), np.sin(a), self.arena.radius_m)
        r = r + self.rng["lidar"].normal(0.0, sp.noise_std_m, r.shape)
        r = np.where((r >= sp.range_min_m) & (r <= sp.range_max_m), r, np.inf)
        return LidarScan(t=t, angles=self.angles.copy(), ranges=r)

    def _wall_rgb(self, bearing_deg: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The wall's colour at each bearing: of its lower and of its upper half (0-1)."""
        a = self.shown
        lower = np.tile(np.array(COLORS_RGBA[a.wall_color][:3]), (len(bearing_deg), 1))
        upper = lower.copy()
        if self.cues_off_at is not None and t >= self.cues_off_at - 1e-9:
            return lower, upper
        for arc in a.arcs:  # later arcs paint over earlier ones
            d = (bearing_deg - arc.center_deg - self.cue_offset_deg + 180.0) % 360.0 - 180.0
            on = np.abs(d) <= arc.width_deg / 2
            if arc.band != "upper":
                lower[on] = COLORS_RGBA[arc.color][:3]
            if arc.band != "lower":
                upper[on] = COLORS_RGBA[arc.color][:3]
        return lower, upper

    def _frame(self, t: float) -> CameraFrame:
        sp, a = self.robot_spec.camera, self.arena
        px, py = self._sensor_xy(self.o_cam)
        zc = self.robot_spec.wheel_radius_m + self.o_cam[2]
        bearing = self.yaw + self.col_angles
        d = _ray_circle(px, py, np.cos(bearing), np.sin(bearing), a.radius_m)
        hit = np.degrees(np.arctan2(py + d * np.sin(bearing), px + d * np.cos(bearing))) % 360.0
        lower, upper = self._wall_rgb(hit, t)
        floor = np.array(COLORS_RGBA[self.shown.floor_color][:3]) * 255.0
        height = self.row_tan[:, None] * d[None, :] + zc        # the height each pixel's ray meets the wall at
        wall = np.where((height > a.wall_height_m / 2)[..., None], upper[None, :, :] * 255.0, lower[None, :, :] * 255.0)
        img = np.where((height < 0)[..., None], floor, np.where((height > a.wall_height_m)[..., None],
                                                                np.array(BACKGROUND_RGB, float), wall))
        img = img + self.rng["camera"].normal(0.0, sp.noise_std, img.shape)
        return CameraFrame(t=t, image=np.clip(np.rint(img), 0, 255).astype(np.uint8), hfov_deg=sp.hfov_deg)

    def _take_imu(self) -> ImuReading:
        samples, self._imu = self._imu, []
        if not samples:
            g = self.robot_spec.physics.gravity_m_s2
            return ImuReading(t=np.zeros(0), accel=np.zeros((0, 3)), gyro=np.zeros((0, 3)),
                              vibration=vibration(np.zeros((0, 3)), g))
        t = np.array([s[0] for s in samples])
        accel = np.array([s[1] for s in samples])
        return ImuReading(t=t, accel=accel, gyro=np.array([s[2] for s in samples]),
                          vibration=vibration(accel, self.robot_spec.physics.gravity_m_s2))

    def _observe(self, lidar: bool, camera: bool, wall: bool, bumper: bool) -> tuple[Observation, StepInfo]:
        t = self.t
        last = self._last[0] if self._last is not None else None
        c0 = time.perf_counter()
        scan = self._scan(t) if lidar else last.lidar
        c1 = time.perf_counter()
        frame = self._frame(t) if camera else last.camera
        self._timing["lidar"] += c1 - c0
        self._timing["camera"] += time.perf_counter() - c1
        obs = Observation(tick=self.tick, t=t, lidar=scan, camera=frame, imu=self._take_imu(),
                          odom_pose=Pose(*(float(v) for v in self.odom)), wheel_speeds=(float(self.wheels[0]), float(self.wheels[1])))
        info = StepInfo(true_pose=Pose(self.x, self.y, self.yaw), wall_contact=wall, bumper_contact=bumper,
                        tilt_rad=0.0)
        return obs, info
