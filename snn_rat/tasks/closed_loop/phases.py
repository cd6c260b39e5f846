"""Running the phases of a closed-loop experiment into a run folder: each phase's weights,
lesions and start pose, the phase itself, and what is saved when it ends or is cut."""

from __future__ import annotations

import math

import numpy as np

from ...core import seeding
from ...core.config import to_dict
from ...results import store
from ...results.schema import SENSOR_STREAMS, streams_for

from ...loop.assemble import Files

from .assemble import lesioned, make_loop
from .config import BLUE_ZONE_STREAM, START_MARGIN_M, ZONE_STREAM, ClosedLoopExperiment, ContextSpec, PhaseSpec
from .metrics import summarize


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
        from ...model.quantize import quantize_spec_weights

        base = weights if weights is not None else np.array(circuit.initial_weights())
        weights = quantize_spec_weights(circuit, base, phase.weight_bits)
    return weights


def world_options(phase: PhaseSpec, context: ContextSpec | None = None) -> dict:
    """The world's reset options for a phase (the worlds' ``RESET_OPTIONS``, less the
    start): its bumpers, its cue rotation and blackout, the colours of the arcs it shows
    (``cues``) and its context's floor."""
    options: dict = {"bumpers": phase.bumpers}
    if phase.cue_offset_deg:
        options["cue_offset_deg"] = phase.cue_offset_deg
    if phase.cue_off_after_s is not None:
        options["cues_off_at_s"] = phase.cue_off_after_s
    if phase.cues is not None:
        options["cues"] = list(phase.cues)
    if context is not None and context.floor_color is not None:
        options["floor_color"] = context.floor_color
    return options


def run_phase(loop, files: Files, name: str, phase: PhaseSpec, seed: int, learned: np.ndarray | None = None,
              progress=None, stop=None, record_sensors: bool = False, live=None, context: ContextSpec | None = None):
    """Run one phase on ``loop`` and add the task's zone stream; returns its
    :class:`~snn_rat.results.schema.PhaseData`.  ``loop.Interrupted`` and
    ``loop.PhaseFailed`` carry the partial record, with the zone stream added.  ``live``:
    the run's live stream, if any (:meth:`snn_rat.loop.ClosedLoop.run_phase`);
    ``context``: the phase's context (``[contexts.NAME]``), its floor and its map."""
    from ...loop import Interrupted, PhaseFailed

    streams = phase.streams or name  # phases sharing a stream name meet the same noise
    options = world_options(phase, context)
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
                             respond_to=phase.respond_to, live=live,
                             unbound=tuple(files.circuit.index(n) for n in phase.unbind),
                             map_transform=None if context is None else context.map_transform())
    except (Interrupted, PhaseFailed) as cut:
        _add_zone(cut.record, files.arena)
        raise
    _add_zone(rec, files.arena)
    return rec


def arena_start(arena):
    """The arena file's start pose."""
    from ...worlds.observation import Pose

    return Pose(arena.start.x_m, arena.start.y_m, math.radians(arena.start.yaw_deg))


def random_start(arena, rng: np.random.Generator):
    """A pose drawn uniformly over the floor at least :data:`START_MARGIN_M` inside the
    wall and outside the red zone, heading uniform."""
    from ...worlds.observation import Pose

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
        stop=None, files: Files | None = None, live=None) -> None:
    """Run every phase into ``run_dir``: ``phase_<name>.npz`` per phase, ``events.json``,
    ``schema.json``, ``summary.json``, ``timing.json``; the resolved files go into
    ``config.json``.  ``files``: the files the experiment names as :func:`resolve_files`
    loaded them (read again from ``overrides`` when not given).

    A phase cut by ``stop`` or by a failure is saved as far as it ran (marked incomplete,
    with the summary of what exists) and the exception is raised again; no later phase
    starts.  A hard interrupt (a second Ctrl-C) saves nothing more.  ``live`` (a
    :class:`snn_rat.export.live.LiveStream`) is shown the run as it goes, and changes
    nothing in it.
    """
    from ...loop import Interrupted, PhaseFailed

    loop, f = make_loop(exp, seed, overrides, files=files,
                        nir_path=run_dir / "circuit.nir")  # written by a backend built from NIR
    records, events, learned = [], [], None
    try:
        cfg = store.read_json(run_dir / "config.json")
        cfg.update(arena=to_dict(f.arena), robot=to_dict(f.robot), urdf=str(f.urdf), circuit=to_dict(f.circuit),
                   bindings=to_dict(f.bindings))
        store.write_json(run_dir / "config.json", cfg)
        if live is not None:
            live.begin(cfg)
        extra = ((ZONE_STREAM,) + ((BLUE_ZONE_STREAM,) if f.arena.blue_zone is not None else ())
                 + (SENSOR_STREAMS if exp.record_sensors else ()))
        store.write_json(run_dir / "schema.json", {"streams": streams_for(f.bindings.colors(), extra)})
        for name, phase in exp.phases.items():
            if stop is not None and stop():
                raise Interrupted(None, signum=getattr(stop, "signum", None), before=name)
            try:
                rec = run_phase(loop, f, name, phase, seed, learned, progress, stop, exp.record_sensors, live,
                                context=exp.contexts[phase.context] if phase.context is not None else None)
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
    store.write_json(run_dir / "summary.json", summarize(records, f.arena, exp, f.circuit))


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
        store.write_json(run_dir / "summary.json", summarize(before + [rec], f.arena, exp, f.circuit))


