"""The MuJoCo world: the arena and the robot of the same files as the pybullet engine's,
as one MJCF model (:mod:`.mjcf`), stepped in the caller's process.

``reset(seed, options)`` makes a fresh ``MjData`` on the model with or without the bars
(each compiled once per world), paints the wall, places the robot, settles it for 20
physics steps and returns ``(Observation, StepInfo)`` at t = 0; ``step(left, right)``
holds the wheel commands (m/s at the tyre, clipped to ``max_wheel_speed_m_s`` and ramped
at ``max_wheel_accel_m_s2`` per physics step) for one control period.  Each physics step
is one ``mj_step`` (integrator ``implicitfast``), after which the IMU integrates and the
contacts of the robot with the wall and the bars are read; the encoders are read once per
tick, the LiDAR and the camera at the end of the ticks on which they are due.  Time is
the tick counter times the control period; no wall clock is read, except by the viewer
(``gui``), which paces itself for a person.  MuJoCo is deterministic for the same model,
the same data and the same calls, so the same seed, options and commands give the same
observations, bit for bit.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import mujoco
import numpy as np

from ...core import seeding
from ...core.angles import wrap_angle
from ...core.timebase import ratio
from ..observation import Observation, Pose, StepInfo
from ..odometry import Odometry
from ..protocol import InProcessWorld
from ..spec import COLORS_RGBA, ArenaSpec, RobotSpec, link_offset_m
from .mjcf import build_mjcf
from .sensors import Imu, Lidar, RayCamera, lamp_normals, rotation

RESET_OPTIONS = ("bumpers", "start", "cue_offset_deg", "cues_off_at_s", "cues", "floor_color")
SETTLE_STEPS = 20


def check_reset_options(options: dict) -> float | None:
    """Refuse an unknown option or a bad ``cues_off_at_s``; return the latter (s)."""
    unknown = sorted(set(options) - set(RESET_OPTIONS))
    if unknown:
        raise ValueError(f"unknown reset option(s) {unknown}; known: {list(RESET_OPTIONS)}")
    off = options.get("cues_off_at_s")
    if off is None:
        return None
    if isinstance(off, bool) or not isinstance(off, (int, float)) or not (math.isfinite(off) and off >= 0):
        raise ValueError(f"reset option cues_off_at_s must be a time >= 0 s (got {off!r})")
    return float(off)


@dataclass
class ArenaGeoms:
    """Geom ids of the arena in the current model, by role."""

    walls: list[int]
    bumpers: list[int] = field(default_factory=list)
    lower: list[int] = field(default_factory=list)   # per wall segment, its box (its lower half's, if banded)
    upper: list[int] = field(default_factory=list)   # per wall segment, its upper half's box (banded arenas only)
    floor: int = -1


class MujocoWorld(InProcessWorld):
    """See the module.  ``gui`` opens MuJoCo's passive viewer (a display is needed)."""

    def __init__(self, arena: ArenaSpec, robot: RobotSpec, urdf: str | Path, gui: bool = False):
        self.arena, self.robot_spec, self.urdf = arena, robot, Path(urdf)
        s = robot
        self.steps_per_tick = ratio(s.physics.control_period_s, s.physics.step_s)
        self.lidar_every = ratio(s.lidar.period_s, s.physics.control_period_s)
        self.camera_every = ratio(s.camera.period_s, s.physics.control_period_s)
        self.offsets = {k: np.array(link_offset_m(self.urdf, getattr(s, k).link)) for k in ("lidar", "camera", "imu")}
        self.gui = gui
        if gui and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise ValueError("gui = true: MuJoCo's viewer needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set)")
        self._models: dict[bool, mujoco.MjModel] = {}
        self._viewer = None
        self.model = self.data = None
        self.bodies: ArenaGeoms | None = None
        self.tick = 0
        self._last: tuple[Observation, StepInfo] | None = None
        self._pending = None
        self._timing = {"physics": 0.0, "lidar": 0.0, "camera": 0.0, "other": 0.0}

    # ------------------------------------------------------------------ lifecycle

    def _model(self, bumpers: bool) -> mujoco.MjModel:
        if bumpers not in self._models:
            xml = build_mjcf(self.arena, self.robot_spec, self.urdf, bumpers, self.arena.segment_colors())
            self._models[bumpers] = mujoco.MjModel.from_xml_string(xml)
        return self._models[bumpers]

    def reset(self, seed: int, options: dict | None = None) -> tuple[Observation, StepInfo]:
        """Options as the pybullet engine's: ``bumpers`` (bool; the arena's
        ``bumpers_enabled`` by default), ``start`` (a :class:`Pose`; the arena's start by
        default), ``cue_offset_deg`` (every coloured arc turned counter-clockwise by that
        angle), ``cues_off_at_s`` (the arcs painted in the wall's colour from that time of
        the phase on, the camera frame taken then included), ``cues`` (colour names: the
        arcs of other colours painted in the wall's colour for the whole phase),
        ``floor_color`` (the floor repainted, a context's)."""
        options = dict(options or {})
        off = check_reset_options(options)
        a, s = self.arena, self.robot_spec
        bumpers = a.bumpers_enabled if options.get("bumpers") is None else bool(options["bumpers"])
        m = self.model = self._model(bumpers)
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, i) or "" for i in range(m.ngeom)]
        self.bodies = ArenaGeoms(walls=[i for i, n in enumerate(names) if n.startswith("wall")],
                                 bumpers=[i for i, n in enumerate(names) if n.startswith("bar")],
                                 lower=[i for i, n in enumerate(names) if n.startswith("wall") and "_" not in n],
                                 upper=[i for i, n in enumerate(names) if n.endswith("_upper")],
                                 floor=names.index("floor"))
        # contacts are classified by geom id range; the bars' sensor boxes ("look...")
        # lie between their meshes but never collide (contype 0)
        self._wall_range = (min(self.bodies.walls), max(self.bodies.walls))
        self._bar_range = (min(self.bodies.bumpers), max(self.bodies.bumpers)) if self.bodies.bumpers else (-1, -2)
        self._shown = a.showing(options.get("cues"), float(options.get("cue_offset_deg", 0.0)),
                                options.get("floor_color"))
        self._paint(hidden=off is not None and off <= 0)
        self._cues_off_at = off if off is not None and off > 0 else None
        start = options.get("start") or Pose(a.start.x_m, a.start.y_m, math.radians(a.start.yaw_deg))
        self._start(start)
        self.lidar = Lidar(s.lidar, seeding.rng(seed, "lidar"), self.offsets["lidar"],
                           2 * a.radius_m + 2 * a.wall_thickness_m + 0.5)
        self.camera = RayCamera(s.camera, seeding.rng(seed, "camera"), self.offsets["camera"],
                                lamp_normals(self.data, self.bodies.walls))
        self.imu = Imu(s.imu, seeding.rng(seed, "imu"), s.physics.step_s, s.physics.gravity_m_s2, self.offsets["imu"],
                       self.steps_per_tick)
        self.odometry = Odometry(s.odometry, s, seeding.rng(seed, "odometry"))
        for _ in range(SETTLE_STEPS):
            mujoco.mj_step(m, self.data)
        self.odometry.reset(self.true_pose(), *self._wheel_angles())
        self.imu.reset_state(self.data)
        self.tick = 0
        self._last = None
        self._last = self._observe(lidar=True, camera=True, wall=False, bumper=False)
        self._open_viewer()
        return self._last

    def _paint(self, hidden: bool) -> None:
        """Colour the floor and each wall geom as the phase shows the arena (``_shown``:
        :meth:`ArenaSpec.showing`), every arc in the wall's colour if ``hidden``."""
        shown = replace(self._shown, arcs=()) if hidden else self._shown
        bands = shown.segment_bands()
        rgba = self.model.geom_rgba
        for k, gid in enumerate(self.bodies.lower):
            rgba[gid] = COLORS_RGBA[bands[k][0]]
        for k, gid in enumerate(self.bodies.upper):
            rgba[gid] = COLORS_RGBA[bands[k][1]]
        rgba[self.bodies.floor] = COLORS_RGBA[shown.floor_color]

    def _start(self, start: Pose) -> None:
        """A fresh ``MjData`` with the robot's base frame on its wheels at ``start``."""
        s = self.robot_spec
        d = self.data = mujoco.MjData(self.model)
        d.qpos[0:3] = (float(start.x), float(start.y), s.wheel_radius_m)
        d.qpos[3:7] = (math.cos(start.yaw / 2), 0.0, 0.0, math.sin(start.yaw / 2))
        mujoco.mj_forward(self.model, d)
        self._wheel_q = [self.model.joint(getattr(s, k)).qposadr[0] for k in ("left_wheel_joint", "right_wheel_joint")]
        self._cmd = (0.0, 0.0)   # the wheel surface speeds applied, after the ramp (m/s)

    def _open_viewer(self) -> None:
        if not self.gui:
            return
        import mujoco.viewer

        if self._viewer is not None:
            self._viewer.close()
        self._viewer = mujoco.viewer.launch_passive(self.model, self.data)

    def close(self) -> None:
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        self.model = self.data = None

    def timing(self) -> dict[str, float]:
        """Wall time spent in each part so far (benchmarks; nothing simulated reads it)."""
        return dict(self._timing)

    # ------------------------------------------------------------------ stepping

    def step(self, left: float, right: float) -> tuple[Observation, StepInfo]:
        """Drive the wheels at ``left`` / ``right`` m/s for one control period."""
        if self._last is None or self.data is None:
            raise RuntimeError("call reset(seed) before step()")
        if not (math.isfinite(left) and math.isfinite(right)):
            raise ValueError(f"wheel speeds must be finite (got {left!r}, {right!r})")
        s, m, d = self.robot_spec, self.model, self.data
        vmax = s.max_wheel_speed_m_s
        tl, tr = min(vmax, max(-vmax, float(left))), min(vmax, max(-vmax, float(right)))
        dv, inv_r, dt = s.max_wheel_accel_m_s2 * s.physics.step_s, 1.0 / s.wheel_radius_m, s.physics.step_s
        cl, cr = self._cmd
        (w0, w1), (b0, b1) = self._wall_range, self._bar_range
        wall = bumper = False
        c0 = time.perf_counter()
        step, record, ctrl = mujoco.mj_step, self.imu.record, d.ctrl
        for k in range(self.steps_per_tick):
            cl += min(dv, max(-dv, tl - cl))  # the motor controller's acceleration ramp
            cr += min(dv, max(-dv, tr - cr))
            ctrl[0], ctrl[1] = cl * inv_r, cr * inv_r
            step(m, d)
            record(k, d)
            if d.ncon:
                for g in d.contact.geom[: d.ncon].ravel().tolist():
                    wall = wall or w0 <= g <= w1
                    bumper = bumper or b0 <= g <= b1
        self._cmd = (cl, cr)
        self.imu.finish((self.tick + 1) * self.steps_per_tick * dt)
        self.odometry.update(*self._wheel_angles(), gyro_dtheta=self.imu.pending_yaw_change())
        self.tick += 1
        if self._cues_off_at is not None and self.t >= self._cues_off_at - 1e-9:
            self._paint(hidden=True)
            self._cues_off_at = None
        self._timing["physics"] += time.perf_counter() - c0
        self._last = self._observe(lidar=self.tick % self.lidar_every == 0,
                                   camera=self.tick % self.camera_every == 0, wall=wall, bumper=bumper)
        if self._viewer is not None:
            self._viewer.sync()
            time.sleep(self.control_period_s)  # pace the window for a person; never without gui
        return self._last

    # ------------------------------------------------------------------ reading

    def true_pose(self) -> Pose:
        """The base frame's pose (ground truth), yaw from the rotation's first column."""
        m = rotation(self.data.qpos[3:7].tolist())
        return Pose(float(self.data.qpos[0]), float(self.data.qpos[1]), wrap_angle(math.atan2(m[3], m[0])))

    def tilt(self) -> float:
        """Angle between the robot's z axis and the vertical (rad)."""
        return math.acos(max(-1.0, min(1.0, rotation(self.data.qpos[3:7].tolist())[8])))

    def _wheel_angles(self) -> tuple[float, float]:
        return float(self.data.qpos[self._wheel_q[0]]), float(self.data.qpos[self._wheel_q[1]])

    def _observe(self, lidar: bool, camera: bool, wall: bool, bumper: bool) -> tuple[Observation, StepInfo]:
        t, m, d = self.t, self.model, self.data
        last = self._last[0] if self._last is not None else None
        c0 = time.perf_counter()
        scan = self.lidar.scan(m, d, t) if lidar else last.lidar
        c1 = time.perf_counter()
        frame = self.camera.capture(m, d, t) if camera else last.camera
        c2 = time.perf_counter()
        obs = Observation(tick=self.tick, t=t, lidar=scan, camera=frame, imu=self.imu.take(),
                          odom_pose=self.odometry.pose, wheel_speeds=(float(self._cmd[0]), float(self._cmd[1])))
        info = StepInfo(true_pose=self.true_pose(), wall_contact=wall, bumper_contact=bumper, tilt_rad=self.tilt())
        self._timing["lidar"] += c1 - c0
        self._timing["camera"] += c2 - c1
        self._timing["other"] += time.perf_counter() - c2
        return obs, info

