"""Bindings: which sensor channel drives which neuron, and which neuron drives which
actuator.  They are the experiment's data (a file in ``experiments/bindings/``), so the
circuit stays a circuit and a new sensor pairing is a new file, not new code.

Input channels (each binding names one neuron of the circuit):

- ``vibration``: the tick's peak IMU vibration ``a = sqrt(x^2 + y^2 + (z - g)^2)``
  (m/s^2); silent up to ``threshold_m_s2``, then ``rate_min_hz`` rising linearly to
  ``rate_max_hz`` at ``saturation_m_s2``;
- ``color``: the fraction of the camera frame in the named ``color`` (0-1); silent up to
  ``fraction_min``, then ``rate_min_hz`` rising linearly to ``rate_max_hz`` at
  ``fraction_max``; ``field = "left"`` or ``"right"`` reads the fraction of that half of
  the frame only (a visual hemifield; ``"frame"``, the whole, by default);
- ``grid``: the grid-cell model (eq. 1-3) ``G = [s (cycles/m), theta (deg), phase_1,
  phase_2 (cycles)]`` with ``kappa``, ``zeta`` at the robot's pose estimate, peaking at
  ``rate_max_hz``.

Output actuators: ``avoidance`` (the neuron's spikes start an avoidance, see
:mod:`snn_rat.control.behaviour`, the controller naming its cause and direction from the
inputs: :mod:`snn_rat.control.avoidance`), or the motor neurons of a circuit that decides
itself (:mod:`snn_rat.control.motor`): ``turn_left`` and ``turn_right`` (their spikes start
an avoidance turning that way; as many of each as the circuit has, their counts summed)
and ``escape`` (its spikes make the avoidance back up first).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from ..core.resources import load_spec
from ..model.circuit import CircuitSpec

CHANNELS = ("vibration", "color", "grid")
ACTUATORS = ("avoidance", "turn_left", "turn_right", "escape")
MOTOR_ACTUATORS = ("turn_left", "turn_right", "escape")  # a circuit that decides direction itself
FIELDS = ("frame", "left", "right")  # the part of the camera frame a colour input reads
_FIELDS = {
    "vibration": ("threshold_m_s2", "saturation_m_s2", "rate_min_hz", "rate_max_hz"),
    "color": ("color", "fraction_min", "fraction_max", "rate_min_hz", "rate_max_hz"),
    "grid": ("grid", "kappa", "zeta", "rate_max_hz"),
}
_OPTIONAL = ("threshold_m_s2", "saturation_m_s2", "fraction_min", "fraction_max", "rate_min_hz",
             "rate_max_hz", "grid", "kappa", "zeta")


@dataclass(frozen=True)
class InputBinding:
    """One neuron's sensor drive; only the keys of its ``channel`` may be given."""

    channel: str
    color: str = ""
    threshold_m_s2: float | None = None
    saturation_m_s2: float | None = None
    fraction_min: float | None = None
    fraction_max: float | None = None
    rate_min_hz: float | None = None
    rate_max_hz: float | None = None
    grid: tuple[float, float, float, float] | None = None
    kappa: float | None = None
    zeta: float | None = None
    field: str = "frame"

    HASH_NEUTRAL = {"field": "frame"}  # added after runs were hashed: left out of the hash at its default

    @property
    def key(self) -> str:
        """The name of the sensor value it reads: the colour (``"red"``), or the colour and
        the hemifield (``"red/left"``)."""
        return self.color if self.field == "frame" else f"{self.color}/{self.field}"

    def validate(self, check) -> None:
        check.that(self.channel in CHANNELS, "channel", f"must be one of {', '.join(CHANNELS)} (got {self.channel!r})")
        own = _FIELDS[self.channel]
        for name in _OPTIONAL + ("color",):
            given = getattr(self, name) not in (None, "")
            if name in own:
                check.that(given, name, f"is required for a {self.channel!r} input")
            else:
                check.that(not given, name, f"is not a key of a {self.channel!r} input (its keys: {', '.join(own)})")
        if self.channel != "color":
            check.that(self.field == "frame", "field", f"is not a key of a {self.channel!r} input (its keys: "
                       f"{', '.join(own)})")
        if self.channel == "vibration":
            check.positive(self, "threshold_m_s2", "rate_min_hz")
            check.that(self.saturation_m_s2 > self.threshold_m_s2, "saturation_m_s2", "must be above threshold_m_s2")
            check.that(self.rate_max_hz >= self.rate_min_hz, "rate_max_hz", "must be >= rate_min_hz")
        elif self.channel == "color":
            check.that(self.field in FIELDS, "field", f"must be one of {', '.join(FIELDS)} (got {self.field!r})")
            check.that(self.color.isidentifier(), "color", f"must name a colour (got {self.color!r})")
            check.positive(self, "rate_min_hz")
            check.that(0 <= self.fraction_min < self.fraction_max <= 1, "fraction_max",
                       "needs 0 <= fraction_min < fraction_max <= 1")
            check.that(self.rate_max_hz >= self.rate_min_hz, "rate_max_hz", "must be >= rate_min_hz")
        else:
            check.positive(self, "rate_max_hz", "kappa")
            check.that(self.grid[0] > 0, "grid", f"s (first entry) must be > 0 (got {self.grid[0]})")
            check.that(0 <= self.zeta <= 1 / math.sqrt(3), "zeta", "must be in [0, 1/sqrt(3)]")


@dataclass(frozen=True)
class OutputBinding:
    """One neuron whose spikes drive an actuator."""

    actuator: str

    def validate(self, check) -> None:
        check.that(self.actuator in ACTUATORS, "actuator",
                   f"must be one of {', '.join(ACTUATORS)} (got {self.actuator!r})")


@dataclass(frozen=True)
class Bindings:
    """``inputs`` and ``outputs`` by neuron name."""

    name: str = ""
    description: str = ""
    inputs: dict[str, InputBinding] = field(default_factory=dict)
    outputs: dict[str, OutputBinding] = field(default_factory=dict)

    def validate(self, check) -> None:
        n = sum(1 for o in self.outputs.values() if o.actuator == "avoidance")
        motor = sum(1 for o in self.outputs.values() if o.actuator in MOTOR_ACTUATORS)
        acts = {o.actuator for o in self.outputs.values()}
        turns = acts & {"turn_left", "turn_right"}
        # a circuit bound to 'escape' alone decides when to avoid; the controller's own
        # random stream then draws the side (snn_rat.control.motor)
        decides = turns == {"turn_left", "turn_right"} or (not turns and "escape" in acts)
        check.that((n == 1 and not motor) or (n == 0 and decides), "outputs",
                   f"must bind exactly one neuron to the 'avoidance' actuator, or, for a circuit that decides "
                   f"itself, neurons to both 'turn_left' and 'turn_right' (and optionally 'escape'), or to "
                   f"'escape' alone, and none to 'avoidance' (got {n} avoidance, {motor} motor)")

    @property
    def decides_direction(self) -> bool:
        """The circuit's motor neurons decide the avoidance (``turn_left`` / ``turn_right``, and
        ``escape``; a circuit bound to ``escape`` alone says when, not which way)."""
        return any(o.actuator in MOTOR_ACTUATORS for o in self.outputs.values())

    def motor(self, actuator: str) -> list[str]:
        """Names of the neurons bound to ``actuator``, in file order."""
        return [k for k, o in self.outputs.items() if o.actuator == actuator]

    def of_channel(self, channel: str) -> list[str]:
        """Names of the neurons bound to ``channel``, in file order."""
        return [k for k, b in self.inputs.items() if b.channel == channel]

    def colors(self) -> tuple[str, ...]:
        """The colours the inputs need the camera to find, in file order."""
        return tuple(dict.fromkeys(self.inputs[k].color for k in self.of_channel("color")))

    def actuator(self, name: str) -> str:
        return next(k for k, o in self.outputs.items() if o.actuator == name)

    def check_circuit(self, circuit: CircuitSpec, source: str) -> None:
        """Every bound neuron exists; no input-bound neuron is also driven by a synapse."""
        from ..core.config import ConfigError

        names = set(circuit.names)
        driven = circuit.driven()
        for table in ("inputs", "outputs"):
            for k in getattr(self, table):
                if k not in names:
                    raise ConfigError(source, f"bindings.{table}.{k}",
                                      f"names no neuron of circuit {circuit.name!r} ({', '.join(circuit.names)})")
        for k in self.inputs:
            if k in driven:
                raise ConfigError(source, f"bindings.inputs.{k}",
                                  "is driven by synapses in the circuit; bind sensors to input neurons only")


def load_bindings(name: str | Path, overrides: tuple[str, ...] = ()) -> Bindings:
    """Load a bindings file (a path or a name in ``experiments/bindings``) with
    ``--set bindings.KEY=VALUE`` overrides."""
    return load_spec(Bindings, name, "experiments/bindings", "bindings", overrides)[0]
