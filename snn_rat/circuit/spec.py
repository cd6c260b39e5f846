"""What the circuit is, as data: named neurons, their parameters with units, synapses and
the plastic synapse.  No brian2 here (see :mod:`snn_rat.circuit.brian`).

Neuron model: leaky integrate-and-fire with a dimensionless membrane variable ``v``
measured in units of the firing threshold's distance from rest::

    tau_m dv/dt = -(v - v_rest) + I          (between spikes, not while refractory)
    v > v_threshold  ->  spike, v = v_reset, refractory for refractory_s

``I`` is the sensor drive (dimensionless, the voltage it would hold ``v`` at), written by
the tick.  A synapse ``pre -> post`` of weight ``w`` makes ``v_post += w`` when ``pre``
spikes (a current pulse shorter than ``dt``: the "delta" synapse most neuromorphic chips
implement), after ``delay_s``.  The plastic synapse follows Oja's rule (see
:mod:`snn_rat.circuit.oja`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from ..config import apply_overrides, build, load_toml
from ..resources import resolve

KINDS = ("grid", "place", "vibration", "color", "motion", "other")
REQUIRED = ("vibration", "color", "motion")


@dataclass(frozen=True)
class LifParams:
    """LIF parameters: time constant (s), rest/threshold/reset (dimensionless), refractory (s)."""

    tau_m_s: float = 0.02
    v_rest: float = 0.0
    v_threshold: float = 1.0
    v_reset: float = 0.0
    refractory_s: float = 0.002

    def validate(self, check) -> None:
        check.positive(self, "tau_m_s")
        check.non_negative(self, "refractory_s")
        check.that(self.v_threshold > self.v_reset, "v_threshold",
                   f"must be above v_reset ({self.v_reset}) (got {self.v_threshold})")
        check.that(self.v_threshold > self.v_rest, "v_threshold",
                   f"must be above v_rest ({self.v_rest}) (got {self.v_threshold})")


@dataclass(frozen=True)
class NeuronSpec:
    """One named neuron.  ``kind`` says which input drives it; grid neurons carry their
    ``G = [s, theta_deg, phase_1, phase_2]`` and peak rate; any LIF parameter given here
    replaces the circuit's default for this neuron."""

    name: str
    kind: str
    grid: tuple[float, float, float, float] | None = None
    tau_m_s: float | None = None
    v_threshold: float | None = None
    v_reset: float | None = None
    refractory_s: float | None = None

    def validate(self, check) -> None:
        check.that(self.name.isidentifier(), "name", f"must be an identifier (got {self.name!r})")
        check.that(self.kind in KINDS, "kind", f"must be one of {', '.join(KINDS)} (got {self.kind!r})")
        check.that((self.grid is not None) == (self.kind == "grid"), "grid",
                   "is required for grid neurons and only for them")
        if self.grid is not None:
            check.that(self.grid[0] > 0, "grid", f"s (first entry) must be > 0 (got {self.grid[0]})")
        if self.tau_m_s is not None:
            check.that(self.tau_m_s > 0, "tau_m_s", f"must be > 0 (got {self.tau_m_s})")
        if self.refractory_s is not None:
            check.that(self.refractory_s >= 0, "refractory_s", f"must be >= 0 (got {self.refractory_s})")

    def lif(self, default: LifParams) -> LifParams:
        return LifParams(
            tau_m_s=default.tau_m_s if self.tau_m_s is None else self.tau_m_s,
            v_rest=default.v_rest,
            v_threshold=default.v_threshold if self.v_threshold is None else self.v_threshold,
            v_reset=default.v_reset if self.v_reset is None else self.v_reset,
            refractory_s=default.refractory_s if self.refractory_s is None else self.refractory_s)


@dataclass(frozen=True)
class SynapseSpec:
    """``pre -> post`` with weight ``weight`` (jump of ``v_post``; negative inhibits) after
    ``delay_s`` seconds."""

    pre: str
    post: str
    weight: float
    delay_s: float = 0.0

    def validate(self, check) -> None:
        check.non_negative(self, "delay_s")


@dataclass(frozen=True)
class OjaSpec:
    """Oja's rule on ``pre -> post`` in its spike form (:mod:`snn_rat.circuit.oja`).

    ``eta`` is the increment per post spike per unit trace, ``tau_pre_s``/``tau_post_s``
    the trace time constants (s); the weight is kept within ``[w_min, w_max]``."""

    pre: str
    post: str
    rule: str = "oja"
    eta: float = 0.01
    tau_pre_s: float = 0.5
    tau_post_s: float = 0.5
    w_min: float = 0.0
    w_max: float = 2.0

    def validate(self, check) -> None:
        check.that(self.rule == "oja", "rule", f"must be 'oja' (got {self.rule!r})")
        check.positive(self, "eta", "tau_pre_s", "tau_post_s")
        check.that(self.w_max > self.w_min, "w_max", f"must be above w_min ({self.w_min})")


@dataclass(frozen=True)
class CodingSpec:
    """How sensors drive neurons (rates in Hz, thresholds in the sensors' units)."""

    grid_rate_max_hz: float = 40.0
    grid_kappa: float = 5.0
    grid_zeta: float = 0.3
    vibration_threshold_m_s2: float = 5.0
    vibration_saturation_m_s2: float = 15.0
    vibration_rate_min_hz: float = 100.0
    vibration_rate_max_hz: float = 200.0
    color_name: str = "red"
    color_fraction_min: float = 0.15
    color_fraction_max: float = 0.6
    color_rate_min_hz: float = 20.0
    color_rate_max_hz: float = 100.0

    def validate(self, check) -> None:
        check.positive(self, "grid_rate_max_hz", "grid_kappa", "vibration_threshold_m_s2",
                       "vibration_rate_min_hz", "color_rate_min_hz")
        check.that(0 <= self.grid_zeta <= 1 / math.sqrt(3), "grid_zeta", "must be in [0, 1/sqrt(3)]")
        check.that(self.vibration_saturation_m_s2 > self.vibration_threshold_m_s2, "vibration_saturation_m_s2",
                   "must be above vibration_threshold_m_s2")
        check.that(self.vibration_rate_max_hz >= self.vibration_rate_min_hz, "vibration_rate_max_hz",
                   "must be >= vibration_rate_min_hz")
        check.that(0 <= self.color_fraction_min < self.color_fraction_max <= 1, "color_fraction_max",
                   "needs 0 <= color_fraction_min < color_fraction_max <= 1")
        check.that(self.color_rate_max_hz >= self.color_rate_min_hz, "color_rate_max_hz",
                   "must be >= color_rate_min_hz")


@dataclass(frozen=True)
class CircuitSpec:
    name: str
    description: str = ""
    dt_s: float = 0.001
    lif: LifParams = field(default_factory=LifParams)
    neurons: tuple[NeuronSpec, ...] = ()
    synapses: tuple[SynapseSpec, ...] = ()
    plasticity: OjaSpec | None = None
    coding: CodingSpec = field(default_factory=CodingSpec)

    def validate(self, check) -> None:
        check.positive(self, "dt_s")
        names = [n.name for n in self.neurons]
        seen = set()
        for i, n in enumerate(names):
            check.that(n not in seen, f"neurons[{i}].name", f"duplicates neuron {n!r}")
            seen.add(n)
        for req in REQUIRED:
            check.that(req in seen, "neurons", f"must include a neuron named {req!r}")
        for i, n in enumerate(self.neurons):
            if n.name in REQUIRED:
                check.that(n.kind == n.name, f"neurons[{i}].kind", f"of {n.name!r} must be {n.name!r}")
            lif = n.lif(self.lif)
            check.that(lif.v_threshold > lif.v_reset, f"neurons[{i}].v_threshold", "must be above v_reset")
        pairs = set()
        for i, s in enumerate(self.synapses):
            for end in ("pre", "post"):
                name = getattr(s, end)
                check.that(name in seen, f"synapses[{i}].{end}",
                           f"names no neuron ({name!r}; neurons: {', '.join(names)})")
            check.that((s.pre, s.post) not in pairs, f"synapses[{i}]", f"duplicates {s.pre} -> {s.post}")
            pairs.add((s.pre, s.post))
            if s.delay_s > 0:
                steps = s.delay_s / self.dt_s
                check.that(abs(steps - round(steps)) < 1e-9, f"synapses[{i}].delay_s",
                           f"must be a whole number of dt_s ({self.dt_s} s)")
        if self.plasticity is not None:
            p = self.plasticity
            check.that((p.pre, p.post) in pairs, "plasticity",
                       f"names {p.pre} -> {p.post}, which is not in [[synapses]]")

    # ---------------------------------------------------------------- queries

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(n.name for n in self.neurons)

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"circuit {self.name!r} has no neuron {name!r}") from None

    def of_kind(self, kind: str) -> tuple[NeuronSpec, ...]:
        return tuple(n for n in self.neurons if n.kind == kind)

    def plastic_index(self) -> int | None:
        """Index in :attr:`synapses` of the plastic synapse."""
        if self.plasticity is None:
            return None
        p = self.plasticity
        return next(i for i, s in enumerate(self.synapses) if (s.pre, s.post) == (p.pre, p.post))

    def initial_weight(self) -> float | None:
        k = self.plastic_index()
        return None if k is None else self.synapses[k].weight


def load_circuit(name: str | Path = "associative", overrides: tuple[str, ...] = ()) -> CircuitSpec:
    """Load and validate a circuit file (a path or a name in ``circuits/``).

    ``--set circuit.KEY=VALUE`` overrides apply (``circuit.plasticity.eta=0.02``).
    """
    path = resolve(name, "circuits")
    raw = apply_overrides(load_toml(path), overrides, "circuit", str(path))
    used = [o for o in overrides if o.split("=", 1)[0].strip().startswith("circuit.")]
    source = f"{path} (with --set {' --set '.join(used)})" if used else str(path)
    return build(CircuitSpec, raw, source, "circuit")
