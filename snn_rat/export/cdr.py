"""CDR encoding of the ROS 2 messages a run streams many times a second, written out by
hand for speed.

:mod:`mcap_ros2` encodes any message from its schema text, walking the definition field by
field (about 150 us for one ``sensor_msgs/msg/Imu`` here); the live stream
(:mod:`snn_rat.export.live`) sends 10 IMU samples, two odometries, the transforms, the
spikes and the weights every 50 ms tick, so those types are laid out here with
:mod:`struct` (a few us each).  Every function returns the same bytes as ``mcap_ros2``'s
encoder for the same message dict (``tests/test_live.py`` checks each against it): plain
CDR, little endian (the encapsulation header ``00 01 00 00``), each primitive aligned to
its size from the end of that header, strings with their length (NUL included) and a NUL,
sequences with their length first, fixed arrays without.

:data:`FAST` maps a type name to its encoder; a type not in it is encoded by
``mcap_ros2`` (the arena's markers, the static transforms, the phase: once a phase).
"""

from __future__ import annotations

import struct

import numpy as np

_HEAD = b"\x00\x01\x00\x00"


class _Writer:
    """A CDR buffer: ``align`` pads to a multiple of ``n`` bytes after the header."""

    __slots__ = ("buf",)

    def __init__(self):
        self.buf = bytearray(_HEAD)

    def align(self, n: int) -> None:
        pad = -(len(self.buf) - 4) % n
        if pad:
            self.buf += b"\x00" * pad

    def u32(self, v: int) -> None:
        self.align(4)
        self.buf += struct.pack("<I", v)

    def string(self, s: str) -> None:
        data = s.encode("utf-8")
        self.u32(len(data) + 1)
        self.buf += data + b"\x00"

    def header(self, h: dict) -> None:
        st = h["stamp"]
        self.align(4)
        self.buf += struct.pack("<iI", st["sec"], st["nanosec"])
        self.string(h["frame_id"])

    def f64s(self, *values: float) -> None:
        self.align(8)
        self.buf += struct.pack(f"<{len(values)}d", *values)

    def f64_array(self, values, sequence: bool) -> None:
        if sequence:
            self.u32(len(values))
        if len(values):
            self.align(8)
            self.buf += np.asarray(values, dtype="<f8").tobytes()

    def f32_sequence(self, values) -> None:
        self.u32(len(values))
        if len(values):
            self.buf += np.asarray(values, dtype="<f4").tobytes()

    def vec(self, v: dict) -> None:
        self.f64s(v["x"], v["y"], v["z"])

    def quat(self, q: dict) -> None:
        self.f64s(q["x"], q["y"], q["z"], q["w"])

    def bytes(self) -> bytes:
        return bytes(self.buf)


def imu(m: dict) -> bytes:
    """``sensor_msgs/msg/Imu``."""
    w = _Writer()
    w.header(m["header"])
    w.quat(m["orientation"])
    w.f64_array(m["orientation_covariance"], False)
    w.vec(m["angular_velocity"])
    w.f64_array(m["angular_velocity_covariance"], False)
    w.vec(m["linear_acceleration"])
    w.f64_array(m["linear_acceleration_covariance"], False)
    return w.bytes()


def imu_samples(stamps, frame_id: str, accel, gyro, orientation_covariance, covariance) -> list[bytes]:
    """``sensor_msgs/msg/Imu`` for many samples at once: the same bytes as :func:`imu` of
    :func:`snn_rat.export.mcap.imu_message` for each, with no orientation (``0, 0, 0, 1``).
    ``stamps``: ``(sec, nanosec)`` per sample; ``accel``, ``gyro``: ``(n, 3)``."""
    w = _Writer()
    w.string(frame_id)
    name = bytes(w.buf[4:])  # the frame's string as CDR lays it, after the stamp
    pad = b"\x00" * (-(8 + len(name)) % 8)  # to the doubles' 8-byte alignment after the header
    acc, gyr = np.asarray(accel, dtype="<f8").reshape(-1, 3), np.asarray(gyro, dtype="<f8").reshape(-1, 3)
    head = np.asarray([0.0, 0.0, 0.0, 1.0] + list(orientation_covariance), dtype="<f8").tobytes()
    cov = np.asarray(covariance, dtype="<f8").tobytes()
    return [b"".join((_HEAD, struct.pack("<iI", sec, nsec), name, pad, head, gyr[j].tobytes(), cov,
                      acc[j].tobytes(), cov)) for j, (sec, nsec) in enumerate(stamps)]


def odometry(m: dict) -> bytes:
    """``nav_msgs/msg/Odometry``."""
    w = _Writer()
    w.header(m["header"])
    w.string(m["child_frame_id"])
    pose = m["pose"]["pose"]
    w.vec(pose["position"])
    w.quat(pose["orientation"])
    w.f64_array(m["pose"]["covariance"], False)
    twist = m["twist"]["twist"]
    w.vec(twist["linear"])
    w.vec(twist["angular"])
    w.f64_array(m["twist"]["covariance"], False)
    return w.bytes()


def tf(m: dict) -> bytes:
    """``tf2_msgs/msg/TFMessage``."""
    w = _Writer()
    w.u32(len(m["transforms"]))
    for t in m["transforms"]:
        w.header(t["header"])
        w.string(t["child_frame_id"])
        w.vec(t["transform"]["translation"])
        w.quat(t["transform"]["rotation"])
    return w.bytes()


def laser_scan(m: dict) -> bytes:
    """``sensor_msgs/msg/LaserScan``."""
    w = _Writer()
    w.header(m["header"])
    w.align(4)
    w.buf += struct.pack("<7f", m["angle_min"], m["angle_max"], m["angle_increment"], m["time_increment"],
                         m["scan_time"], m["range_min"], m["range_max"])
    w.f32_sequence(m["ranges"])
    w.f32_sequence(m["intensities"])
    return w.bytes()


def compressed_image(m: dict) -> bytes:
    """``sensor_msgs/msg/CompressedImage``."""
    w = _Writer()
    w.header(m["header"])
    w.string(m["format"])
    w.u32(len(m["data"]))
    w.buf += m["data"]
    return w.bytes()


def spike_trains(m: dict) -> bytes:
    """``snn_rat_msgs/msg/SpikeTrains``."""
    w = _Writer()
    w.header(m["header"])
    w.u32(len(m["neurons"]))
    for name in m["neurons"]:
        w.string(name)
    w.u32(len(m["neuron_index"]))
    if m["neuron_index"]:
        w.buf += np.asarray(m["neuron_index"], dtype="<u2").tobytes()
    w.f64_array(m["times"], True)
    return w.bytes()


def plastic_weights(m: dict) -> bytes:
    """``snn_rat_msgs/msg/PlasticWeights``."""
    w = _Writer()
    w.header(m["header"])
    w.u32(len(m["labels"]))
    for label in m["labels"]:
        w.string(label)
    w.f64_array(m["weights"], True)
    return w.bytes()


FAST = {
    "sensor_msgs/msg/Imu": imu,
    "nav_msgs/msg/Odometry": odometry,
    "tf2_msgs/msg/TFMessage": tf,
    "sensor_msgs/msg/LaserScan": laser_scan,
    "sensor_msgs/msg/CompressedImage": compressed_image,
    "snn_rat_msgs/msg/SpikeTrains": spike_trains,
    "snn_rat_msgs/msg/PlasticWeights": plastic_weights,
}


def encoder(type_name: str):
    """The encoder of ``type_name`` (``pkg/msg/Type``): message dict -> CDR bytes."""
    if type_name in FAST:
        return FAST[type_name]
    from mcap_ros2._dynamic import serialize_dynamic

    from .ros2_msgs import msgdef

    return serialize_dynamic(type_name, msgdef(type_name))[type_name]
