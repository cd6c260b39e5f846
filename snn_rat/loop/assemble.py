"""The assembly of a closed-loop run: the one place that knows which world and which
backend a run uses.

:func:`load_files` reads the four files an experiment names (arena, robot, circuit,
bindings), each once, with the experiment's own ``set`` and then the command line's
overrides, into one typed :class:`Files`; the task checks them (``check``), the run's
config hash is taken from them (:func:`snn_rat.experiment.config_hash`), and
``Task.run`` is handed the same object.  :func:`build_loop` builds from it, through the
registries only, the world (:func:`snn_rat.worlds.make_world`, ``world = "<engine>"``),
the backend (:func:`snn_rat.backends.build_backend`, ``circuit_backend = "<name>"``, each
backend reading its own table of the experiment), the encoder, the perception, the
localiser and the controller (:class:`~snn_rat.control.motor.MotorController`, reading
motor spikes only, for bindings whose circuit decides its direction; else the paper's
:class:`~snn_rat.control.avoidance.AvoidanceController`), and couples them in a :class:`~snn_rat.loop.ClosedLoop`.

The experiment object ``exp`` is the closed-loop task's config; what is read of it here:
``arena``, ``robot``, ``circuit``, ``bindings``, ``set``, ``world``, ``parallel``,
``gui``, ``circuit_backend``, ``fixed_point``, ``dt_s``, ``behaviour``, ``localiser``,
``localisation``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..interface.bindings import Bindings
from ..model.circuit import CircuitSpec
from ..worlds.spec import ArenaSpec, RobotSpec


@dataclass(frozen=True)
class Files:
    """The files an experiment names, resolved once (every override applied)."""

    arena: ArenaSpec
    robot: RobotSpec
    urdf: Path
    circuit: CircuitSpec
    bindings: Bindings


def load_files(exp, overrides: tuple[str, ...] = ()) -> Files:
    """Read the arena, robot (with its URDF), bindings and circuit files ``exp`` names,
    each once, with ``exp.set`` and then ``overrides`` applied; each loader checks its own
    file (errors name the file and the key)."""
    from ..interface.bindings import load_bindings
    from ..model.circuit import load_circuit
    from ..worlds.spec import load_arena, load_robot

    ov = tuple(exp.set) + tuple(overrides)
    arena, (robot, urdf) = load_arena(exp.arena, ov), load_robot(exp.robot, ov)
    bindings = load_bindings(exp.bindings, ov)
    return Files(arena, robot, urdf, load_circuit(exp.circuit, ov), bindings)


def build_backend(exp, circuit: CircuitSpec, seed: int, tick_period_s: float, nir_path=None):
    """The experiment's backend (``circuit_backend``) for ``circuit``, from the backend
    registry; one built from NIR gets the circuit written to ``nir_path`` (the run
    folder's ``circuit.nir``; a temporary file when ``None``) and read back, and the
    run's ``seed``."""
    from ..backends import BuildContext, build_backend as build

    def graph():
        from ..export.nir import roundtrip

        return roundtrip(circuit, nir_path)

    ctx = BuildContext(tick_period_s=tick_period_s, dt_s=exp.dt_s, seed=seed,
                       sections={"fixed_point": exp.fixed_point}, graph=graph)
    return build(exp.circuit_backend, circuit, ctx)


def build_world(exp, arena: ArenaSpec, robot: RobotSpec, urdf: Path, parallel: bool | None = None):
    """The experiment's world engine (``world``) from the registry, with its ``gui`` and
    ``parallel`` (the world in its own process; the experiment's by default)."""
    from ..worlds import make_world

    return make_world(exp.world, arena, robot, urdf, parallel=exp.parallel if parallel is None else parallel,
                      gui=exp.gui)


def build_loop(exp, files: Files, seed: int = 0, parallel: bool | None = None, nir_path=None):
    """The closed loop of an experiment from its resolved files: world, backend, encoder,
    perception, localiser and controller.  ``parallel``: the world in its own process
    (the experiment's ``parallel`` by default)."""
    from ..control.avoidance import AvoidanceController
    from ..control.motor import MotorController
    from ..interface.encoder import Encoder, place_field_centres
    from ..perception.localisation import ArenaMap, Localiser
    from ..perception.percept import Perception
    from ..worlds.spec import link_offset_m
    from .closed_loop import ClosedLoop

    f = files
    circuit, bindings = f.circuit, f.bindings
    world = build_world(exp, f.arena, f.robot, f.urdf, parallel)
    try:
        backend = build_backend(exp, circuit, seed, f.robot.physics.control_period_s, nir_path)
        cause_idx = {c: tuple(circuit.index(k) for k in bindings.of_channel(c)) for c in ("vibration", "color")}
        cause_idx["place"] = tuple(i for i, nrn in enumerate(circuit.neurons) if nrn.group == "place")
        encoder = Encoder.from_bindings(circuit, bindings, dt_s=backend.dt_s)
        centres = (place_field_centres(circuit, bindings, encoder, f.arena.radius_m)
                   if exp.behaviour.place_turn == "away_from_memory" else ())
        wheels = dict(spec=exp.behaviour, cruise_m_s=f.robot.cruise_speed_m_s,
                      wheel_separation_m=f.robot.wheel_separation_m)
        controller = (MotorController.for_circuit(circuit, bindings, cause_idx, **wheels)
                      if bindings.decides_direction else
                      AvoidanceController.for_circuit(circuit, bindings.actuator("avoidance"), cause_idx,
                                                      place_centres=centres, **wheels))
        localiser = Localiser(exp.localiser, ArenaMap.from_arena(f.arena),
                              link_offset_m(f.urdf, f.robot.camera.link)[:2], mode=exp.localisation)
        return ClosedLoop(backend, world, encoder, Perception(bindings.colors(), exp.behaviour.wall_sector_deg),
                          controller, circuit.plastic_labels(), localiser=localiser)
    except BaseException:
        world.close()
        raise
