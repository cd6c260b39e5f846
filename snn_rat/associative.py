"""The paper's associative-learning experiment (``kind = "associative_learning"``).

Phases run in the file's order, each from the arena's start pose (the centre): by default
training (bumpers in front of the red arc, vibration on, plasticity on), test (bumpers
removed, vibration input off, plasticity frozen, the learned weight kept) and control
(the same test with the initial weight).  ``experiments/vibration_avoidance.toml`` uses
the same kind with one phase (bumpers, no learning).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import record
from .analysis.behaviour import distance_to_arc, onsets, zone_entries
from .behaviour import BehaviourSpec
from .config import to_dict
from .loop import ClosedLoop, PhaseRecord, PhaseSpec, _Interrupted

KIND = "associative_learning"


def _default_phases() -> dict[str, PhaseSpec]:
    return {"training": PhaseSpec(360.0, bumpers=True, vibration=True, plasticity=True, weight="initial"),
            "test": PhaseSpec(180.0, bumpers=False, vibration=False, plasticity=False, weight="learned"),
            "control": PhaseSpec(180.0, bumpers=False, vibration=False, plasticity=False, weight="initial")}


@dataclass(frozen=True)
class AssociativeExperiment:
    kind: str
    name: str = "associative_learning"
    description: str = ""
    seed: int = 0
    arena: str = "open_field"
    robot: str = "rat_bot"
    circuit: str = "associative"
    set: tuple[str, ...] = ()          # overrides of the arena, robot and circuit files
    dt_s: float | None = None          # neural time step; the circuit file's by default
    parallel: bool = True              # the world in its own process
    gui: bool = False
    phases: dict[str, PhaseSpec] = field(default_factory=_default_phases)
    behaviour: BehaviourSpec = field(default_factory=BehaviourSpec)

    def validate(self, check) -> None:
        check.that(self.kind == KIND, "kind", f"must be {KIND!r} for this experiment")
        check.that(self.seed >= 0, "seed", f"must be >= 0 (got {self.seed})")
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
            check.that(head in ("arena", "robot", "circuit") and "=" in item, f"set[{i}]",
                       f"must be 'arena.KEY=VALUE', 'robot.KEY=VALUE' or 'circuit.KEY=VALUE' (got {item!r})")


def resolve_files(exp: AssociativeExperiment, overrides: tuple[str, ...] = ()):
    """Load the arena, robot and circuit the experiment names, with its own ``set`` and then
    the command line's overrides applied."""
    from .circuit.spec import load_circuit
    from .world.spec import is_multiple, load_arena, load_robot

    ov = tuple(exp.set) + tuple(overrides)
    arena = load_arena(exp.arena, ov)
    robot, urdf = load_robot(exp.robot, ov)
    circuit = load_circuit(exp.circuit, ov)
    dt, key = (exp.dt_s, "dt_s") if exp.dt_s is not None else (circuit.dt_s, "circuit.dt_s")
    if not is_multiple(robot.physics.control_period_s, dt):
        from .config import ConfigError
        raise ConfigError("experiment", key, f"must divide the control period "
                          f"{robot.physics.control_period_s} s into whole steps (got {dt})")
    return arena, robot, urdf, circuit


def make_loop(exp: AssociativeExperiment, seed: int, overrides: tuple[str, ...] = (), parallel: bool | None = None):
    from .world.remote import LocalWorld, RemoteWorld

    arena, robot, urdf, circuit = resolve_files(exp, overrides)
    par = exp.parallel if parallel is None else parallel
    world = (RemoteWorld if par else LocalWorld)(arena, robot, urdf, gui=exp.gui)
    try:
        loop = ClosedLoop(circuit, world, arena, robot, exp.behaviour, seed, dt_s=exp.dt_s)
    except BaseException:
        world.close()
        raise
    return loop, (arena, robot, urdf, circuit)


def run(exp: AssociativeExperiment, seed: int, run_dir, progress=None, overrides: tuple[str, ...] = ()) -> None:
    """Run every phase into ``run_dir``: ``<phase>.npz`` per phase, ``events.json``,
    ``summary.json``; the resolved arena, robot and circuit go into ``config.json``."""
    loop, (arena, robot, urdf, circuit) = make_loop(exp, seed, overrides)
    cfg = record.read_json(run_dir / "config.json")
    cfg.update(arena=to_dict(arena), robot=to_dict(robot), urdf=str(urdf), circuit=to_dict(circuit))
    record.write_json(run_dir / "config.json", cfg)
    records: list[PhaseRecord] = []
    events: list[dict] = []
    try:
        for name, phase in exp.phases.items():
            try:
                rec = loop.run_phase(name, phase, progress=progress)
            except _Interrupted as stop:
                _save_phase(run_dir, stop.record)
                events.extend(stop.record.events)
                record.write_json(run_dir / "events.json", events)
                record.write_json(run_dir / "summary.json", summarize(records + [stop.record], arena, exp))
                raise KeyboardInterrupt from None
            records.append(rec)
            events.extend(rec.events)
            _save_phase(run_dir, rec)
            record.write_json(run_dir / "events.json", events)
    finally:
        loop.close()
    record.write_json(run_dir / "summary.json", summarize(records, arena, exp))


def _save_phase(run_dir, rec: PhaseRecord) -> None:
    arrays = {f"tick_{k}": v for k, v in rec.ticks.items()}
    arrays.update(imu_t=rec.imu_t, imu_vibration=rec.imu_vibration, spike_i=rec.spike_i,
                  spike_t=rec.spike_t, neuron_names=np.array(rec.names),
                  complete=np.array(rec.complete), wall_s=np.array(rec.wall_s))
    for k, v in rec.timing.items():
        arrays[f"timing_{k}"] = np.array(v)
    record.write_arrays(run_dir / f"phase_{rec.name}.npz", arrays)


# --------------------------------------------------------------------------- metrics


def summarize(records: list[PhaseRecord], arena, exp: AssociativeExperiment) -> dict:
    """The metrics of ``summary.json``."""
    out: dict = {"phases": {}, "real_time_factor": None}
    robot_s = wall_s = 0.0
    for rec in records:
        tk = rec.ticks
        t = tk["t"]
        dur = rec.duration_s
        robot_s += dur
        wall_s += rec.wall_s
        causes = {"vibration": 0, "color": 0, "other": 0}
        for ev in rec.events:
            causes[ev["cause"]] = causes.get(ev["cause"], 0) + 1
        bumps = onsets(tk["bumper_contact"])
        dist = distance_to_arc(tk["x"], tk["y"], arena) if len(t) else np.array([np.inf])
        w = tk["weight"]
        p = {"duration_s": dur, "complete": rec.complete,
             "avoidances": causes, "avoidances_total": len(rec.events),
             "bumper_contacts": int(bumps.size),
             "red_zone_entries": zone_entries(tk["in_zone"], t),
             "closest_to_red_wall_m": float(np.min(dist)),
             "weight_start": float(w[0]) if len(w) else None,
             "weight_end": float(w[-1]) if len(w) else None,
             "spikes": {n: int(np.sum(rec.spike_i == i)) for i, n in enumerate(rec.names)},
             "real_time_factor": dur / rec.wall_s if rec.wall_s > 0 else None,
             "wall_s": rec.wall_s}
        if dur > 0:
            third = dur / 3
            first = np.sum(t[bumps] < third) / (third / 60)
            last = np.sum(t[bumps] >= 2 * third) / (third / 60)
            p["bumper_contacts_per_min_first_third"] = float(first)
            p["bumper_contacts_per_min_last_third"] = float(last)
            if bumps.size:
                p["first_bumper_contact_s"] = float(t[bumps[0]])
                p["weight_before_first_contact"] = float(w[bumps[0]])
        out["phases"][rec.name] = p
    out["real_time_factor"] = robot_s / wall_s if wall_s > 0 else None
    ph = out["phases"]
    if "training" in ph:
        out["weight_start"] = ph["training"]["weight_start"]
        out["weight_end"] = ph["training"]["weight_end"]
    for name in ("test", "control"):
        if name in ph:
            out[f"{name}_red_zone_entries"] = ph[name]["red_zone_entries"]
            out[f"{name}_closest_to_red_wall_m"] = ph[name]["closest_to_red_wall_m"]
            out[f"{name}_color_avoidances"] = ph[name]["avoidances"]["color"]
    return out
