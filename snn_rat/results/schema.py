"""The schema of a run's data: every stream with its unit, rate and meaning.

A closed-loop phase records, once per control tick (``rate = "tick"``), the streams of
:data:`TICK_STREAMS` (``{color}`` stands for each colour the bindings ask the camera
for), two 2-D streams (``counts``: spikes per neuron per tick, ``rates``: the encoder's
target rate per neuron), the plastic weights (one column per ``[[plastic]]`` synapse),
the IMU vibration at the IMU's own rate, the spike trains, and events.  A task may add
streams of its own (:attr:`PhaseData.ticks`), declared with :class:`Stream` as well.

On disk (:mod:`snn_rat.results.store`) a phase is ``phase_<name>.npz`` with the tick
streams as ``tick_<stream>``; ``schema.json`` beside it lists every stream with its
unit, so a reader never guesses.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np


@dataclass(frozen=True)
class Stream:
    """A recorded quantity: ``unit`` (SI, or ``1`` for dimensionless, ``bool`` for flags),
    ``rate`` (``tick``, ``imu``, ``spikes``), and a one-line meaning."""

    name: str
    unit: str
    rate: str
    description: str


TICK_STREAMS = (
    Stream("t", "s", "tick", "time of the tick, from the start of the phase"),
    Stream("x", "m", "tick", "true position x (arena frame), ground truth"),
    Stream("y", "m", "tick", "true position y (arena frame), ground truth"),
    Stream("yaw", "rad", "tick", "true heading, counter-clockwise from +x, ground truth"),
    Stream("odom_x", "m", "tick", "odometry position x (wheels and gyro, dead reckoning)"),
    Stream("odom_y", "m", "tick", "odometry position y (wheels and gyro, dead reckoning)"),
    Stream("odom_yaw", "rad", "tick", "odometry heading"),
    Stream("pose_x", "m", "tick", "estimated position x: what the grid neurons read"),
    Stream("pose_y", "m", "tick", "estimated position y: what the grid neurons read"),
    Stream("pose_yaw", "rad", "tick", "estimated heading"),
    Stream("localised", "bool", "tick", "the estimate has found the robot (no: it turns to look)"),
    Stream("left", "m/s", "tick", "left wheel command decided at this tick"),
    Stream("right", "m/s", "tick", "right wheel command decided at this tick"),
    Stream("vibration_peak", "m/s^2", "tick", "peak IMU vibration of the tick just ended"),
    Stream("{color}_fraction", "1", "tick", "fraction of the camera frame in the colour"),
    Stream("{color}_bearing", "rad", "tick", "bearing of the colour's centroid (NaN: not seen)"),
    Stream("bumper_contact", "bool", "tick", "a robot link touched a bumper bar during the tick"),
    Stream("wall_contact", "bool", "tick", "a robot link touched the wall during the tick"),
    Stream("mode", "1", "tick", "behaviour mode: 0 explore, 1 backup, 2 turn, 3 escape, 4 orient"),
    Stream("front_range", "m", "tick", "nearest LiDAR return in the front sector"),
    Stream("tilt", "rad", "tick", "angle of the robot's z axis from the vertical, ground truth"),
)
MATRIX_STREAMS = (
    Stream("plastic_weights", "1", "tick", "weight (jump of v_post) of each plastic synapse, one column each"),
    Stream("counts", "spikes", "tick", "spikes of each neuron in [t_k, t_k+1), one column per neuron"),
    Stream("rates", "Hz", "tick", "target rate the encoder set for each neuron at the tick"),
)
OTHER_STREAMS = (
    Stream("imu_vibration", "m/s^2", "imu", "vibration of every IMU sample, times in imu_t (s)"),
    Stream("spike_t", "s", "spikes", "spike times from the start of the phase; neuron index in spike_i"),
)
# recorded only with ``record_sensors`` (snn_rat.loop.sensors)
SENSOR_STREAMS = (
    Stream("lidar_ranges", "m", "lidar", "every LiDAR scan, one row per scan at lidar_t (s), one column per "
           "ray at lidar_angles (rad, robot frame); inf: no return within range"),
    Stream("camera_jpeg", "bytes", "camera", "every camera frame as JPEG, at camera_t (s); frame i is "
           "camera_jpeg[camera_jpeg_offsets[i]:camera_jpeg_offsets[i+1]], RGB"),
    Stream("imu_accel", "m/s^2", "imu", "specific force of every IMU sample, robot frame (x, y, z), at imu_t"),
    Stream("imu_gyro", "rad/s", "imu", "angular rate of every IMU sample, robot frame (x, y, z), at imu_t"),
)


def _names(stream: Stream, colors: tuple[str, ...]) -> list[str]:
    """A stream's recorded names: one per colour for a ``{color}`` stream."""
    return [stream.name.format(color=c) for c in colors] if "{color}" in stream.name else [stream.name]


def tick_fields(colors: tuple[str, ...]) -> tuple[str, ...]:
    """Names of the 1-D tick streams for these colours, in schema order."""
    return tuple(n for s in TICK_STREAMS for n in _names(s, colors))


def streams_for(colors: tuple[str, ...], extra: tuple[Stream, ...] = ()) -> dict[str, dict]:
    """Every stream of a closed-loop phase, name -> {unit, rate, description}."""
    out = {}
    for s in TICK_STREAMS + MATRIX_STREAMS + OTHER_STREAMS + tuple(extra):
        d = asdict(s)
        d.pop("name")
        for n in _names(s, colors):
            out[n] = dict(d)
    return out


@dataclass
class PhaseData:
    """Everything one phase produced, in memory: tick streams, IMU samples, spikes, events."""

    name: str
    ticks: dict[str, np.ndarray]
    imu_t: np.ndarray
    imu_vibration: np.ndarray
    spike_i: np.ndarray
    spike_t: np.ndarray
    events: list[dict]
    wall_s: float
    timing: dict[str, float] = field(default_factory=dict)
    complete: bool = True
    names: tuple[str, ...] = ()
    plastic_labels: tuple[str, ...] = ()
    colors: tuple[str, ...] = ()
    period_s: float = 0.0  # the control period: tick k is at k * period_s
    sensors: dict[str, np.ndarray] = field(default_factory=dict)  # record_sensors: SENSOR_STREAMS' arrays
    plastic_end: np.ndarray = field(default_factory=lambda: np.zeros(0))  # the plastic weights after the last tick (what a next phase is handed)

    @property
    def duration_s(self) -> float:
        t = self.ticks["t"]
        return float(t[-1] + (t[1] - t[0])) if len(t) > 1 else 0.0

    def arrays(self) -> dict[str, np.ndarray]:
        """The phase as the run folder stores it (``phase_<name>.npz``): nothing measured on
        the wall clock (that goes to ``timing.json``), so the same seed gives the same file."""
        out = {f"tick_{k}": v for k, v in self.ticks.items()}
        out.update(imu_t=self.imu_t, imu_vibration=self.imu_vibration, spike_i=self.spike_i,
                   spike_t=self.spike_t, neuron_names=np.array(self.names),
                   plastic_labels=np.array(self.plastic_labels, dtype=str),
                   colors=np.array(self.colors, dtype=str),
                   complete=np.array(self.complete))
        out.update(self.sensors)
        return out


def record_bytes(n_ticks: int, n_fields: int, n_neurons: int, n_plastic: int, imu_per_tick: int) -> int:
    """Bytes a phase of ``n_ticks`` ticks allocates for its record before it starts (the
    arrays :meth:`snn_rat.loop.ClosedLoop.run_phase` creates: float64 tick streams and weights, int16
    counts, float32 rates, float64 IMU time and value); spikes come on top."""
    per_tick = 8 * n_fields + 8 * n_plastic + (2 + 4) * n_neurons + 16 * imu_per_tick
    return int(n_ticks) * per_tick + 16 * 16
