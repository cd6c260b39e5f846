"""A scripted drive through the arena that exercises every sensor.

The script, in robot time: drive straight from the start towards the red arc (across the
bumpers) until the LiDAR sees the wall ``stop_m`` ahead; turn in place until the wall is
on the right; follow the wall counter-clockwise for ``follow_s`` seconds at ``follow_m``
from it (a proportional controller on the right-hand LiDAR range with the circle's
curvature as feed-forward); then turn back towards the centre and drive there.

:func:`run_world_demo` returns plain numpy arrays (no pybullet objects), ready for
:mod:`snn_rat.results.store` and :mod:`snn_rat.plots.world`.  The task
(``kind = "world_demo"``, ``experiments/world_demo.toml``) runs it into a run folder;
``snn-rat world`` is its shortcut.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..core.config import to_dict
from ..worlds import DEFAULT_WORLD, WORLDS
from ..core.angles import wrap_angle
from ..worlds.observation import Observation, StepInfo
from .base import Task, load_world_files

KIND = "world_demo"


@dataclass(frozen=True)
class DemoScript:
    """Parameters of the scripted path (m, s, rad/s)."""

    stop_m: float = 0.2
    follow_m: float = 0.2
    follow_s: float = 12.0
    turn_rate: float = 1.2
    gain: float = 2.5
    max_s: float = 60.0

    def validate(self, check) -> None:
        check.positive(self, "stop_m", "follow_m", "follow_s", "turn_rate", "max_s")


@dataclass(frozen=True)
class WorldDemoExperiment:
    """The scripted drive: which arena and robot, the script, and the bindings file whose
    vibration threshold the figures draw and the summary counts."""

    kind: str
    name: str = "world_demo"
    description: str = ""
    seed: int = 0
    arena: str = "open_field"
    robot: str = "rat_bot"
    world: str = DEFAULT_WORLD         # the world engine (snn_rat.worlds.WORLDS), run in this process
    bindings: str = "associative"
    set: tuple[str, ...] = ()
    gui: bool = False
    script: DemoScript = field(default_factory=DemoScript)

    def validate(self, check) -> None:
        check.that(self.kind == KIND, "kind", f"must be {KIND!r} for this experiment")
        check.that(self.seed >= 0, "seed", f"must be >= 0 (got {self.seed})")
        check.that(self.world in WORLDS, "world", f"must be one of {tuple(sorted(WORLDS))} (got {self.world!r})")


def _sector_min(obs: Observation, center_rad: float, half_width_rad: float) -> float:
    a = obs.lidar.angles
    sel = np.abs(wrap_angle(a - center_rad)) <= half_width_rad
    r = obs.lidar.ranges[sel]
    return float(r.min()) if r.size else math.inf


def _turn(v_turn: float, w: float, half_track: float) -> tuple[float, float]:
    return v_turn - w * half_track, v_turn + w * half_track


def scripted_commands(world, script: DemoScript):
    """Generator of (phase name, left, right) commands; is sent each ``(obs, info)``."""
    spec = world.robot_spec
    v, b2 = spec.cruise_speed_m_s, spec.wheel_separation_m / 2
    obs, info = world.last
    # a 2-D LiDAR pitched by a bump sees the floor: trust the front range only when level
    while info.bumper_contact or _sector_min(obs, 0.0, math.radians(12)) > script.stop_m:
        obs, info = yield "approach", v, v
    while True:  # turn left until the wall is square on the right
        right = _sector_min(obs, -math.pi / 2, math.radians(4))
        front = _sector_min(obs, 0.0, math.radians(20))
        if right < script.stop_m + 0.1 and front > script.stop_m + 0.15:
            break
        obs, info = yield "turn", *_turn(0.0, script.turn_rate, b2)
    radius = world.arena.radius_m - script.follow_m
    t_end = obs.t + script.follow_s
    while obs.t < t_end:
        # the nearest wall point on the right should be square to the robot (-90 deg) and
        # follow_m away: steer on both errors, with the circle's curvature as feed-forward
        a, r = obs.lidar.angles, obs.lidar.ranges
        side = (a < -math.radians(20)) & np.isfinite(r)
        k = int(np.argmin(np.where(side, r, np.inf)))
        dist_err = min(float(r[k]), 1.0) - script.follow_m
        ang_err = wrap_angle(float(a[k]) + math.pi / 2)
        w = v / radius - script.gain * dist_err + 1.5 * ang_err
        obs, info = yield "follow", *_turn(v, w, b2)
    while True:  # face the centre (the script reads the true pose to pick its heading)
        err = _heading_error(info)
        if abs(err) < math.radians(5):
            break
        obs, info = yield "turn", *_turn(0.0, math.copysign(script.turn_rate, err), b2)
    while math.hypot(info.true_pose.x, info.true_pose.y) > 0.15:
        obs, info = yield "return", *_turn(v, 2.0 * _heading_error(info), b2)


def _heading_error(info: StepInfo) -> float:
    p = info.true_pose
    return wrap_angle(math.atan2(-p.y, -p.x) - p.yaw)


class _DemoRecord:
    """What the demo keeps of every step: a tick row (true and odometry pose, contacts,
    vibration, colour fractions, wheel speeds, tilt), every IMU sample, every LiDAR scan
    and a camera frame (with its colour masks) every ``snapshot_every_s``."""

    def __init__(self, colors: tuple[str, ...], snapshot_every_s: float):
        from ..perception.percept import FrameColors

        self.colors, self.snapshot_every_s = colors, snapshot_every_s
        self.frame_colors = FrameColors(colors)
        self.ticks, self.imu_t, self.imu_acc, self.imu_gyro, self.imu_vib = [], [], [], [], []
        self.scans_t, self.scans_r, self.frames_t, self.frames = [], [], [], []
        self.masks = {c: [] for c in colors}
        self.phases: list[str] = []

    def add(self, step: tuple[Observation, StepInfo], phase: str) -> None:
        from ..perception.color import color_mask

        o, i = step
        p, q = i.true_pose, o.odom_pose
        blobs = self.frame_colors(o.camera)
        self.ticks.append([o.t, p.x, p.y, p.yaw, q.x, q.y, q.yaw, i.wall_contact, i.bumper_contact,
                           o.imu.peak, *(blobs[c].fraction for c in self.colors),
                           *o.wheel_speeds, i.tilt_rad])
        self.phases.append(phase)
        self.imu_t.append(o.imu.t)
        self.imu_acc.append(o.imu.accel)
        self.imu_gyro.append(o.imu.gyro)
        self.imu_vib.append(o.imu.vibration)
        if o.lidar.t == o.t:
            self.scans_t.append(o.t)
            self.scans_r.append(o.lidar.ranges)
        if o.camera.t == o.t and (not self.frames_t or o.t - self.frames_t[-1] >= self.snapshot_every_s - 1e-9):
            self.frames_t.append(o.t)
            self.frames.append(o.camera.image)
            for c in self.colors:
                self.masks[c].append(color_mask(o.camera.image, c))

    def arrays(self, lidar_angles: np.ndarray, phase_names: list[str]) -> dict[str, np.ndarray]:
        """Every record as an array by name."""
        colors = self.colors
        tick_cols = ["t", "x", "y", "yaw", "odom_x", "odom_y", "odom_yaw", "wall_contact",
                     "bumper_contact", "vibration_peak", *(f"{c}_fraction" for c in colors),
                     "left_cmd", "right_cmd", "tilt"]
        tk = np.array(self.ticks, dtype=float)
        out = {f"tick_{name}": tk[:, i] for i, name in enumerate(tick_cols)}
        out["tick_phase"] = np.array([phase_names.index(p) for p in self.phases], dtype=np.int8)
        out["phase_names"] = np.array(phase_names)
        out["imu_t"] = np.concatenate(self.imu_t)
        out["imu_accel"] = np.concatenate(self.imu_acc)
        out["imu_gyro"] = np.concatenate(self.imu_gyro)
        out["imu_vibration"] = np.concatenate(self.imu_vib)
        out["lidar_t"] = np.array(self.scans_t)
        out["lidar_angles"] = lidar_angles
        out["lidar_ranges"] = np.stack(self.scans_r)
        out["camera_t"] = np.array(self.frames_t)
        out["camera_frames"] = np.stack(self.frames)
        out["colors"] = np.array(colors)
        for c in colors:
            out[f"camera_mask_{c}"] = np.stack(self.masks[c])
        return out


def run_world_demo(world, seed: int = 0, script: DemoScript = DemoScript(),
                   snapshot_every_s: float = 1.0, colors: tuple[str, ...] = ("red",),
                   stop=None) -> dict[str, np.ndarray]:
    """Drive the scripted path and record every sensor, with ``colors`` found in each
    camera frame (OpenCV); returns arrays by name.  ``stop`` (a callable) is polled at
    every control tick and ends the demo with :class:`snn_rat.loop.Interrupted`, nothing
    saved (the demo is one file of about a minute of robot time)."""
    from ..loop import Interrupted

    obs, info = world.reset(seed)
    rec = _DemoRecord(colors, snapshot_every_s)
    phase_names = ["start", "approach", "turn", "follow", "return"]
    rec.add((obs, info), "start")
    gen = scripted_commands(world, script)
    phase, left, right = next(gen)
    n_max = int(round(script.max_s / world.control_period_s))
    for _ in range(n_max):
        if stop is not None and stop():
            raise Interrupted(None, signum=getattr(stop, "signum", None))
        step = world.step(left, right)
        obs = step[0]
        rec.add(step, phase)
        try:
            phase, left, right = gen.send(step)
        except StopIteration:
            break
    for _ in range(10):  # come to rest so the trace ends quietly
        rec.add(world.step(0.0, 0.0), "stop")
    phase_names.append("stop")
    return rec.arrays(obs.lidar.angles, phase_names)


def demo_summary(data: dict[str, np.ndarray], threshold: float) -> dict:
    """Metrics of a recorded drive: distance, odometry error, vibration by situation;
    ``threshold`` (m/s^2) is the vibration input's, from the bindings."""
    x, y = data["tick_x"], data["tick_y"]
    dist = float(np.sum(np.hypot(np.diff(x), np.diff(y))))
    err = float(np.hypot(x[-1] - data["tick_odom_x"][-1], y[-1] - data["tick_odom_y"][-1]))
    bump = data["tick_bumper_contact"].astype(bool)
    wall = data["tick_wall_contact"].astype(bool)
    peak = data["tick_vibration_peak"]
    edges = np.flatnonzero(np.diff(np.r_[0, bump.astype(int), 0]))
    spans = list(zip(edges[::2], edges[1::2]))
    # flat driving: straight at a steady speed (the acceleration ramp over for three ticks),
    # level, and with no contact in the last second (a bump's landing and catch-up excluded)
    n_quiet = max(1, int(round(1.0 / float(np.median(np.diff(data["tick_t"]))))))
    quiet = np.convolve(bump | wall, np.ones(n_quiet), mode="full")[: len(bump)] == 0
    quiet &= data["tick_tilt"] < math.radians(2)
    left, right = data["tick_left_cmd"], data["tick_right_cmd"]
    steady = (left == right) & (left > 0)
    steady &= np.r_[False, steady[:-1]] & np.r_[False, False, steady[:-2]]
    steady &= (np.r_[np.nan, left[:-1]] == left) & (np.r_[np.nan, np.nan, left[:-2]] == left)
    flat = quiet & steady
    return {
        "duration_s": float(data["tick_t"][-1]),
        "distance_m": dist,
        "odometry_error_m": err,
        "odometry_error_fraction": err / dist if dist > 0 else 0.0,
        "bumper_contact_spans": len(spans),
        "bumper_span_peaks_m_s2": [float(peak[a:b].max()) for a, b in spans],
        "flat_driving_max_vibration_m_s2": float(peak[flat].max()) if flat.any() else None,
        "wall_contact_ticks": int(wall.sum()),
        "ticks_over_threshold": int((peak > threshold).sum()),
        "lidar_scans": int(len(data["lidar_t"])),
        "min_lidar_range_m": float(np.nanmin(np.where(np.isfinite(data["lidar_ranges"]),
                                                      data["lidar_ranges"], np.nan))),
    }


def vibration_threshold(bindings) -> float:
    """The threshold of the first vibration input of the bindings (m/s^2)."""
    names = bindings.of_channel("vibration")
    if not names:
        raise ValueError(f"bindings {bindings.name!r} bind no vibration input: no threshold to draw")
    return bindings.inputs[names[0]].threshold_m_s2


def run(exp: WorldDemoExperiment, seed: int, run_dir, progress=None, overrides: tuple[str, ...] = (),
        stop=None, files=None) -> None:
    """Drive the script and save ``world.npz``, ``summary.json`` and the resolved files
    (``files``: the arena, robot, URDF and bindings as :func:`load_world_files` loaded
    them; read again when not given)."""
    from ..results import store
    from ..loop.assemble import build_world

    arena, robot, urdf, bindings = files if files is not None else load_world_files(exp, overrides)
    cfg = store.read_json(run_dir / "config.json")
    cfg.update(arena=to_dict(arena), robot=to_dict(robot), urdf=str(urdf), bindings=to_dict(bindings))
    store.write_json(run_dir / "config.json", cfg)
    colors = tuple(dict.fromkeys(a.color for a in arena.arcs))
    wall0 = time.perf_counter()
    with build_world(exp, arena, robot, urdf, parallel=False) as world:
        data = run_world_demo(world, seed, exp.script, colors=colors, stop=stop)
    wall = time.perf_counter() - wall0
    summary = demo_summary(data, vibration_threshold(bindings))
    summary["real_time_factor"] = summary["duration_s"] / wall
    store.write_arrays(run_dir / "world.npz", data)
    store.write_json(run_dir / "summary.json", summary)


def summary_lines(run) -> list[str]:
    s = run.summary
    flat = s["flat_driving_max_vibration_m_s2"]
    return [f"drove {s['distance_m']:.2f} m in {s['duration_s']:.1f} s of robot time "
            f"({s.get('real_time_factor', 0):.1f}x real time)",
            f"bumper crossings: peak vibration {', '.join(f'{p:.1f}' for p in s['bumper_span_peaks_m_s2'])} m/s^2; "
            f"flat driving max {'n/a' if flat is None else f'{flat:.2f}'} m/s^2",
            f"odometry error {100 * s['odometry_error_m']:.1f} cm "
            f"({100 * s['odometry_error_fraction']:.1f}% of the distance)"]


def figures(run):
    from ..plots.world import save_world_figures

    return save_world_figures(run)


TASK = Task(kind=KIND, config=WorldDemoExperiment, run=run, figures=figures,
            files=("arena", "robot", "bindings"), check=load_world_files, summary_lines=summary_lines)
