"""The closed-loop experiment's config: its phases and every key of the experiment file
(strict dataclasses, :mod:`snn_rat.core.config`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from ...backends import BACKENDS, FROM_NIR, FixedPointFormat
from ...control.behaviour import BehaviourSpec, check_causes
from ...model.quantize import MAX_BITS, MIN_BITS
from ...perception.localisation import MODES as LOCALISATION_MODES
from ...perception.localisation import LocaliserSpec
from ...results.schema import Stream
from ...worlds import DEFAULT_WORLD, WORLDS
from ...worlds.arena import COLORS_RGBA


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
    unbind: tuple[str, ...] = ()  # motor neurons the robot does not act on in this phase: they spike and learn, unheeded
    # the colours of the arcs shown in this phase: arcs of any other colour are painted the
    # wall's colour for the whole phase ([] : every arc); unset: every arc as the arena has it
    cues: tuple[str, ...] | None = None
    context: str | None = None  # a key of the experiment's [contexts]: the room of this phase; unset: the arena as it is
    # added after runs were hashed: left out of the hash at their defaults
    HASH_NEUTRAL = {"unbind": (), "cues": None, "context": None}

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
        check.that(len(set(self.unbind)) == len(self.unbind), "unbind",
                   f"names a neuron twice (got {list(self.unbind)})")
        if self.cues is not None:
            check.that(len(set(self.cues)) == len(self.cues), "cues", f"names a colour twice (got {list(self.cues)})")
        check.that(self.start in STARTS, "start", f"must be one of {STARTS} (got {self.start!r})")
        check.that(self.weight_bits == 0 or MIN_BITS <= self.weight_bits <= MAX_BITS, "weight_bits",
                   f"must be 0 (float) or {MIN_BITS}-{MAX_BITS} (got {self.weight_bits})")
        check.that(self.weight in ("initial", "learned"), "weight",
                   f"must be 'initial' or 'learned' (got {self.weight!r})")


@dataclass(frozen=True)
class ContextSpec:
    """A context (``[contexts.NAME]``): the room a phase puts the robot in, named by
    ``phases.NAME.context``.  ``floor_color``: the floor's colour in it (a colour name of
    :data:`snn_rat.worlds.arena.COLORS_RGBA`; unset: the arena's), which the camera sees.
    ``map_rotation_deg`` (deg, counter-clockwise) and ``map_shift_m`` (m, ``[x, y]``): the
    realignment of the spatial map, every grid module together, so that the grid inputs
    read the pose ``p' = R(map_rotation_deg) p + map_shift_m`` and the place fields they
    drive remap as a rat's do between rooms.  The transform is given by the context (it
    stands for the rat recognising the room); nothing computes it from the camera."""

    floor_color: str | None = None
    map_rotation_deg: float = 0.0
    map_shift_m: tuple[float, float] = (0.0, 0.0)

    def validate(self, check) -> None:
        if self.floor_color is not None:
            check.that(self.floor_color in COLORS_RGBA, "floor_color",
                       f"must be one of {', '.join(sorted(COLORS_RGBA))} (got {self.floor_color!r})")

    def map_transform(self):
        """The context's :class:`~snn_rat.interface.encoder.MapTransform`, ``None`` for the
        identity (the grid inputs then read the pose as it is)."""
        from ...interface.encoder import MapTransform

        t = MapTransform(self.map_rotation_deg, self.map_shift_m)
        return None if t.identity else t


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
    world: str = DEFAULT_WORLD         # the world engine (snn_rat.worlds.WORLDS)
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
    contexts: dict[str, ContextSpec] = field(default_factory=dict)  # the rooms phases may name (phases.NAME.context)
    HASH_NEUTRAL = {"contexts": {}}  # added after runs were hashed: left out of the hash at its default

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
            check.that(p.context is None or p.context in self.contexts, f"phases.{name}.context",
                       f"names context {p.context!r}, which [contexts] does not define "
                       f"(defined: {', '.join(sorted(self.contexts)) or 'none'})")
        for i, item in enumerate(self.set):
            head = item.split("=", 1)[0].split(".")[0]
            check.that(head in FILES and "=" in item, f"set[{i}]",
                       f"must be '<file>.KEY=VALUE' with <file> one of {', '.join(FILES)} (got {item!r})")


