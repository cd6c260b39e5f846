"""The closed loop: the one place where the circuit and the world meet.  It owns the tick.

One ``Network.run()`` per phase; the tick is a Brian2 ``NetworkOperation`` on the control
clock (every ``control_period_s``, at the start of the time step).  At tick ``k``
(time ``t_k``):

1. collect ``obs_k``, the world's state at ``t_k`` (the step started at the last tick);
2. read the spikes of ``[t_{k-1}, t_k)`` and decode them into the wheel command ``u_k``
   (:mod:`snn_rat.behaviour`);
3. encode ``obs_k`` into the drives of ``[t_k, t_{k+1})`` (:mod:`snn_rat.coding`) and
   write them through raw arrays;
4. record, and start stepping the world from ``t_k`` to ``t_{k+1}`` with ``u_k``.

Brian2 then simulates ``[t_k, t_{k+1})`` while the world steps (in its own process by
default, :mod:`snn_rat.world.remote`).  Sensor-to-motor latency is exactly one tick: what
the sensors read at ``t_{k-1}`` drives the neurons during ``[t_{k-1}, t_k)``, whose
spikes set the command applied from ``t_k``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from . import behaviour as bh
from .circuit.brian import BrianCircuit
from .coding import Encoder
from .world.spec import is_multiple

MODE_CODE = {m: i for i, m in enumerate(bh.MODES)}


@dataclass(frozen=True)
class PhaseSpec:
    """One phase of a protocol.  ``weight``: ``initial`` (the circuit file's) or
    ``learned`` (the plastic weight at the end of the last phase that learned)."""

    duration_s: float
    bumpers: bool = True
    vibration: bool = True
    plasticity: bool = True
    weight: str = "initial"
    weight_bits: int = 0  # > 0: weights quantised as a chip stores them (snn_rat.circuit.quantize)
    streams: str = ""     # name of the phase's random streams (world, behaviour); the phase's own by default

    def validate(self, check) -> None:
        check.positive(self, "duration_s")
        check.that(self.weight_bits == 0 or 2 <= self.weight_bits <= 16, "weight_bits",
                   f"must be 0 (float) or 2-16 (got {self.weight_bits})")
        check.that(self.weight in ("initial", "learned"), "weight",
                   f"must be 'initial' or 'learned' (got {self.weight!r})")


@dataclass
class PhaseRecord:
    """Everything one phase produced: per-tick arrays, IMU samples, spikes, events."""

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

    @property
    def duration_s(self) -> float:
        t = self.ticks["t"]
        return float(t[-1] + (t[1] - t[0])) if len(t) > 1 else 0.0


TICK_FIELDS = ("t", "x", "y", "yaw", "odom_x", "odom_y", "odom_yaw", "left", "right",
               "vibration_peak", "red_fraction", "red_bearing", "bumper_contact", "wall_contact",
               "in_zone", "weight", "mode", "front_range", "tilt")


class ClosedLoop:
    """Runs phases of the circuit coupled to a world (``LocalWorld`` or ``RemoteWorld``)."""

    def __init__(self, circuit_spec, world, arena, robot_spec, behaviour_spec: bh.BehaviourSpec,
                 seed: int, dt_s: float | None = None):
        self.spec = circuit_spec
        self.world = world
        self.arena = arena
        self.robot = robot_spec
        self.behaviour = behaviour_spec
        self.seed = seed
        self.T = robot_spec.physics.control_period_s
        self.encoder = Encoder.from_spec(circuit_spec)
        self.circuit = BrianCircuit(circuit_spec, dt_s=dt_s, seed=seed, tick=self._tick, tick_period_s=self.T)
        if not is_multiple(self.T, self.circuit.dt_s):
            raise ValueError(f"control period {self.T} s is not a whole number of neural steps "
                             f"dt = {self.circuit.dt_s} s")
        self.names = circuit_spec.names
        self.i_motion = circuit_spec.index("motion")
        self.i_vib = circuit_spec.index("vibration")
        self.i_color = circuit_spec.index("color")
        self.learned: np.ndarray | None = None
        self._phase = None

    # ------------------------------------------------------------------ phases

    def run_phase(self, name: str, phase: PhaseSpec, progress=None) -> PhaseRecord:
        """Reset the world (robot at the start pose) and the neurons, then run the phase."""
        from . import seeding

        n = int(round(phase.duration_s / self.T))
        weights = None
        if phase.weight == "learned":
            if self.learned is None:
                raise ValueError(f"phase {name!r} wants the learned weight, but no earlier phase learned")
            weights = self.learned
        if phase.weight_bits:
            from .circuit.quantize import quantize_spec_weights

            base = weights if weights is not None else np.array([s.weight for s in self.spec.synapses])
            weights = quantize_spec_weights(self.spec, base, phase.weight_bits)
        self.circuit.reset_state(weights=weights, learning=phase.plasticity)
        streams = phase.streams or name  # phases sharing a stream name meet the same noise
        obs0 = self.world.reset(seeding.int_seed(self.seed, f"world/{streams}"), bumpers=phase.bumpers)
        per_tick = len(obs0.imu.t) or self.robot.physics.control_period_s / self.robot.imu.period_s
        n_imu = int(n * round(per_tick)) + 16
        self._phase = _PhaseState(
            name=name, spec=phase, n=n, obs=obs0, rng=seeding.rng(self.seed, f"behaviour/{streams}"),
            ticks={f: np.zeros(n) for f in TICK_FIELDS},
            counts=np.zeros((n, len(self.names)), dtype=np.int16),
            rates=np.zeros((n, len(self.names)), dtype=np.float32),
            imu_t=np.zeros(n_imu), imu_v=np.zeros(n_imu),
            progress=progress, wall0=time.perf_counter())
        complete = True
        try:
            self.circuit.run(n * self.T)
        except KeyboardInterrupt:
            complete = False
        spikes = self.circuit.last_spikes
        ps = self._phase
        if ps.pending:
            try:
                self.world.result()  # keep the world's pipe in step
            except Exception:
                if complete:
                    raise
            ps.pending = False
        k = ps.k
        spikes_i, spikes_t = spikes.i, spikes.t
        if phase.plasticity:
            self.learned = self.circuit.weights()
        wall = time.perf_counter() - ps.wall0
        ticks = {f: v[:k] for f, v in ps.ticks.items()}
        ticks["counts"] = ps.counts[:k]
        ticks["rates"] = ps.rates[:k]
        timing = dict(ps.timing)
        timing["total"] = wall
        rec = PhaseRecord(name=name, ticks=ticks, imu_t=ps.imu_t[:ps.n_imu], imu_vibration=ps.imu_v[:ps.n_imu],
                          spike_i=spikes_i, spike_t=spikes_t, events=ps.events, wall_s=wall,
                          timing=timing, complete=complete, names=tuple(self.names))
        self._phase = None
        if not complete:
            raise _Interrupted(rec)
        return rec

    # ------------------------------------------------------------------ the tick

    def _tick(self, t_s: float) -> None:
        ps = self._phase
        k = ps.k
        if k >= ps.n:
            return
        clock = time.perf_counter
        c0 = clock()
        if k > 0:
            ps.obs = self.world.result()
            ps.pending = False
        obs = ps.obs
        c1 = clock()
        counts = self.circuit.take_spike_counts()
        red = obs.camera.colors.get(self.spec.coding.color_name)
        frac = red.fraction if red is not None else 0.0
        bearing = red.bearing_rad if red is not None and red.fraction > 0 else math.nan
        wall = bh.wall_steer(obs.lidar.angles, obs.lidar.ranges, self.behaviour)
        state, v, w, event = bh.step(ps.state, counts[self.i_motion], counts[self.i_vib], counts[self.i_color],
                                     bearing, wall, self.T, self.behaviour, ps.rng)
        ps.state = state
        left, right = bh.wheels(v, w, self.robot.wheel_separation_m)
        c2 = clock()
        rates = self.encoder.rates((obs.odom_pose.x, obs.odom_pose.y), obs.imu.peak, frac,
                                   vibration_on=ps.spec.vibration)
        self.circuit.drive(self.encoder.drives(rates))
        c3 = clock()
        tp = obs.true_pose
        rec = ps.ticks
        rec["t"][k] = obs.t
        rec["x"][k], rec["y"][k], rec["yaw"][k] = tp.x, tp.y, tp.yaw
        rec["odom_x"][k], rec["odom_y"][k], rec["odom_yaw"][k] = obs.odom_pose.x, obs.odom_pose.y, obs.odom_pose.yaw
        rec["left"][k], rec["right"][k] = left, right
        rec["vibration_peak"][k] = obs.imu.peak
        rec["red_fraction"][k] = frac
        rec["red_bearing"][k] = bearing
        rec["bumper_contact"][k] = obs.bumper_contact
        rec["wall_contact"][k] = obs.wall_contact
        rec["in_zone"][k] = self.arena.in_zone(tp.x, tp.y)
        rec["weight"][k] = self.circuit.plastic_weight() if self.circuit.plastic is not None else math.nan
        rec["mode"][k] = MODE_CODE[state.mode]
        rec["front_range"][k] = wall[0]
        rec["tilt"][k] = obs.tilt_rad
        if k > 0:
            ps.counts[k - 1] = counts  # spikes of [t_{k-1}, t_k), produced by tick k-1's drives
        ps.rates[k] = rates
        m = len(obs.imu.t)
        ps.imu_t[ps.n_imu:ps.n_imu + m] = obs.imu.t
        ps.imu_v[ps.n_imu:ps.n_imu + m] = obs.imu.vibration
        ps.n_imu += m
        if event is not None:
            ps.events.append({"phase": ps.name, "t": obs.t, "cause": event.cause, "x": tp.x, "y": tp.y,
                              "yaw": tp.yaw, "motion_spikes": event.motion_spikes,
                              "vibration_peak": float(rec["vibration_peak"][k - 1]) if k else 0.0,
                              "red_fraction": frac})
        c4 = clock()
        self.world.start_step(left, right)
        ps.pending = True
        ps.k = k + 1
        c5 = clock()
        tm = ps.timing
        tm["world_wait"] = tm.get("world_wait", 0.0) + (c1 - c0) + (c5 - c4)
        tm["decode"] = tm.get("decode", 0.0) + (c2 - c1)
        tm["coding"] = tm.get("coding", 0.0) + (c3 - c2)
        tm["recording"] = tm.get("recording", 0.0) + (c4 - c3)
        if ps.progress is not None and (k + 1) % 20 == 0:
            ps.progress(ps.name, (k + 1) * self.T, ps.n * self.T, time.perf_counter() - ps.wall0)

    def close(self) -> None:
        self.world.close()


class _Interrupted(KeyboardInterrupt):
    """Ctrl-C during a phase, carrying what the phase recorded up to then."""

    def __init__(self, record: PhaseRecord):
        super().__init__("interrupted")
        self.record = record


@dataclass
class _PhaseState:
    name: str
    spec: PhaseSpec
    n: int
    obs: object
    rng: np.random.Generator
    ticks: dict
    counts: np.ndarray
    rates: np.ndarray
    imu_t: np.ndarray
    imu_v: np.ndarray
    progress: object
    wall0: float
    k: int = 0
    n_imu: int = 0
    pending: bool = False
    state: bh.BehaviourState = field(default_factory=bh.BehaviourState)
    events: list = field(default_factory=list)
    timing: dict = field(default_factory=dict)
