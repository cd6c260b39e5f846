"""The simulated world: a pybullet client with the arena, the robot and its sensors.

``World.reset(seed, options)`` rebuilds everything and returns the first observation and
its ground truth, ``(Observation, StepInfo)``; ``World.step(left, right)`` holds the
wheel speed commands (m/s at the tyre) for one control period, a whole number of physics
steps, and returns the next pair.  ``start_step`` / ``result`` split a step in two, as the
World protocol (:mod:`snn_rat.worlds.protocol`) asks; in this process the step runs in
``start_step``.

Time is the tick counter times the control period: no wall clock is read (except by the
GUI viewer, which paces itself for a person).  Sensors sample on their own periods: the
IMU after every ``imu.period_s`` of physics, the LiDAR and camera at the end of the ticks
on which they are due; a sensor not due keeps its last reading in the observation.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pybullet as pb
from pybullet_utils import bullet_client

from ...core import seeding
from ...core.timebase import ratio
from ...core.angles import wrap_angle
from ..observation import Observation, Pose, StepInfo
from ..protocol import InProcessWorld
from .bodies import ArenaBodies, RobotBody, build_arena, hide_cues, link_pose, load_robot_body
from ..odometry import Odometry
from .sensors import Camera, Imu, Lidar
from ..spec import ArenaSpec, RobotSpec, load_arena, load_robot

RESET_OPTIONS = ("bumpers", "start", "cue_offset_deg", "cues_off_at_s", "cues", "floor_color")


def _check_reset_options(options: dict) -> tuple[bool | None, Pose | None, float | None]:
    """``bumpers``, ``start`` and ``cues_off_at_s`` of :meth:`World.reset`'s options,
    checked before anything is torn down: an unknown option or a bad time is refused."""
    unknown = sorted(set(options) - set(RESET_OPTIONS))
    if unknown:
        raise ValueError(f"unknown reset option(s) {unknown}; known: {list(RESET_OPTIONS)}")
    bumpers, start = options.get("bumpers"), options.get("start")
    off = options.get("cues_off_at_s")  # checked before anything is torn down
    if off is not None:
        if isinstance(off, bool) or not isinstance(off, (int, float)) or not (math.isfinite(off) and off >= 0):
            raise ValueError(f"reset option cues_off_at_s must be a time >= 0 s (got {off!r})")
        off = float(off)
    return bumpers, start, off


class World(InProcessWorld):
    """The arena, the robot and its sensors in one pybullet client (DIRECT unless ``gui``)."""

    def __init__(self, arena: ArenaSpec | str | Path = "open_field",
                 robot: RobotSpec | str | Path = "rat_bot", *, urdf: str | Path | None = None,
                 overrides: tuple[str, ...] = (), gui: bool = False):
        self.arena = arena if isinstance(arena, ArenaSpec) else load_arena(arena, overrides)
        if isinstance(robot, RobotSpec):
            if urdf is None:
                raise ValueError("a RobotSpec needs its urdf path")
            self.robot_spec, self.urdf = robot, Path(urdf)
        else:
            self.robot_spec, self.urdf = load_robot(robot, overrides)
        spec = self.robot_spec
        self.gui = gui
        self.steps_per_tick = ratio(spec.physics.control_period_s, spec.physics.step_s)
        self.lidar_every = ratio(spec.lidar.period_s, spec.physics.control_period_s)
        self.camera_every = ratio(spec.camera.period_s, spec.physics.control_period_s)
        self.client = bullet_client.BulletClient(connection_mode=pb.GUI if gui else pb.DIRECT)
        self.bodies: ArenaBodies | None = None
        self.robot: RobotBody | None = None
        self.tick = 0
        self._cues_off_at: float | None = None
        self._last: tuple[Observation, StepInfo] | None = None
        self._pending: tuple[Observation, StepInfo] | None = None
        # wall time spent in each part since the World was made (for benchmarks only;
        # nothing simulated depends on it)
        self._timing = {"physics": 0.0, "lidar": 0.0, "camera": 0.0, "other": 0.0}

    # ------------------------------------------------------------------ lifecycle

    @property
    def last(self) -> tuple[Observation, StepInfo]:
        """The most recent observation and its ground truth (from ``reset`` or ``step``)."""
        if self._last is None:
            raise RuntimeError("call reset(seed) first")
        return self._last

    def reset(self, seed: int, options: dict | None = None) -> tuple[Observation, StepInfo]:
        """Rebuild the world from scratch and return the observation at t = 0 with its info.

        ``options`` (all optional): ``bumpers`` (bool) overrides the arena's
        ``bumpers_enabled``, which is how a task places or removes its props; ``start``
        (a :class:`Pose`) overrides the arena's start pose; ``cue_offset_deg`` rotates every
        coloured arc of the wall by that angle (counter-clockwise), as a cue card is turned
        between sessions; ``cues_off_at_s`` paints every coloured arc white (the wall's
        colour) from that time of the phase on, the camera frame taken then included;
        ``cues`` (a list of colour names) paints the arcs of every other colour white for
        the whole phase (``[]``: every arc); ``floor_color`` (a colour name) repaints the
        floor (a context's).
        """
        options = dict(options or {})
        bumpers, start, off = _check_reset_options(options)
        shown = self.arena.showing(options.get("cues"), float(options.get("cue_offset_deg", 0.0)),
                                   options.get("floor_color"))
        self._restart_physics()
        self._build_arena(bumpers, shown, off)
        self._place_robot(start)
        self._make_sensors(seed)
        self._settle()
        self.tick = 0
        self._last = self._observe(lidar=True, camera=True, wall=False, bumper=False)
        return self._last

    def _restart_physics(self) -> None:
        """An empty simulation with the robot's physics time step, solver and gravity
        (rendering paused in the GUI while the world is built)."""
        spec, c = self.robot_spec, self.client
        self._pending = None
        self._sent = None  # the wheel target last sent to the motors: none to a new robot
        c.resetSimulation()
        c.setPhysicsEngineParameter(fixedTimeStep=spec.physics.step_s,
                                    numSolverIterations=spec.physics.solver_iterations,
                                    deterministicOverlappingPairs=1)
        c.setGravity(0, 0, -spec.physics.gravity_m_s2)
        if self.gui:
            c.configureDebugVisualizer(pb.COV_ENABLE_RENDERING, 0)

    def _build_arena(self, bumpers: bool | None, arena: ArenaSpec, off: float | None) -> None:
        """The bodies of ``arena`` (the arena as the phase shows it: :meth:`ArenaSpec.showing`),
        its bumpers unless ``bumpers`` says otherwise, the cues hidden from ``off`` s on
        (at once if 0)."""
        with_bumpers = self.arena.bumpers_enabled if bumpers is None else bumpers
        self.bodies = build_arena(self.client, arena, with_bumpers)
        self._cues_off_at = off
        self._arena_now = arena
        if self._cues_off_at is not None and self._cues_off_at <= 0:
            self._hide_cues()

    def _place_robot(self, start: Pose | None) -> None:
        """The robot's body at ``start`` (the arena's start pose by default), its wheels,
        the ids of walls and bumpers it may touch, the wheel commands at rest."""
        spec, c = self.robot_spec, self.client
        s = self.arena.start
        start = start or Pose(s.x_m, s.y_m, math.radians(s.yaw_deg))
        self.robot = load_robot_body(c, self.urdf, spec, start.x, start.y, start.yaw)
        if self.gui:
            c.configureDebugVisualizer(pb.COV_ENABLE_RENDERING, 1)
        self._wall_ids = frozenset(self.bodies.walls)
        self._bumper_ids = frozenset(self.bodies.bumpers)
        self._wheels = (self.robot.joint(spec.left_wheel_joint), self.robot.joint(spec.right_wheel_joint))
        self._cmd = np.zeros(2)  # wheel surface speeds actually applied (after the ramp)
        self._target = np.zeros(2)

    def _make_sensors(self, seed: int) -> None:
        """The LiDAR, camera, IMU and odometry, each with its own noise stream of ``seed``."""
        spec = self.robot_spec
        reach = 2 * self.arena.radius_m + 2 * self.arena.wall_thickness_m + 0.5
        self.lidar = Lidar(spec.lidar, seeding.rng(seed, "lidar"), cast_m=reach)
        self.camera = Camera(spec.camera, seeding.rng(seed, "camera"))
        self.imu = Imu(spec.imu, seeding.rng(seed, "imu"), spec.physics.step_s, spec.physics.gravity_m_s2)
        self.odometry = Odometry(spec.odometry, spec, seeding.rng(seed, "odometry"))

    def _settle(self) -> None:
        """Settle the robot on its wheels before time starts, then start the odometry and
        the IMU from where it stands."""
        spec, c = self.robot_spec, self.client
        for _ in range(20):
            c.stepSimulation()
        true = self.true_pose()
        la, ra = self._wheel_angles()
        self.odometry.reset(true, la, ra)
        st = c.getLinkState(self.robot.body, self.robot.link(spec.imu.link), computeLinkVelocity=1)
        self.imu.reset_state(st[6], st[7])

    def close(self) -> None:
        if self.client is not None:
            try:
                self.client.disconnect()
            except pb.error:
                pass
            self.client = None

    # ------------------------------------------------------------------ stepping

    def timing(self) -> dict[str, float]:
        """Wall time spent in each part so far (benchmarks)."""
        return dict(self._timing)

    def step(self, left: float, right: float) -> tuple[Observation, StepInfo]:
        """Drive the wheels at ``left``/``right`` m/s for one control period.

        Commands are clipped to ``max_wheel_speed_m_s`` and reached through an
        acceleration ramp of ``max_wheel_accel_m_s2``, as a motor controller does.
        """
        if self._last is None:
            raise RuntimeError("call reset(seed) before step()")
        spec, c = self.robot_spec, self.client
        if not (math.isfinite(left) and math.isfinite(right)):
            raise ValueError(f"wheel speeds must be finite (got {left!r}, {right!r})")
        vmax = spec.max_wheel_speed_m_s
        self._target = np.clip([left, right], -vmax, vmax)
        dv = spec.max_wheel_accel_m_s2 * spec.physics.step_s
        wall = bumper = False
        body = self.robot.body
        # bound once: pybullet_utils builds a new partial on every attribute access
        clock = time.perf_counter
        c0 = clock()
        set_motors, step_sim = c.setJointMotorControlArray, c.stepSimulation
        contacts, imu_after = c.getContactPoints, self.imu.after_step
        joints, mode = list(self._wheels), pb.VELOCITY_CONTROL
        forces = [spec.max_wheel_torque_nm] * 2
        inv_r = 1.0 / spec.wheel_radius_m
        cl, cr = float(self._cmd[0]), float(self._cmd[1])
        tl, tr = float(self._target[0]), float(self._target[1])
        sent = self._sent
        for k in range(self.steps_per_tick):
            cl += min(dv, max(-dv, tl - cl))  # the motor controller's acceleration ramp
            cr += min(dv, max(-dv, tr - cr))
            if (cl, cr) != sent:  # a motor keeps its target: send only a new one
                set_motors(body, joints, mode, targetVelocities=[cl * inv_r, cr * inv_r], forces=forces)
                self._sent = sent = (cl, cr)
            step_sim()
            t_step = (self.tick * self.steps_per_tick + k + 1) * spec.physics.step_s
            imu_after(c, self.robot, t_step)
            for contact in contacts(bodyA=body):
                other = contact[2]
                wall = wall or other in self._wall_ids
                bumper = bumper or other in self._bumper_ids
        self._cmd = np.array([cl, cr])
        # encoders read at the control rate; heading from the gyro samples of this tick
        self.odometry.update(*self._wheel_angles(), gyro_dtheta=self.imu.pending_yaw_change())
        self.tick += 1
        if self._cues_off_at is not None and self.t >= self._cues_off_at - 1e-9:
            self._hide_cues()
        c1 = clock()
        self._last = self._observe(lidar=self.tick % self.lidar_every == 0,
                                   camera=self.tick % self.camera_every == 0,
                                   wall=wall, bumper=bumper)
        self._timing["physics"] += c1 - c0
        if self.gui:
            time.sleep(self.control_period_s)  # pace the window for a person; never in DIRECT
        return self._last

    def _hide_cues(self) -> None:
        hide_cues(self.client, self._arena_now, self.bodies)
        self._cues_off_at = None

    # ------------------------------------------------------------------ reading

    def tilt(self) -> float:
        """Angle between the robot's z axis and the vertical (rad): 0 upright, pi/2 on its side."""
        _, rot = link_pose(self.client, self.robot.body, -1)
        return math.acos(max(-1.0, min(1.0, rot[2, 2])))

    def true_pose(self) -> Pose:
        pos, rot = link_pose(self.client, self.robot.body, -1)
        return Pose(float(pos[0]), float(pos[1]), wrap_angle(math.atan2(rot[1, 0], rot[0, 0])))

    def base_position(self) -> np.ndarray:
        """3-D position of the robot's base frame (on the wheel axle)."""
        return link_pose(self.client, self.robot.body, -1)[0]

    def _wheel_angles(self) -> tuple[float, float]:
        states = self.client.getJointStates(self.robot.body, list(self._wheels))
        return states[0][0], states[1][0]

    def _observe(self, lidar: bool, camera: bool, wall: bool, bumper: bool) -> tuple[Observation, StepInfo]:
        t = self.t
        last = self._last[0] if self._last is not None else None
        c0 = time.perf_counter()
        scan = self.lidar.scan(self.client, self.robot, t) if lidar else last.lidar
        c1 = time.perf_counter()
        frame = self.camera.capture(self.client, self.robot, t) if camera else last.camera
        c2 = time.perf_counter()
        self._timing["lidar"] += c1 - c0
        self._timing["camera"] += c2 - c1
        obs = Observation(tick=self.tick, t=t, lidar=scan, camera=frame,
                          imu=self.imu.take(self.robot_spec.physics.gravity_m_s2),
                          odom_pose=self.odometry.pose,
                          wheel_speeds=(float(self._cmd[0]), float(self._cmd[1])))
        info = StepInfo(true_pose=self.true_pose(), wall_contact=wall, bumper_contact=bumper,
                        tilt_rad=self.tilt())
        self._timing["other"] += time.perf_counter() - c2
        return obs, info
