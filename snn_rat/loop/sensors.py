"""Raw sensor recording (``record_sensors``): every LiDAR scan and camera frame of a
phase at its own rate, and every IMU sample's acceleration and angular rate.

The world holds a sensor's last reading between its samples (:class:`Observation`), so a
scan or frame is recorded when its time stamp ``t`` is new.  What is stored
(``phase_<name>.npz``, declared in :data:`snn_rat.results.schema.SENSOR_STREAMS`):

``lidar_t`` (s, from the phase start), ``lidar_angles`` (rad, robot frame, one per ray),
``lidar_ranges`` (m, float32, ``inf`` = no return within range, one row per scan);
``camera_t`` (s), ``camera_jpeg`` (every frame's JPEG bytes, one after another) with
``camera_jpeg_offsets`` (frame ``i`` is ``camera_jpeg[off[i]:off[i+1]]``),
``camera_hfov_deg``; ``imu_accel`` (m/s^2, specific force, robot frame) and ``imu_gyro``
(rad/s, robot frame), float32, one row per sample of ``imu_t``.
"""

from __future__ import annotations

import numpy as np

from ..perception.color import encode_jpeg

JPEG_QUALITY = 90


class SensorRecorder:
    """Collects the raw sensor readings of one phase, tick by tick."""

    def __init__(self, jpeg_quality: int = JPEG_QUALITY):
        self.quality = jpeg_quality
        self.lidar_t: list[float] = []
        self.lidar_ranges: list[np.ndarray] = []
        self.lidar_angles: np.ndarray | None = None
        self.camera_t: list[float] = []
        self.frames: list[bytes] = []
        self.hfov_deg = 0.0
        self.accel: list[np.ndarray] = []
        self.gyro: list[np.ndarray] = []

    def add(self, obs) -> None:
        """Record what is new in ``obs`` (an :class:`~snn_rat.worlds.observation.Observation`)."""
        scan = obs.lidar
        if not self.lidar_t or scan.t > self.lidar_t[-1]:
            self.lidar_t.append(float(scan.t))
            self.lidar_ranges.append(np.asarray(scan.ranges, dtype=np.float32))
            if self.lidar_angles is None:
                self.lidar_angles = np.asarray(scan.angles, dtype=float)
        cam = obs.camera
        if not self.camera_t or cam.t > self.camera_t[-1]:
            self.camera_t.append(float(cam.t))
            self.frames.append(encode_jpeg(cam.image, self.quality))
            self.hfov_deg = float(cam.hfov_deg)
        self.add_imu(obs)

    def add_imu(self, obs) -> None:
        """Record the IMU samples of ``obs`` only (the step after a phase's last tick)."""
        imu = obs.imu
        self.accel.append(np.asarray(imu.accel, dtype=np.float32).reshape(-1, 3))
        self.gyro.append(np.asarray(imu.gyro, dtype=np.float32).reshape(-1, 3))

    def arrays(self, t_end: float | None = None, n_imu: int | None = None) -> dict[str, np.ndarray]:
        """The record as arrays; ``t_end`` (s) keeps only scans and frames before it and
        ``n_imu`` the first IMU samples (a phase cut short)."""
        lt = np.array(self.lidar_t, dtype=float)
        ct = np.array(self.camera_t, dtype=float)
        nl = len(lt) if t_end is None else int(np.sum(lt < t_end))
        nc = len(ct) if t_end is None else int(np.sum(ct < t_end))
        n_rays = 0 if self.lidar_angles is None else len(self.lidar_angles)
        ranges = np.stack(self.lidar_ranges[:nl]) if nl else np.zeros((0, n_rays), dtype=np.float32)
        frames = self.frames[:nc]
        offsets = np.zeros(len(frames) + 1, dtype=np.int64)
        offsets[1:] = np.cumsum([len(f) for f in frames], dtype=np.int64)
        accel = np.concatenate(self.accel) if self.accel else np.zeros((0, 3), dtype=np.float32)
        gyro = np.concatenate(self.gyro) if self.gyro else np.zeros((0, 3), dtype=np.float32)
        if n_imu is not None:
            accel, gyro = accel[:n_imu], gyro[:n_imu]
        return {"lidar_t": lt[:nl], "lidar_angles": np.zeros(0) if self.lidar_angles is None else self.lidar_angles,
                "lidar_ranges": ranges, "camera_t": ct[:nc],
                "camera_jpeg": np.frombuffer(b"".join(frames), dtype=np.uint8).copy(),
                "camera_jpeg_offsets": offsets, "camera_hfov_deg": np.array(self.hfov_deg),
                "imu_accel": accel, "imu_gyro": gyro}

