"""The closed loop: the one place where the circuit and the world meet.  It owns the tick.

One ``backend.run()`` per phase; the tick is called by the backend at the start of every
control period (``control_period_s``).  At tick ``k`` (time ``t_k``):

1. collect ``obs_k`` and its ground truth, the world's state at ``t_k`` (the step started
   at the last tick);
2. read the spikes of ``[t_{k-1}, t_k)``, perceive ``obs_k`` (colours, the LiDAR wall
   reflex) and decode the spikes into the wheel command ``u_k``
   (:mod:`snn_rat.control.avoidance`);
3. start stepping the world from ``t_k`` to ``t_{k+1}`` with ``u_k``;
4. encode ``obs_k`` into the drives of ``[t_k, t_{k+1})`` (:mod:`snn_rat.interface.encoder`)
   and record the tick, while a world in its own process steps.

The backend then simulates ``[t_k, t_{k+1})`` while the world steps (in its own process
by default).  Sensor-to-motor latency is exactly one tick: what the sensors read at
``t_{k-1}`` drives the neurons during ``[t_{k-1}, t_k)``, whose spikes set the command
applied from ``t_k``.

The loop holds no task: which weights a phase starts from, which props stand and what is
measured are the task's (:mod:`snn_rat.tasks.closed_loop`).  What is recorded, with units,
is declared in :mod:`snn_rat.results.schema`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..control import behaviour as bh
from ..control.avoidance import MODE_CODE, AvoidanceController
from ..core.timebase import is_multiple, ratio
from ..interface.encoder import Encoder
from ..perception.percept import Perception
from ..results.schema import PhaseData, tick_fields
from .sensors import SensorRecorder


class Interrupted(KeyboardInterrupt):
    """A phase stopped before its end by a stop request (the run's signal policy,
    :mod:`snn_rat.core.signals`) or a second Ctrl-C (``hard``), carrying what it recorded:
    ``record.ticks`` holds exactly the ticks that ran."""

    def __init__(self, record: PhaseData | None, signum: int | None = None, hard: bool = False,
                 before: str | None = None):
        super().__init__("interrupted")
        self.record = record    # None: stopped between phases, ``before`` the named one
        self.signum = signum
        self.hard = hard
        self.before = before


class PhaseFailed(RuntimeError):
    """An exception inside a phase (a dead world process, a failed sensor, a bug), with
    what the phase recorded up to the tick that failed; the cause is ``__cause__``."""

    def __init__(self, record: PhaseData, cause: BaseException):
        super().__init__(describe(cause))
        self.record = record
        self.cause = cause


def describe(exc: BaseException) -> str:
    """One line naming an exception: its message, or its type when it has none."""
    text = str(exc).strip().splitlines()
    return text[0] if text and text[0] else type(exc).__name__


class ClosedLoop:
    """Runs phases of a backend coupled to a world (both by their protocols)."""

    def __init__(self, backend, world, encoder: Encoder, perception: Perception,
                 controller: AvoidanceController, plastic_labels: list[str], localiser=None):
        self.backend = backend
        self.localiser = localiser  # None: the grid neurons read the odometry
        self.world = world
        self.encoder = encoder
        self.perception = perception
        self.controller = controller
        self.T = world.control_period_s
        if not is_multiple(self.T, backend.dt_s):
            raise ValueError(f"control period {self.T} s is not a whole number of neural steps "
                             f"dt = {backend.dt_s} s")
        self.names = tuple(backend.names)
        self.colors = perception.colors
        self.plastic_labels = list(plastic_labels)
        self._fields = tick_fields(self.colors)
        self._phase: _PhaseState | None = None

    def run_phase(self, name: str, duration_s: float, *, world_seed: int, rng: np.random.Generator,
                  world_options: dict | None = None, weights: np.ndarray | None = None,
                  learning: bool = False, vibration_on: bool = True, progress=None,
                  stop=None, known_start=None, record_sensors: bool = False,
                  respond_to: tuple[str, ...] | None = None, unbound: tuple[int, ...] = (),
                  live=None, map_transform=None) -> PhaseData:
        """Reset the world and the backend, then run ``duration_s`` of closed loop.

        ``known_start`` is the start pose the localiser is told (``None``: it must find
        the robot from the landmarks, a random start).
        ``weights`` (spec order) start the phase, the circuit file's by default;
        ``learning`` switches plasticity on; ``vibration_on = False`` silences the
        vibration inputs; ``rng`` draws the behaviour's randomness; ``respond_to`` names
        the causes whose motion spikes start an avoidance (every cause when ``None``:
        :func:`snn_rat.control.behaviour.step`); ``unbound``: the neurons (spec indices)
        whose spikes the controller does not see in this phase, though they are recorded
        and their synapses learn (a restrained, Pavlovian training); ``map_transform`` (a
        :class:`~snn_rat.interface.encoder.MapTransform`, a context's) realigns the map the
        grid inputs read the pose through (``None``: the pose as it is).

        ``stop`` (a callable, e.g. :class:`~snn_rat.core.signals.StopRequest`) is polled at
        every tick: when it returns true at tick ``k`` the phase ends there, holding ticks
        ``0 .. k-1`` (the same as the first ``k`` ticks of the uninterrupted phase), and
        :class:`Interrupted` is raised with the record.  An exception inside the phase
        raises :class:`PhaseFailed` with the ticks recorded before it.

        ``live`` (a :class:`snn_rat.export.live.LiveStream`) is shown every tick as it is
        recorded; it only reads, so the phase is the same with or without it.
        """
        n = int(round(duration_s / self.T))
        self._phase = self._start(name, n, world_seed, rng, world_options, weights, learning, vibration_on,
                                  progress, known_start)
        self._phase.stop = stop
        self._phase.respond_to = respond_to
        self._phase.unbound = np.asarray(unbound, dtype=np.int64)
        self._phase.map_transform = map_transform
        self._phase.live = live
        if live is not None:
            live.phase_start(name, duration_s, self.names, self.plastic_labels,
                             bumpers=(world_options or {}).get("bumpers", True), vibration=vibration_on,
                             plasticity=learning)
        self._phase.sensors = SensorRecorder() if record_sensors else None
        failure: BaseException | None = None
        hard = False
        try:
            self.backend.run(n * self.T, self._tick, self.T)
        except KeyboardInterrupt:
            hard = True
        except Exception as exc:  # noqa: BLE001 - every failure ends the phase the same way
            failure = exc
        ps = self._phase
        self._phase = None
        failure = self._settle(ps, hard, failure)
        complete = ps.k == n and not (ps.stopped or hard or failure)
        rec = self._record(ps, complete)
        if failure is not None:
            raise PhaseFailed(rec, failure) from failure
        if not complete:
            raise Interrupted(rec, signum=getattr(stop, "signum", None), hard=hard)
        return rec

    def _start(self, name, n, world_seed, rng, world_options, weights, learning, vibration_on, progress,
               known_start) -> "_PhaseState":
        """Reset the backend, perception, world and localiser for a phase of ``n`` ticks and
        return its state, with every record array allocated."""
        self.backend.reset(weights=weights, learning=learning)
        self.perception.reset()
        obs0 = self.world.reset(world_seed, world_options)
        if self.localiser is not None:
            self.localiser.reset(known_start)
        n_imu = n * ratio(self.T, self.world.sensor_periods["imu"]) + 16
        return _PhaseState(
            name=name, n=n, obs=obs0, rng=rng, vibration_on=vibration_on,
            ticks={f: np.zeros(n) for f in self._fields},
            weights=np.zeros((n, len(self.plastic_labels))),
            counts=np.zeros((n, len(self.names)), dtype=np.int16),
            rates=np.zeros((n, len(self.names)), dtype=np.float32),
            imu_t=np.zeros(n_imu), imu_v=np.zeros(n_imu),
            progress=progress, wall0=time.perf_counter())

    def _settle(self, ps: "_PhaseState", hard: bool, failure: BaseException | None) -> BaseException | None:
        """After the backend's run: collect the world's last step (its IMU samples end a
        whole phase's record) and the last tick's spikes; returns the phase's failure."""
        last = None
        if ps.pending:
            try:
                last, _ = self.world.result()  # the step of the last tick; keeps the world's pipe in step
                if ps.k == ps.n and not (ps.stopped or hard or failure):
                    ps.keep_imu(last)
                    if ps.sensors is not None:
                        ps.sensors.add_imu(last)
                else:
                    last = None
            except Exception as exc:  # noqa: BLE001
                failure = failure or exc
            ps.pending = False
        if not hard and ps.n_counted < ps.k:
            ps.counts[ps.k - 1] = self.backend.take_spike_counts()  # the spikes of the last tick
        if ps.live is not None:
            ps.live.phase_end(ps.counts[ps.k - 1] if ps.k and not hard else None, last)
        return failure

    def _record(self, ps: "_PhaseState", complete: bool) -> PhaseData:
        """The phase's record: ticks ``0 .. k-1`` and the spikes before ``t_k``."""
        k = ps.k
        spikes = self.backend.last_spikes
        imu_t, imu_v, events = ps.imu_t[:ps.n_imu], ps.imu_v[:ps.n_imu], ps.events
        keep = slice(None)
        if not complete:  # a tick that failed half way leaves nothing behind
            keep = spikes.t < k * self.T - 0.5 * self.backend.dt_s
            imu_keep = imu_t < (k - 1) * self.T + 0.5 * self.world.sensor_periods["imu"]  # obs_0 .. obs_{k-1}
            imu_t, imu_v = imu_t[imu_keep], imu_v[imu_keep]
            events = [ev for ev in events if ev["t"] < (k - 0.5) * self.T]
        sensors = {}
        if ps.sensors is not None:
            sensors = ps.sensors.arrays(t_end=None if complete else (k - 0.5) * self.T, n_imu=len(imu_t))
        wall = time.perf_counter() - ps.wall0
        ticks = {f: v[:k] for f, v in ps.ticks.items()}
        ticks["plastic_weights"] = ps.weights[:k]
        ticks["counts"] = ps.counts[:k]
        ticks["rates"] = ps.rates[:k]
        timing = dict(ps.timing)
        timing["total"] = wall
        return PhaseData(name=ps.name, ticks=ticks, imu_t=imu_t, imu_vibration=imu_v,
                         spike_i=spikes.i[keep], spike_t=spikes.t[keep], events=events, wall_s=wall,
                         timing=timing, complete=complete, names=self.names,
                         plastic_labels=tuple(self.plastic_labels), colors=self.colors, period_s=self.T,
                         sensors=sensors, plastic_end=np.array(self.backend.plastic_weights(), dtype=float))

    # ------------------------------------------------------------------ the tick

    def _tick(self, t_s: float) -> None:
        ps = self._phase
        k = ps.k
        if k >= ps.n or ps.stopped:
            return
        if ps.stop is not None and ps.stop():
            self._stop_at(ps, k)
            return
        clock = time.perf_counter
        c0 = clock()
        if k > 0:
            ps.obs = self.world.result()
            ps.pending = False
        obs, info = ps.obs
        c1 = clock()
        counts = self.backend.take_spike_counts()
        if k > 0:
            ps.counts[k - 1] = counts  # spikes of [t_{k-1}, t_k), produced by tick k-1's drives
            ps.n_counted = k
        percept = self.perception(obs)
        odom = obs.odom_pose
        cl0 = clock()
        if self.localiser is not None:
            pose = self.localiser.update(obs, percept.colors)
            localised = self.localiser.localised
        else:
            pose, localised = odom, True
        t_loc = clock() - cl0
        ps.timing["localise"] = ps.timing.get("localise", 0.0) + t_loc
        plastic_w = self.backend.plastic_weights()
        state, left, right, event = self.controller.step(ps.state, ps.heeded(counts), percept.colors, percept.wall,
                                                         self.T, ps.rng, orient=not localised,
                                                         plastic_weights=plastic_w, respond_to=ps.respond_to,
                                                         pose=(pose.x, pose.y, pose.yaw) if localised else None)
        ps.state = state
        # only the command waits on the observation: a world in its own process steps under
        # it while this one codes the drives of the coming neural steps and records the tick
        c2 = clock()
        self.world.start_step(left, right)
        ps.pending = True
        c3 = clock()
        fractions = {c: b.fraction for c, b in percept.colors.items()}
        seen = dict(fractions)  # and each hemifield's, for inputs that read half the frame
        for c, b in percept.colors.items():
            seen[f"{c}/left"], seen[f"{c}/right"] = b.fraction_left, b.fraction_right
        rates = self.encoder.rates((pose.x, pose.y), obs.imu.peak, seen, vibration_on=ps.vibration_on,
                                   map_transform=ps.map_transform)
        self.backend.set_drives(self.encoder.drives(rates))
        c4 = clock()
        self._keep_tick(ps, k, obs, info, pose, localised, left, right, percept, plastic_w, state, rates)
        if event is not None:
            self._keep_event(ps, k, obs, info, event, fractions)
        ps.k = k + 1
        c5 = clock()
        tm = ps.timing
        tm["world_wait"] = tm.get("world_wait", 0.0) + (c1 - c0) + (c3 - c2)
        tm["decode"] = tm.get("decode", 0.0) + (c2 - c1) - t_loc
        tm["coding"] = tm.get("coding", 0.0) + (c4 - c3)
        tm["recording"] = tm.get("recording", 0.0) + (c5 - c4)
        self._show(ps, k, obs, counts, event)

    def _show(self, ps: "_PhaseState", k: int, obs, counts, event) -> None:
        """After tick ``k`` is recorded: the live stream's view of it, and the progress."""
        if ps.live is not None:
            ps.live.tick(k, obs, ps.ticks, ps.weights[k], counts if k else None, ps.sensors,
                         ps.events[-1] if event is not None else None)
        if ps.progress is not None and (k + 1) % 20 == 0:
            ps.progress(ps.name, (k + 1) * self.T, ps.n * self.T, time.perf_counter() - ps.wall0)

    def _stop_at(self, ps: "_PhaseState", k: int) -> None:
        """A stop request at tick ``k``: keep the spikes of tick ``k - 1`` (before the step
        that still runs after ``stop()``) and end the backend's run."""
        if k > 0:
            ps.counts[k - 1] = self.backend.take_spike_counts()
            ps.n_counted = k
        ps.stopped = True
        self.backend.stop()

    def _keep_tick(self, ps: "_PhaseState", k: int, obs, info, pose, localised: bool, left: float, right: float,
                   percept, plastic_w, state, rates) -> None:
        """Write tick ``k`` into the phase's record: true, odometry and estimated pose, the
        command, the percept, contacts, weights, mode, rates and the observation's IMU
        samples (and sensors, when recorded)."""
        tp, odom = info.true_pose, obs.odom_pose
        rec = ps.ticks
        rec["t"][k] = obs.t
        rec["x"][k], rec["y"][k], rec["yaw"][k] = tp.x, tp.y, tp.yaw
        rec["odom_x"][k], rec["odom_y"][k], rec["odom_yaw"][k] = odom.x, odom.y, odom.yaw
        rec["pose_x"][k], rec["pose_y"][k], rec["pose_yaw"][k] = pose.x, pose.y, pose.yaw
        rec["localised"][k] = localised
        rec["left"][k], rec["right"][k] = left, right
        rec["vibration_peak"][k] = obs.imu.peak
        for c, blob in percept.colors.items():
            rec[f"{c}_fraction"][k] = blob.fraction
            rec[f"{c}_bearing"][k] = blob.bearing_rad if blob.fraction > 0 else np.nan
        rec["bumper_contact"][k] = info.bumper_contact
        rec["wall_contact"][k] = info.wall_contact
        ps.weights[k] = plastic_w
        rec["mode"][k] = MODE_CODE[state.mode]
        rec["front_range"][k] = percept.wall[0]
        rec["tilt"][k] = info.tilt_rad
        ps.rates[k] = rates
        ps.keep_imu(obs)
        if ps.sensors is not None:
            ps.sensors.add(obs)

    @staticmethod
    def _keep_event(ps: "_PhaseState", k: int, obs, info, event, fractions: dict) -> None:
        """An avoidance started at tick ``k``: its cause, true pose, motion spikes, the
        vibration of the tick before and the colour fractions."""
        tp = info.true_pose
        ev = {"phase": ps.name, "t": obs.t, "cause": event.cause, "x": tp.x, "y": tp.y,
              "yaw": tp.yaw, "motion_spikes": event.motion_spikes,
              "vibration_peak": float(ps.ticks["vibration_peak"][k - 1]) if k else 0.0}
        ev.update({f"{c}_fraction": f for c, f in fractions.items()})
        ps.events.append(ev)

    def close(self) -> None:
        self.world.close()


@dataclass
class _PhaseState:
    name: str
    n: int
    obs: tuple
    rng: np.random.Generator
    vibration_on: bool
    ticks: dict
    weights: np.ndarray
    counts: np.ndarray
    rates: np.ndarray
    imu_t: np.ndarray
    imu_v: np.ndarray
    progress: object
    wall0: float
    k: int = 0
    n_imu: int = 0
    pending: bool = False
    stop: object = None
    respond_to: tuple[str, ...] | None = None
    unbound: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    live: object = None  # the live stream (snn_rat.export.live.LiveStream), if any
    map_transform: object = None  # the context's realigned map the grid inputs read (MapTransform), if any
    stopped: bool = False
    n_counted: int = 0   # rows of ``counts`` filled
    sensors: SensorRecorder | None = None
    state: bh.BehaviourState = field(default_factory=bh.BehaviourState)
    events: list = field(default_factory=list)
    timing: dict = field(default_factory=dict)

    def heeded(self, counts: np.ndarray) -> np.ndarray:
        """The counts the controller sees: the unbound neurons' at 0 (they are recorded,
        and their synapses learn, but the robot does not act on them)."""
        if not self.unbound.size:
            return counts
        seen = np.array(counts, copy=True)
        seen[self.unbound] = 0
        return seen

    def keep_imu(self, obs) -> None:
        """Append the IMU samples of ``obs`` to the phase's record."""
        m = len(obs.imu.t)
        self.imu_t[self.n_imu:self.n_imu + m] = obs.imu.t
        self.imu_v[self.n_imu:self.n_imu + m] = obs.imu.vibration
        self.n_imu += m
