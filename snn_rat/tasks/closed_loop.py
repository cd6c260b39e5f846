"""The closed-loop protocol (``kind = "closed_loop"``; ``"associative_learning"`` is its
earlier name): phases of the circuit driving the robot, one after another.

Each phase starts the robot at the arena's start pose and says which props stand
(``bumpers``), whether the vibration inputs are on, whether plasticity is on, and which
weights it starts from: ``initial`` (the circuit file's) or ``learned`` (where the last
phase that learned left them, with the synapses its ``lesion`` names back at their
initial weights), optionally quantised to ``weight_bits`` as a chip stores them.  A phase
may start at a random pose (``start``), turn the cue arcs (``cue_offset_deg``) or paint
them white from ``cue_off_after_s`` on, from when its measures count.  Phases sharing a ``streams`` name draw the same noise.  The paper's experiment
(``experiments/associative_learning.toml``) is training, test and control; the paper's
avoidance figure is one phase with bumpers and no learning.

The task owns the zone metric (entries into the arena's red zone, computed from the true
pose after each phase) and the summary; the loop (:mod:`snn_rat.loop`) owns the tick.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace

import numpy as np

from ..analysis.behaviour import distance_to_arc, first_scored_onset_s, onsets, zone_entries
from ..analysis.localisation import error_summary, pose_errors
from ..backends import BACKENDS, FROM_NIR, FixedPointFormat
from ..control.behaviour import BehaviourSpec, check_causes
from ..interface.encoder import place_grid_inputs
from ..model.quantize import MAX_BITS, MIN_BITS
from ..perception.localisation import MODES as LOCALISATION_MODES
from ..perception.localisation import LocaliserSpec
from ..core import seeding
from ..core.config import ConfigError, to_dict
from ..core.timebase import is_multiple
from ..results import store
from ..results.schema import SENSOR_STREAMS, Stream, streams_for
from ..worlds import WORLDS
from .base import Task, load_world_files

KINDS = ("closed_loop", "associative_learning")
STARTS = ("arena", "random")
START_MARGIN_M = 0.3  # a random start lies this far inside the wall, outside the red zone
FILES = ("arena", "robot", "circuit", "bindings")
ZONE_STREAM = Stream("in_zone", "bool", "tick", "the true position lies in the arena's red zone")
BLUE_ZONE_STREAM = Stream("in_blue_zone", "bool", "tick", "the true position lies in the arena's blue zone")


@dataclass(frozen=True)
class PhaseSpec:
    """One phase of a protocol.  ``weight``: ``initial`` (the circuit file's) or
    ``learned`` (the plastic weights at the end of the last phase that learned)."""

    duration_s: float
    bumpers: bool = True
    vibration: bool = True
    plasticity: bool = True
    weight: str = "initial"
    weight_bits: int = 0  # > 0: weights quantised as a chip stores them (snn_rat.model.quantize)
    streams: str = ""     # name of the phase's random streams (world, behaviour); the phase's own by default
    start: str = "arena"  # "arena": the arena's start pose, told to the localiser; "random": neither told
    cue_offset_deg: float = 0.0  # every coloured arc rotated by this (deg, counter-clockwise)
    cue_off_after_s: float | None = None  # the arcs turn white at this time; the phase's measures count from then
    lesion: tuple[str, ...] = ()  # "PRE->POST" (neuron or population names): those plastic synapses start at their initial weights
    respond_to: tuple[str, ...] | None = None  # the causes whose motion spikes start an avoidance; every cause when unset

    @property
    def scored_from_s(self) -> float:
        """Where the phase's measures start (s into the phase)."""
        return self.cue_off_after_s or 0.0

    def validate(self, check) -> None:
        check.positive(self, "duration_s")
        if self.cue_off_after_s is not None:
            check.that(0 <= self.cue_off_after_s < self.duration_s, "cue_off_after_s",
                       f"must be >= 0 and < duration_s={self.duration_s} (got {self.cue_off_after_s})")
        for i, item in enumerate(self.lesion):
            check.that(item.count("->") == 1 and all(item.split("->")), f"lesion[{i}]",
                       f"must be 'PRE->POST', neuron or population names (got {item!r})")
        check.that(not self.lesion or self.weight == "learned", "lesion",
                   f"puts learned synapses back at their initial weights, so it needs weight = 'learned' "
                   f"(got weight = {self.weight!r})")
        if self.respond_to is not None:
            check_causes(check, "respond_to", self.respond_to)
        check.that(self.start in STARTS, "start", f"must be one of {STARTS} (got {self.start!r})")
        check.that(self.weight_bits == 0 or MIN_BITS <= self.weight_bits <= MAX_BITS, "weight_bits",
                   f"must be 0 (float) or {MIN_BITS}-{MAX_BITS} (got {self.weight_bits})")
        check.that(self.weight in ("initial", "learned"), "weight",
                   f"must be 'initial' or 'learned' (got {self.weight!r})")


def _default_phases() -> dict[str, PhaseSpec]:
    return {"training": PhaseSpec(360.0, bumpers=True, vibration=True, plasticity=True, weight="initial"),
            "test": PhaseSpec(180.0, bumpers=False, vibration=False, plasticity=False, weight="learned"),
            "control": PhaseSpec(180.0, bumpers=False, vibration=False, plasticity=False, weight="initial")}


@dataclass(frozen=True)
class ClosedLoopExperiment:
    kind: str
    name: str = "associative_learning"
    description: str = ""
    seed: int = 0
    arena: str = "open_field"
    robot: str = "rat_bot"
    world: str = "pybullet"            # the world engine (snn_rat.worlds.WORLDS)
    circuit: str = "associative"
    bindings: str = "associative"      # experiments/bindings/<name>.toml: sensors -> neurons -> actuators
    # the neural simulator (snn_rat.backends.BACKENDS): "brian2" (float), "fixed_point" (chip
    # integers, from NIR) or "loihi2" (Lava's fixed-point arithmetic, from NIR; also
    # "fixed_point" with fixed_point.preset = "loihi2")
    circuit_backend: str = "brian2"
    fixed_point: FixedPointFormat = field(default_factory=FixedPointFormat)  # its format, for "fixed_point"
    set: tuple[str, ...] = ()          # overrides of the arena, robot, circuit and bindings files
    dt_s: float | None = None          # neural time step; the circuit file's by default
    parallel: bool = True              # the world in its own process
    gui: bool = False
    phases: dict[str, PhaseSpec] = field(default_factory=_default_phases)
    behaviour: BehaviourSpec = field(default_factory=BehaviourSpec)
    localisation: str = "landmarks"    # what the grid neurons read: the landmark-corrected estimate, or "odometry"
    localiser: LocaliserSpec = field(default_factory=LocaliserSpec)
    record_sensors: bool = True        # keep every LiDAR scan, camera frame (JPEG) and IMU sample

    def validate(self, check) -> None:
        check.that(self.kind in KINDS, "kind", f"must be one of {KINDS} for this experiment")
        check.that(self.localisation in LOCALISATION_MODES, "localisation",
                   f"must be one of {LOCALISATION_MODES} (got {self.localisation!r})")
        check.that(self.seed >= 0, "seed", f"must be >= 0 (got {self.seed})")
        check.that(self.world in WORLDS, "world", f"must be one of {tuple(sorted(WORLDS))} (got {self.world!r})")
        check.that(self.circuit_backend in BACKENDS, "circuit_backend",
                   f"must be one of {tuple(sorted(BACKENDS))} (got {self.circuit_backend!r})")
        check.that(self.circuit_backend != "loihi2" or self.fixed_point.preset == "loihi2"
                   or self.fixed_point == FixedPointFormat(), "fixed_point",
                   "sets widths the loihi2 backend does not use (Lava's are fixed): remove them")
        check.that(self.fixed_point.preset == "custom" or self.circuit_backend in FROM_NIR,
                   "fixed_point.preset", f"= {self.fixed_point.preset!r} needs circuit_backend = \"fixed_point\" "
                   f"(got {self.circuit_backend!r})")
        check.that(len(self.phases) > 0, "phases", "must define at least one phase")
        if self.dt_s is not None:
            check.that(self.dt_s > 0, "dt_s", f"must be > 0 (got {self.dt_s})")
        learned = False
        for name, p in self.phases.items():
            check.that(not (p.weight == "learned" and not learned), f"phases.{name}.weight",
                       "is 'learned' but no earlier phase has plasticity = true")
            learned = learned or p.plasticity
        for i, item in enumerate(self.set):
            head = item.split("=", 1)[0].split(".")[0]
            check.that(head in FILES and "=" in item, f"set[{i}]",
                       f"must be '<file>.KEY=VALUE' with <file> one of {', '.join(FILES)} (got {item!r})")


@dataclass(frozen=True)
class Files:
    """The resolved files an experiment names."""

    arena: object
    robot: object
    urdf: object
    circuit: object
    bindings: object


def resolve_files(exp: ClosedLoopExperiment, overrides: tuple[str, ...] = ()) -> Files:
    """Load the arena, robot, circuit and bindings the experiment names, with its own
    ``set`` and then the command line's overrides applied; check that they fit together."""
    from ..model.circuit import load_circuit

    arena, robot, urdf, bindings = load_world_files(exp, overrides)
    circuit = load_circuit(exp.circuit, tuple(exp.set) + tuple(overrides))
    bindings.check_circuit(circuit, f"bindings {exp.bindings!r} with circuit {exp.circuit!r}")
    dt, key = (exp.dt_s, "dt_s") if exp.dt_s is not None else (circuit.dt_s, "circuit.dt_s")
    if not is_multiple(robot.physics.control_period_s, dt):
        raise ConfigError("experiment", key, f"must divide the control period "
                          f"{robot.physics.control_period_s} s into whole steps (got {dt})")
    if exp.behaviour.backup_speed_m_s > robot.max_wheel_speed_m_s:
        raise ConfigError("experiment", "behaviour.backup_speed_m_s",
                          f"must not exceed robot.max_wheel_speed_m_s={robot.max_wheel_speed_m_s}")
    for name, p in exp.phases.items():
        if p.cue_off_after_s is not None and not is_multiple(p.cue_off_after_s, robot.camera.period_s):
            raise ConfigError("experiment", f"phases.{name}.cue_off_after_s",
                              f"must be a whole number of camera periods ({robot.camera.period_s} s), so that "
                              f"the frame taken then shows the white wall (got {p.cue_off_after_s})")
        for i, item in enumerate(p.lesion):
            if not lesioned(circuit, (item,)):
                raise ConfigError("experiment", f"phases.{name}.lesion[{i}]",
                                  f"{item!r} names no plastic synapse of circuit {circuit.name!r} "
                                  f"(plastic: {', '.join(circuit.plastic_labels())})")
    if exp.behaviour.place_turn == "away_from_memory" and not place_grid_inputs(circuit, bindings):
        raise ConfigError("experiment", "behaviour.place_turn",
                          f"'away_from_memory' turns away from the place fields' centres, and circuit "
                          f"{circuit.name!r} has no place neuron with grid inputs")
    files = Files(arena, robot, urdf, circuit, bindings)
    check_memory(exp, files)
    return files


def available_memory_bytes() -> int | None:
    """Memory the system can give now (``MemAvailable`` of ``/proc/meminfo``, else the
    physical memory), or ``None`` where neither can be read."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def _size(n: float) -> str:
    for unit in ("B", "KB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000.0


def check_memory(exp: ClosedLoopExperiment, files: Files, available: int | None = None) -> None:
    """Refuse, before any run folder exists, phases whose records would not fit in memory:
    every phase's record stays in memory until the run ends (:func:`record_bytes`); the
    error names the longest phase's ``duration_s`` and the memory it needs."""
    from ..results.schema import record_bytes, tick_fields

    period = files.robot.physics.control_period_s
    imu = max(1, int(round(period / files.robot.imu.period_s)))
    n_fields = len(tick_fields(files.bindings.colors())) + len(files.arena.zones())  # + the zone streams
    sensors = 0.0  # record_sensors: float32 ranges per scan, a JPEG (at most the raw frame) per frame, IMU rows
    if exp.record_sensors:
        r, cam = files.robot, files.robot.camera
        sensors = (4 * r.lidar.n_rays * period / r.lidar.period_s
                   + 3 * cam.width_px * cam.height_px * period / cam.period_s + 24 * imu)
    need = {name: record_bytes(int(round(p.duration_s / period)), n_fields, len(files.circuit.neurons),
                               len(files.circuit.plastic), imu)
            + int(sensors * round(p.duration_s / period))
            for name, p in exp.phases.items()}
    total = sum(need.values())
    available = available_memory_bytes() if available is None else available
    if available is not None and total > available:
        name = max(need, key=need.get)
        raise ConfigError("experiment", f"phases.{name}.duration_s",
                          f"= {exp.phases[name].duration_s:g} s would need {_size(need[name])} of memory for its "
                          f"record ({_size(total)} for every phase), more than the {_size(available)} "
                          f"available; shorten it")


def make_backend_for(exp: ClosedLoopExperiment, circuit, seed: int, tick_period_s: float, nir_path=None):
    """The experiment's neural backend for ``circuit``: Brian2 from the spec, or the
    ``fixed_point`` backend from the circuit's NIR file (written to ``nir_path``, a
    temporary file by default, and read back), its rounding stream seeded by ``seed``."""
    from ..backends import make_backend

    if exp.circuit_backend in FROM_NIR:
        from ..export.nir import roundtrip

        fmt = exp.fixed_point
        if exp.circuit_backend == "loihi2" and fmt.preset == "custom":
            fmt = replace(fmt, preset="loihi2")
        return make_backend(exp.circuit_backend, circuit, dt_s=exp.dt_s, tick_period_s=tick_period_s,
                            graph=roundtrip(circuit, nir_path), fmt=fmt, seed=seed)
    return make_backend(exp.circuit_backend, circuit, dt_s=exp.dt_s, tick_period_s=tick_period_s)


def make_loop(exp: ClosedLoopExperiment, seed: int = 0, overrides: tuple[str, ...] = (),
              parallel: bool | None = None, files: Files | None = None, nir_path=None):
    """The closed loop of an experiment: its backend, world, encoder, perception and
    controller.  Returns ``(loop, files)``.  ``nir_path``: where the ``fixed_point``
    backend's NIR file goes (the run folder's ``circuit.nir``)."""
    from ..control.avoidance import AvoidanceController
    from ..interface.encoder import Encoder, place_field_centres
    from ..loop import ClosedLoop
    from ..perception.localisation import ArenaMap, Localiser
    from ..perception.percept import Perception
    from ..worlds import make_world
    from ..worlds.spec import link_offset_m

    f = files or resolve_files(exp, overrides)
    circuit, bindings = f.circuit, f.bindings
    T = f.robot.physics.control_period_s
    world = make_world(exp.world, f.arena, f.robot, f.urdf, parallel=exp.parallel if parallel is None else parallel,
                       gui=exp.gui)
    try:
        backend = make_backend_for(exp, circuit, seed, T, nir_path)
        cause_idx = {c: tuple(circuit.index(k) for k in bindings.of_channel(c)) for c in ("vibration", "color")}
        cause_idx["place"] = tuple(i for i, nrn in enumerate(circuit.neurons) if nrn.group == "place")
        encoder = Encoder.from_bindings(circuit, bindings, dt_s=backend.dt_s)
        centres = (place_field_centres(circuit, bindings, encoder, f.arena.radius_m)
                   if exp.behaviour.place_turn == "away_from_memory" else ())
        controller = AvoidanceController.for_circuit(
            circuit, bindings.actuator("avoidance"), cause_idx, spec=exp.behaviour,
            cruise_m_s=f.robot.cruise_speed_m_s, wheel_separation_m=f.robot.wheel_separation_m,
            place_centres=centres)
        localiser = Localiser(exp.localiser, ArenaMap.from_arena(f.arena),
                              link_offset_m(f.urdf, f.robot.camera.link)[:2], mode=exp.localisation)
        loop = ClosedLoop(backend, world, encoder,
                          Perception(bindings.colors(), exp.behaviour.wall_sector_deg), controller,
                          circuit.plastic_labels(), localiser=localiser)
    except BaseException:
        world.close()
        raise
    return loop, f


def lesioned(circuit, lesion: tuple[str, ...]) -> list[int]:
    """Spec indices of the plastic synapses that ``lesion`` names: ``"PRE->POST"`` with each
    side a neuron's name or a population's (``place->motion``: every place neuron's)."""
    def match(name: str, key: str) -> bool:
        return key == name or key == circuit.neurons[circuit.index(name)].group

    out = []
    for k in circuit.plastic_indices():
        syn = circuit.synapses[k]
        for item in lesion:
            pre, post = item.split("->")
            if match(syn.pre, pre.strip()) and match(syn.post, post.strip()):
                out.append(k)
                break
    return out


def phase_weights(phase: PhaseSpec, circuit, learned: np.ndarray | None) -> np.ndarray | None:
    """The weights a phase starts from (``None``: the circuit file's): the learned ones for
    ``weight = "learned"``, with the ``lesion``-ed synapses back at their initial weights."""
    weights = None
    if phase.weight == "learned":
        if learned is None:
            raise ValueError("the phase wants the learned weights, but no earlier phase learned")
        weights = np.array(learned, dtype=float)
        init = circuit.initial_weights()
        for k in lesioned(circuit, phase.lesion):
            weights[k] = init[k]
    if phase.weight_bits:
        from ..model.quantize import quantize_spec_weights

        base = weights if weights is not None else np.array(circuit.initial_weights())
        weights = quantize_spec_weights(circuit, base, phase.weight_bits)
    return weights


def run_phase(loop, files: Files, name: str, phase: PhaseSpec, seed: int, learned: np.ndarray | None = None,
              progress=None, stop=None, record_sensors: bool = False):
    """Run one phase on ``loop`` and add the task's zone stream; returns its
    :class:`~snn_rat.results.schema.PhaseData`.  ``loop.Interrupted`` and
    ``loop.PhaseFailed`` carry the partial record, with the zone stream added."""
    from ..loop import Interrupted, PhaseFailed

    streams = phase.streams or name  # phases sharing a stream name meet the same noise
    options: dict = {"bumpers": phase.bumpers}
    if phase.cue_offset_deg:
        options["cue_offset_deg"] = phase.cue_offset_deg
    if phase.cue_off_after_s is not None:
        options["cues_off_at_s"] = phase.cue_off_after_s
    if phase.start == "random":
        options["start"] = random_start(files.arena, seeding.rng(seed, f"start/{streams}"))
        known = None
    else:
        known = arena_start(files.arena)
    try:
        rec = loop.run_phase(name, phase.duration_s, world_seed=seeding.int_seed(seed, f"world/{streams}"),
                             rng=seeding.rng(seed, f"behaviour/{streams}"), world_options=options,
                             weights=phase_weights(phase, files.circuit, learned),
                             learning=phase.plasticity, vibration_on=phase.vibration, progress=progress,
                             stop=stop, known_start=known, record_sensors=record_sensors,
                             respond_to=phase.respond_to)
    except (Interrupted, PhaseFailed) as cut:
        _add_zone(cut.record, files.arena)
        raise
    _add_zone(rec, files.arena)
    return rec


def arena_start(arena):
    """The arena file's start pose."""
    from ..worlds.observation import Pose

    return Pose(arena.start.x_m, arena.start.y_m, math.radians(arena.start.yaw_deg))


def random_start(arena, rng: np.random.Generator):
    """A pose drawn uniformly over the floor at least :data:`START_MARGIN_M` inside the
    wall and outside the red zone, heading uniform."""
    from ..worlds.observation import Pose

    r_max = arena.radius_m - START_MARGIN_M
    while True:
        r, a = r_max * math.sqrt(rng.random()), 2 * math.pi * rng.random()
        x, y = r * math.cos(a), r * math.sin(a)
        if not arena.in_zone(x, y):
            return Pose(x, y, float(2 * math.pi * rng.random() - math.pi))


def _add_zone(rec, arena) -> None:
    tk = rec.ticks
    tk["in_zone"] = np.array([arena.in_zone(x, y) for x, y in zip(tk["x"], tk["y"])], dtype=float)
    if arena.blue_zone is not None:
        tk["in_blue_zone"] = np.array([arena.in_zone(x, y, "blue_zone") for x, y in zip(tk["x"], tk["y"])],
                                      dtype=float)


def run(exp: ClosedLoopExperiment, seed: int, run_dir, progress=None, overrides: tuple[str, ...] = (),
        stop=None, files: Files | None = None) -> None:
    """Run every phase into ``run_dir``: ``phase_<name>.npz`` per phase, ``events.json``,
    ``schema.json``, ``summary.json``, ``timing.json``; the resolved files go into
    ``config.json``.  ``files``: the files the experiment names as :func:`resolve_files`
    loaded them (read again from ``overrides`` when not given).

    A phase cut by ``stop`` or by a failure is saved as far as it ran (marked incomplete,
    with the summary of what exists) and the exception is raised again; no later phase
    starts.  A hard interrupt (a second Ctrl-C) saves nothing more.
    """
    from ..loop import Interrupted, PhaseFailed

    nir_path = run_dir / "circuit.nir" if exp.circuit_backend in FROM_NIR else None
    loop, f = make_loop(exp, seed, overrides, files=files, nir_path=nir_path)
    records, events, learned = [], [], None
    try:
        cfg = store.read_json(run_dir / "config.json")
        cfg.update(arena=to_dict(f.arena), robot=to_dict(f.robot), urdf=str(f.urdf), circuit=to_dict(f.circuit),
                   bindings=to_dict(f.bindings))
        store.write_json(run_dir / "config.json", cfg)
        extra = ((ZONE_STREAM,) + ((BLUE_ZONE_STREAM,) if f.arena.blue_zone is not None else ())
                 + (SENSOR_STREAMS if exp.record_sensors else ()))
        store.write_json(run_dir / "schema.json", {"streams": streams_for(f.bindings.colors(), extra)})
        for name, phase in exp.phases.items():
            if stop is not None and stop():
                raise Interrupted(None, signum=getattr(stop, "signum", None), before=name)
            try:
                rec = run_phase(loop, f, name, phase, seed, learned, progress, stop, exp.record_sensors)
            except Interrupted as cut:
                if not cut.hard:
                    _save(run_dir, cut.record, records, events, f, exp)
                raise
            except PhaseFailed as cut:
                try:
                    _save(run_dir, cut.record, records, events, f, exp)
                except OSError as exc:
                    cut.add_note(f"the partial phase {name!r} was not saved: {exc}")
                raise
            if phase.plasticity:
                learned = loop.backend.weights()
            records.append(rec)
            _save(run_dir, rec, records[:-1], events, f, exp, summary=False)
    finally:
        loop.close()
    store.write_json(run_dir / "summary.json", summarize(records, f.arena, exp))


def _save(run_dir, rec, before: list, events: list, f: Files, exp, summary: bool = True) -> None:
    """Save one phase: its arrays, the events so far, its wall-clock timing and (for a
    phase cut short) the summary of every phase saved."""
    store.write_arrays(run_dir / f"phase_{rec.name}.npz", rec.arrays())
    events.extend(rec.events)
    store.write_json(run_dir / "events.json", events)
    timing = store.read_json(run_dir / "timing.json") if (run_dir / "timing.json").exists() else {}
    timing[rec.name] = {"wall_s": rec.wall_s, **rec.timing}
    store.write_json(run_dir / "timing.json", timing)
    if summary:
        store.write_json(run_dir / "summary.json", summarize(before + [rec], f.arena, exp))


# --------------------------------------------------------------------------- metrics


def summarize(records: list, arena, exp: ClosedLoopExperiment) -> dict:
    """The metrics of ``summary.json``: per phase, and at the top level the weights of the
    first phase that learned and the zone and colour measures of every phase that did not."""
    out: dict = {"phases": {}, "real_time_factor": None}
    robot_s = wall_s = 0.0
    for rec in records:
        tk = rec.ticks
        t = tk["t"]
        dur = rec.duration_s
        robot_s += dur
        wall_s += rec.wall_s
        spec = exp.phases.get(rec.name)
        t0 = spec.scored_from_s if spec is not None else 0.0
        scored = t >= t0 - 1e-9
        ts = t[scored]
        first = first_scored_onset_s(t0, rec.period_s)
        events = [ev for ev in rec.events if ev["t"] >= first - 1e-9]
        causes = {"vibration": 0, "color": 0, "place": 0, "other": 0}
        for ev in events:
            causes[ev["cause"]] = causes.get(ev["cause"], 0) + 1
        bumps = onsets(tk["bumper_contact"])
        dist = distance_to_arc(tk["x"][scored], tk["y"][scored], arena) if len(ts) else np.array([np.inf])
        pw = tk["plastic_weights"]
        w = pw[:, 0] if pw.shape[1] else np.zeros(0)
        w_last = rec.plastic_end if len(rec.plastic_end) else (pw[-1] if len(pw) else np.zeros(0))
        pos_err, head_err = pose_errors(tk["x"], tk["y"], tk["yaw"], tk["pose_x"], tk["pose_y"], tk["pose_yaw"])
        in_red = tk["in_zone"].astype(bool)
        p = {"duration_s": dur, "complete": rec.complete, "scored_from_s": t0,
             "localisation": error_summary(pos_err, head_err),
             "avoidances": causes, "avoidances_total": len(events),
             "bumper_contacts": int(bumps.size),
             "red_zone_entries": entries_from(in_red, t, t0),
             "closest_to_red_wall_m": float(np.min(dist)),
             "weight_start": float(w[0]) if len(w) else None,
             "weight_end": float(w_last[0]) if len(w_last) else None,
             "plastic_weights_end": {lab: float(w_last[j]) for j, lab in enumerate(rec.plastic_labels)} if len(w_last) else {},
             "spikes": {n: int(np.sum(rec.spike_i == i)) for i, n in enumerate(rec.names)},
             "real_time_factor": dur / rec.wall_s if rec.wall_s > 0 else None,
             "wall_s": rec.wall_s}
        p["weights_end"] = p["plastic_weights_end"]
        first = [i for i in onsets(in_red) if i > 0 and t[i] >= t0 - 1e-9]
        p["time_to_first_red_zone_entry_s"] = float(t[first[0]] - t0) if first else max(0.0, float(dur - t0))
        p["first_red_zone_entry_censored"] = not first  # no entry: the time above is the phase's scored length
        if "in_blue_zone" in tk:
            p["blue_zone_entries"] = entries_from(tk["in_blue_zone"].astype(bool), t, t0)
        d_place = [arena.distance_to_zone(ev["x"], ev["y"]) for ev in events if ev["cause"] == "place"]
        p["place_onset_to_red_zone_m"] = float(np.median(d_place)) if d_place else None
        if len(pw) and spec is not None and spec.plasticity and spec.bumpers:
            until = bumps[0] + 1 if bumps.size else len(pw)  # rows recorded up to the tick that reports the first bump
            p["plastic_unchanged_until_first_bump"] = bool(np.array_equal(pw[:until], np.broadcast_to(pw[0], pw[:until].shape)))
        if dur > 0:
            third = dur / 3
            first = np.sum(t[bumps] < third) / (third / 60)
            last = np.sum(t[bumps] >= 2 * third) / (third / 60)
            p["bumper_contacts_per_min_first_third"] = float(first)
            p["bumper_contacts_per_min_last_third"] = float(last)
            if bumps.size:
                p["first_bumper_contact_s"] = float(t[bumps[0]])
                p["weight_before_first_contact"] = float(w[bumps[0]]) if len(w) else None
        out["phases"][rec.name] = p
    out["real_time_factor"] = robot_s / wall_s if wall_s > 0 else None
    out["place_cells"] = place_summary(records, arena, split_phases(to_dict(exp.phases))[1])
    if any(p.cue_offset_deg or p.start == "random" for p in exp.phases.values()):
        out["map_rotation_deg"] = map_rotations(records, arena)
    ph = out["phases"]
    learning, fixed = split_phases(to_dict(exp.phases))
    learning = [n for n in learning if n in ph]
    if learning:
        out["weight_start"] = ph[learning[0]]["weight_start"]
        out["weight_end"] = ph[learning[0]]["weight_end"]
    for name in fixed:
        if name in ph:
            out[f"{name}_red_zone_entries"] = ph[name]["red_zone_entries"]
            out[f"{name}_closest_to_red_wall_m"] = ph[name]["closest_to_red_wall_m"]
            out[f"{name}_color_avoidances"] = ph[name]["avoidances"]["color"]
            out[f"{name}_place_avoidances"] = ph[name]["avoidances"]["place"]
            if "blue_zone_entries" in ph[name]:
                out[f"{name}_blue_zone_entries"] = ph[name]["blue_zone_entries"]
    return out


def entries_from(in_zone: np.ndarray, t: np.ndarray, t0: float = 0.0) -> int:
    """Entries into a zone from ``t0`` on: crossings from outside to inside (re-entries
    within 1 s of leaving count once, :func:`~snn_rat.analysis.behaviour.zone_entries`); a
    robot already inside at the phase's first tick or at ``t0`` has not entered."""
    f = np.asarray(in_zone, dtype=bool).copy()
    k0 = int(np.searchsorted(t, t0 - 1e-9))
    if k0 >= len(f):
        return 0
    inside = f[k0]
    if inside:  # inside at t0: the stay that is under way is not an entry
        out = np.flatnonzero(~f[k0:])
        f[k0:k0 + (out[0] if out.size else len(f) - k0)] = False
    return zone_entries(f[k0:], t[k0:])


PLACE_BIN_M = 0.05         # rate maps of the place-cell measures: 5 cm bins, on the true pose,
PLACE_FIELD_SMOOTH_BINS = 1.0  # smoothed by a 5 cm Gaussian (spikes and occupancy apart), so that
                           # bins the robot never crossed do not split one field in two
PLACE_SMOOTH_BINS = 2.0    # the test-vs-control correlation smooths both maps by 10 cm


def _group(name: str) -> str:
    """A neuron's population by name: ``place_2`` -> ``place``."""
    return name.rsplit("_", 1)[0]


def _path_and_spikes(rec, name: str) -> tuple[np.ndarray, np.ndarray]:
    """A phase's true path, one position per tick, and the tick of each spike of ``name``."""
    from ..analysis import spike_ticks

    xy = np.stack([rec.ticks["x"], rec.ticks["y"]], axis=1)
    return xy, spike_ticks(rec.spike_t[rec.spike_i == rec.names.index(name)], rec.period_s, len(xy))


def place_summary(records: list, arena, fixed_phases: list[str]) -> dict:
    """Per place neuron, on its whole-run rate map (true pose, 5 cm bins, smoothed by one bin): the
    number of fields (level 0.2 of the peak, >= 4 bins), the share of its spikes inside
    the largest, the Skaggs information against 100 time-shift shuffles, the field's
    centre and its distance to the red zone's centre; and the correlation of its test and
    control maps (the first two phases without plasticity, smoothed by 2 bins)."""
    from ..analysis import map_correlation, place_cell_stats, rate_map, square_edges

    recs = [r for r in records if len(r.ticks["t"]) > 1]
    if not recs:
        return {}
    edges = square_edges(arena.radius_m, PLACE_BIN_M)
    zone = arena.zone_polygon()
    zc = np.mean(np.asarray(zone), axis=0) if zone else None
    fixed = [r for r in recs if r.name in fixed_phases][:2]
    out = {}
    for name in (n for n in recs[0].names if _group(n) == "place"):
        xys, ks, off, maps = [], [], 0, []
        for r in recs:
            xy, k = _path_and_spikes(r, name)
            xys.append(xy)
            ks.append(k + off)
            off += len(xy)
            if r in fixed:
                maps.append(rate_map(xy, r.period_s, edges, spikes_xy=xy[k], sigma_bins=PLACE_SMOOTH_BINS))
        st = place_cell_stats(np.concatenate(xys), recs[0].period_s, np.concatenate(ks), edges,
                              sigma_bins=PLACE_FIELD_SMOOTH_BINS, rng=seeding.rng(0, f"analysis/shuffle/{name}"))
        c = st.fields[0].centroid_m if st.fields else (math.nan, math.nan)
        out[name] = {"spikes": st.spikes, "fields": st.n_fields, "in_field_fraction": st.in_field_fraction,
                     "information_bits": st.information_bits, "shuffle_p95_bits": st.shuffle_p95_bits,
                     "field_centre_m": [float(c[0]), float(c[1])],
                     "field_area_m2": st.fields[0].area_m2 if st.fields else 0.0,
                     "to_red_zone_centre_m": float(math.hypot(c[0] - zc[0], c[1] - zc[1])) if zc is not None else None,
                     "test_control_r": map_correlation(*maps) if len(maps) == 2 else None}
    return out


ROTATION_BIN_M = 0.1       # the map-rotation fit: 10 cm bins smoothed by one bin
ROTATION_STEP_DEG = 5.0


def map_rotations(records: list, arena) -> dict:
    """For every phase after the first: the rotation (deg, counter-clockwise about the
    arena's centre, 5 deg steps) that best maps the first phase's grid and place rate maps
    (true pose) onto this phase's, for the population (mean correlation over neurons) and
    for each neuron."""
    from ..analysis import best_rotation, rate_map, square_edges

    recs = [r for r in records if len(r.ticks["t"]) > 1]
    if len(recs) < 2:
        return {}
    edges = square_edges(arena.radius_m, ROTATION_BIN_M)
    names = [n for n in recs[0].names if _group(n) in ("grid", "place")]

    def maps(r):
        out = []
        for n in names:
            xy, k = _path_and_spikes(r, n)
            out.append(rate_map(xy, r.period_s, edges, spikes_xy=xy[k], sigma_bins=1.0))
        return out

    ref = maps(recs[0])
    out = {}
    for r in recs[1:]:
        m = maps(r)
        pop, _ = best_rotation(ref, m, ROTATION_STEP_DEG)
        per = {n: best_rotation([a], [b], ROTATION_STEP_DEG)[0] for n, a, b in zip(names, ref, m)}
        out[r.name] = {"population": pop, "neurons": per}
    return out


def split_phases(phases: dict[str, dict]) -> tuple[list[str], list[str]]:
    """Names of the phases that learn and of those that do not, in order, from the
    experiment's resolved ``phases`` table."""
    learning = [n for n, p in phases.items() if p.get("plasticity")]
    return learning, [n for n in phases if n not in learning]


def summary_lines(run) -> list[str]:
    """What the command line prints after a run."""
    s = run.summary
    out = []
    if s.get("weight_start") is not None:
        first = split_phases(run.config.get("experiment", {}).get("phases", {}))[0][0]
        out.append(f"plastic weight {run.config['circuit']['plastic'][0]['pre']} -> "
                   f"{run.config['circuit']['plastic'][0]['post']}: {s['weight_start']:.3f} at the start of "
                   f"{first}, {s['weight_end']:.3f} at its end")
    for name, p in s.get("phases", {}).items():
        a = p["avoidances"]
        place = f", {a['place']} by place" if a.get("place") else ""
        blue = f", {p['blue_zone_entries']} blue-zone entries" if "blue_zone_entries" in p else ""
        since = f" (from {p['scored_from_s']:g} s, when the cues went off)" if p.get("scored_from_s") else ""
        out.append(f"{name}: {a['vibration']} avoidances by vibration, {a['color']} by colour{place}; "
                   f"{p['red_zone_entries']} red-zone entries{blue}, {p['bumper_contacts']} bumper contacts{since}")
    if s.get("real_time_factor"):
        out.append(f"{s['real_time_factor']:.1f}x real time")
    return out


def headline(config: dict) -> list[str]:
    """The outcomes the paper's claims rest on, as dotted summary keys: contacts per minute
    and the end weight of the first phase that learned; zone entries and colour
    avoidances of every phase that did not."""
    learn, fixed = split_phases(config.get("phases", {}))
    out = []
    if learn:
        p = f"phases.{learn[0]}."
        out += [p + "bumper_contacts_per_min_first_third", p + "bumper_contacts_per_min_last_third",
                p + "weight_end"]
    for ph in fixed:
        out += [f"phases.{ph}.red_zone_entries", f"phases.{ph}.avoidances.color", f"phases.{ph}.avoidances.place",
                f"phases.{ph}.blue_zone_entries", f"phases.{ph}.time_to_first_red_zone_entry_s"]
    return out


def pairs(config: dict) -> list[tuple[str, str]]:
    """Each phase without plasticity against the phase named ``control`` (same seed: same
    start, same exploration noise; only the weight differs)."""
    _, fixed = split_phases(config.get("phases", {}))
    return [(ph, "control") for ph in fixed if ph != "control"] if "control" in fixed else []


def sweep_figures(out, points, rows, stats, headline_keys) -> list:
    """Figures over a sweep's runs: :func:`snn_rat.sweeps.sweep` passes its folder, grid
    points, results rows, per-point statistics and headline keys."""
    from ..plots.sweep import save_sweep_figures

    return save_sweep_figures(out, points, rows, stats, headline_keys)


def figures(run):
    from ..plots.closed_loop import save_loop_figures

    return save_loop_figures(run)


TASK = Task(kind="closed_loop", config=ClosedLoopExperiment, run=run, figures=figures, files=FILES,
            check=resolve_files, summary_lines=summary_lines, headline=headline, pairs=pairs,
            sweep_figures=sweep_figures)
