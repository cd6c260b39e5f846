"""The simulated world: a pybullet client with the arena, the robot and its sensors.

``World.reset(seed)`` rebuilds everything and returns the first observation;
``World.step(left, right)`` holds the wheel speed commands (m/s at the tyre) for one
control period, a whole number of physics steps, and returns the next observation.

Time is the tick counter times the control period: no wall clock is read (except by the
GUI viewer, which paces itself for a person).  Sensors sample on their own periods: the
IMU after every ``imu.period_s`` of physics, the LiDAR and camera at the end of the ticks
on which they are due; a sensor not due keeps its last reading in the observation.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as pb
from pybullet_utils import bullet_client

from .. import seeding
from .bodies import ArenaBodies, RobotBody, build_arena, link_pose, load_robot_body
from .sensors import (Camera, CameraFrame, Imu, ImuReading, Lidar, LidarScan, Odometry, Pose,
                      wrap_angle)
from .spec import ArenaSpec, RobotSpec, load_arena, load_robot, ratio


@dataclass
class Observation:
    """Everything the robot senses at the end of a tick, plus the ground truth beside it.

    ``imu`` holds the samples of the tick just ended; ``lidar`` and ``camera`` the latest
    scan and frame (their ``t`` says when they were taken).  ``wall_contact`` and
    ``bumper_contact`` are true when any robot link touched a wall segment or a bumper bar
    during the tick.
    """

    tick: int
    t: float
    lidar: LidarScan
    camera: CameraFrame
    imu: ImuReading
    true_pose: Pose
    odom_pose: Pose
    wall_contact: bool
    bumper_contact: bool
    wheel_speeds: tuple[float, float]
    tilt_rad: float


class World:
    """The arena, the robot and its sensors in one pybullet client (DIRECT unless ``gui``)."""

    def __init__(self, arena: ArenaSpec | str | Path = "open_field",
                 robot: RobotSpec | str | Path = "rat_bot", *, urdf: str | Path | None = None,
                 overrides: tuple[str, ...] = (), gui: bool = False,
                 colors: tuple[str, ...] | None = None):
        self.arena = arena if isinstance(arena, ArenaSpec) else load_arena(arena, overrides)
        if isinstance(robot, RobotSpec):
            if urdf is None:
                raise ValueError("a RobotSpec needs its urdf path")
            self.robot_spec, self.urdf = robot, Path(urdf)
        else:
            self.robot_spec, self.urdf = load_robot(robot, overrides)
        spec = self.robot_spec
        self.gui = gui
        self.colors = colors or tuple(dict.fromkeys(a.color for a in self.arena.arcs))
        self.steps_per_tick = ratio(spec.physics.control_period_s, spec.physics.step_s)
        self.lidar_every = ratio(spec.lidar.period_s, spec.physics.control_period_s)
        self.camera_every = ratio(spec.camera.period_s, spec.physics.control_period_s)
        self.client = bullet_client.BulletClient(connection_mode=pb.GUI if gui else pb.DIRECT)
        self.bodies: ArenaBodies | None = None
        self.robot: RobotBody | None = None
        self.tick = 0
        self._last: Observation | None = None
        # wall time spent in each part since the World was made (for benchmarks only;
        # nothing simulated depends on it)
        self.timing = {"physics": 0.0, "lidar": 0.0, "camera": 0.0, "other": 0.0}

    # ------------------------------------------------------------------ lifecycle

    @property
    def control_period_s(self) -> float:
        return self.robot_spec.physics.control_period_s

    @property
    def last(self) -> Observation:
        """The most recent observation (from ``reset`` or ``step``)."""
        if self._last is None:
            raise RuntimeError("call reset(seed) first")
        return self._last

    @property
    def t(self) -> float:
        return self.tick * self.control_period_s

    def reset(self, seed: int, *, bumpers: bool | None = None, start: Pose | None = None) -> Observation:
        """Rebuild the world from scratch and return the observation at t = 0.

        ``bumpers`` overrides the arena's ``bumpers_enabled`` (an experiment phase removes
        them this way); ``start`` overrides the arena's start pose.
        """
        spec, c = self.robot_spec, self.client
        c.resetSimulation()
        c.setPhysicsEngineParameter(fixedTimeStep=spec.physics.step_s,
                                    numSolverIterations=spec.physics.solver_iterations,
                                    deterministicOverlappingPairs=1)
        c.setGravity(0, 0, -spec.physics.gravity_m_s2)
        if self.gui:
            c.configureDebugVisualizer(pb.COV_ENABLE_RENDERING, 0)
        with_bumpers = self.arena.bumpers_enabled if bumpers is None else bumpers
        self.bodies = build_arena(c, self.arena, with_bumpers)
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

        reach = 2 * self.arena.radius_m + 2 * self.arena.wall_thickness_m + 0.5
        self.lidar = Lidar(spec.lidar, seeding.rng(seed, "lidar"), cast_m=reach)
        self.camera = Camera(spec.camera, seeding.rng(seed, "camera"), self.colors)
        self.imu = Imu(spec.imu, seeding.rng(seed, "imu"), spec.physics.step_s, spec.physics.gravity_m_s2)
        self.odometry = Odometry(spec.odometry, spec, seeding.rng(seed, "odometry"))
        # settle the robot on its wheels before time starts
        for _ in range(20):
            c.stepSimulation()
        true = self.true_pose()
        la, ra = self._wheel_angles()
        self.odometry.reset(true, la, ra)
        st = c.getLinkState(self.robot.body, self.robot.link(spec.imu.link), computeLinkVelocity=1)
        self.imu.reset_state(st[6], st[7])
        self.tick = 0
        self._last = self._observe(lidar=True, camera=True, wall=False, bumper=False)
        return self._last

    def close(self) -> None:
        if self.client is not None:
            try:
                self.client.disconnect()
            except pb.error:
                pass
            self.client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------------ stepping

    def step(self, left: float, right: float) -> Observation:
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
        for k in range(self.steps_per_tick):
            cl += min(dv, max(-dv, tl - cl))  # the motor controller's acceleration ramp
            cr += min(dv, max(-dv, tr - cr))
            set_motors(body, joints, mode, targetVelocities=[cl * inv_r, cr * inv_r], forces=forces)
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
        c1 = clock()
        self._last = self._observe(lidar=self.tick % self.lidar_every == 0,
                                   camera=self.tick % self.camera_every == 0,
                                   wall=wall, bumper=bumper)
        self.timing["physics"] += c1 - c0
        if self.gui:
            time.sleep(self.control_period_s)  # pace the window for a person; never in DIRECT
        return self._last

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

    def _observe(self, lidar: bool, camera: bool, wall: bool, bumper: bool) -> Observation:
        t = self.t
        c0 = time.perf_counter()
        scan = self.lidar.scan(self.client, self.robot, t) if lidar else self._last.lidar
        c1 = time.perf_counter()
        frame = self.camera.capture(self.client, self.robot, t) if camera else self._last.camera
        c2 = time.perf_counter()
        self.timing["lidar"] += c1 - c0
        self.timing["camera"] += c2 - c1
        obs = Observation(tick=self.tick, t=t, lidar=scan, camera=frame,
                           imu=self.imu.take(self.robot_spec.physics.gravity_m_s2),
                           true_pose=self.true_pose(), odom_pose=self.odometry.pose,
                           wall_contact=wall, bumper_contact=bumper,
                           wheel_speeds=(float(self._cmd[0]), float(self._cmd[1])),
                           tilt_rad=self.tilt())
        self.timing["other"] += time.perf_counter() - c2
        return obs
