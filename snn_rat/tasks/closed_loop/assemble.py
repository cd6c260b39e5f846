"""The closed-loop task's check of a run before it starts: the files an experiment names,
read once by the assembly layer (:func:`snn_rat.loop.assemble.load_files`), checked
against each other and against the memory the record needs."""

from __future__ import annotations

import os

from ...interface.encoder import place_grid_inputs
from ...loop.assemble import Files, build_loop, load_files
from ...core.config import ConfigError
from ...core.timebase import is_multiple

from .config import ClosedLoopExperiment


def resolve_files(exp: ClosedLoopExperiment, overrides: tuple[str, ...] = ()) -> Files:
    """Load the arena, robot, circuit and bindings the experiment names, with its own
    ``set`` and then the command line's overrides applied; check that they fit together."""
    files = load_files(exp, overrides)
    robot, circuit, bindings = files.robot, files.circuit, files.bindings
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
    for name, p in exp.phases.items():
        for i, neuron in enumerate(p.unbind):
            if neuron not in bindings.outputs:
                raise ConfigError("experiment", f"phases.{name}.unbind[{i}]",
                                  f"{neuron!r} is not bound to an actuator in bindings {exp.bindings!r} "
                                  f"(bound: {', '.join(bindings.outputs)})")
    check_cues(exp, files.arena)
    if bindings.decides_direction:
        check_no_host_rule(exp)
    if exp.behaviour.place_turn == "away_from_memory" and not place_grid_inputs(circuit, bindings):
        raise ConfigError("experiment", "behaviour.place_turn",
                          f"'away_from_memory' turns away from the place fields' centres, and circuit "
                          f"{circuit.name!r} has no place neuron with grid inputs")
    check_memory(exp, files)
    return files


def check_cues(exp: ClosedLoopExperiment, arena) -> None:
    """Every colour a phase's ``cues`` lists is the colour of an arc of the arena."""
    colors = tuple(dict.fromkeys(a.color for a in arena.arcs))
    for name, p in exp.phases.items():
        for i, color in enumerate(p.cues or ()):
            if color not in colors:
                raise ConfigError("experiment", f"phases.{name}.cues[{i}]",
                                  f"{color!r} is the colour of no arc of arena {arena.name!r} "
                                  f"(its arcs: {', '.join(colors) or 'none'})")


def check_no_host_rule(exp: ClosedLoopExperiment) -> None:
    """A circuit whose motor neurons decide the turn (``turn_left`` / ``turn_right``
    bindings) runs with no rule of the host that reads the causes: refuse the keys that
    set one."""
    from ...control.behaviour import BehaviourSpec

    default = BehaviourSpec()
    for key in ("backup_causes", "place_turn", "place_turn_deg"):
        if getattr(exp.behaviour, key) != getattr(default, key):
            raise ConfigError("experiment", f"behaviour.{key}",
                              "is a rule of the host that reads an avoidance's cause; with turn_left / turn_right "
                              "bindings the circuit decides (an escape neuron backs the robot up): remove it")
    for name, p in exp.phases.items():
        if p.respond_to is not None:
            raise ConfigError("experiment", f"phases.{name}.respond_to",
                              "is a rule of the host that drops motor spikes by their cause; with turn_left / "
                              "turn_right bindings, unbind the neuron the robot must not act on instead")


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
    from ...results.schema import record_bytes, tick_fields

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


def make_loop(exp: ClosedLoopExperiment, seed: int = 0, overrides: tuple[str, ...] = (),
              parallel: bool | None = None, files: Files | None = None, nir_path=None):
    """The closed loop of an experiment, its files read and checked here unless given
    (:func:`resolve_files`, then :func:`snn_rat.loop.assemble.build_loop`): ``(loop, files)``."""
    f = files or resolve_files(exp, overrides)
    return build_loop(exp, f, seed, parallel=parallel, nir_path=nir_path), f
