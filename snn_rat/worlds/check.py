"""``check_world(world)``: the conformance test every World implementation must pass.

It drives the world through a fixed command script twice under one seed and checks:

- determinism: every observation and info field identical, bit for bit;
- the clock: ``t`` advances by exactly ``control_period_s`` per step, ``tick`` by one;
- sensor periods: the LiDAR and camera readings are renewed exactly every
  ``sensor_periods[...]`` seconds and kept in between; each tick carries
  ``control_period_s / imu period`` IMU samples whose times lie in the tick;
- shapes and units: LiDAR angles and ranges of one shape, ranges positive or ``inf``; an
  ``HxWx3 uint8`` camera image; IMU specific force at rest about ``g`` on z (m/s^2);
  wheel speeds finite; the pose finite with yaw in (-pi, pi].

It raises :class:`AssertionError` naming the first failure, and returns a small report.
"""

from __future__ import annotations

import math

import numpy as np

from .observation import Observation, StepInfo


def _fields(obs: Observation, info: StepInfo) -> list:
    return [obs.tick, obs.t, obs.lidar.t, obs.lidar.angles, obs.lidar.ranges, obs.camera.t,
            obs.camera.image, obs.imu.t, obs.imu.accel, obs.imu.gyro, obs.imu.vibration,
            obs.odom_pose.as_array(), np.array(obs.wheel_speeds), info.true_pose.as_array(),
            np.array([info.wall_contact, info.bumper_contact, info.tilt_rad])]


def _script(n: int) -> list[tuple[float, float]]:
    """Stand still, drive, turn, drive: exercises every sensor on flat ground."""
    out = []
    for k in range(n):
        if k < n // 4:
            out.append((0.0, 0.0))
        elif k < n // 2:
            out.append((0.2, 0.2))
        elif k < 3 * n // 4:
            out.append((-0.1, 0.1))
        else:
            out.append((0.15, 0.2))
    return out


def _episode(world, seed: int, options: dict | None, n: int):
    out = [world.reset(seed, options)]
    for left, right in _script(n):
        world.start_step(left, right)
        out.append(world.result())
    return out


def check_world(world, seed: int = 0, options: dict | None = None, ticks: int = 40,
                g_m_s2: float = 9.81) -> dict:
    """Check ``world`` against the World protocol (see the module docstring)."""
    T = world.control_period_s
    periods = world.sensor_periods
    for key in ("lidar", "camera", "imu"):
        assert key in periods and periods[key] > 0, f"sensor_periods lacks a positive {key!r} period"
    a = _episode(world, seed, options, ticks)
    b = _episode(world, seed, options, ticks)
    for k, (pa, pb) in enumerate(zip(a, b)):
        for i, (x, y) in enumerate(zip(_fields(*pa), _fields(*pb))):
            assert np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True), \
                f"not deterministic: tick {k}, field {i} differs between two runs under seed {seed}"
    n_imu = int(round(T / periods["imu"]))
    shape = None
    for k, (obs, info) in enumerate(a):
        assert obs.tick == k, f"tick {k}: obs.tick = {obs.tick}"
        assert math.isclose(obs.t, k * T, rel_tol=0, abs_tol=1e-9), f"tick {k}: t = {obs.t}, expected {k * T}"
        for name, reading in (("lidar", obs.lidar), ("camera", obs.camera)):
            every = periods[name]
            due = math.floor(obs.t / every + 1e-9) * every
            assert math.isclose(reading.t, due, abs_tol=1e-9), \
                f"tick {k}: {name} reading from t = {reading.t}, expected {due} (period {every} s)"
        assert obs.lidar.angles.shape == obs.lidar.ranges.shape, "LiDAR angles and ranges differ in shape"
        r = obs.lidar.ranges
        assert np.all((r > 0) | np.isinf(r)), "LiDAR ranges must be > 0 m or inf"
        img = obs.camera.image
        assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3, "camera image must be HxWx3 uint8"
        shape = shape or img.shape
        assert img.shape == shape, "camera image changed shape"
        if k > 0:
            assert obs.imu.t.shape == (n_imu,) and obs.imu.accel.shape == (n_imu, 3), \
                f"tick {k}: {obs.imu.t.shape[0]} IMU samples, expected {n_imu}"
            assert np.all((obs.imu.t > obs.t - T - 1e-9) & (obs.imu.t <= obs.t + 1e-9)), \
                f"tick {k}: IMU sample times outside the tick"
        assert all(math.isfinite(v) for v in obs.wheel_speeds), "wheel speeds must be finite"
        for p in (obs.odom_pose, info.true_pose):
            assert math.isfinite(p.x) and math.isfinite(p.y) and -math.pi < p.yaw <= math.pi, f"bad pose {p}"
    rest = np.concatenate([o.imu.accel for o, _ in a[1:ticks // 4]])
    fz = float(np.median(rest[:, 2]))
    assert abs(fz - g_m_s2) < 0.5, f"IMU at rest reads {fz:.2f} m/s^2 on z, expected about {g_m_s2}"
    return {"ticks": ticks, "imu_samples_per_tick": n_imu, "rest_accel_z_m_s2": fz,
            "camera_shape": tuple(shape), "lidar_rays": int(a[0][0].lidar.ranges.size)}
