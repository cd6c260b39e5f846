"""What the circuit is, as data: named neurons, their parameters with units, synapses and
the plastic synapses.  No simulator and no sensor here: which sensor drives which neuron
is the experiment's business (:mod:`snn_rat.interface.bindings`); the Brian2 builder is
:mod:`snn_rat.backends.brian2`.

Neuron model: leaky integrate-and-fire with a dimensionless membrane variable ``v``
measured in units of the firing threshold's distance from rest::

    tau_m dv/dt = -(v - v_rest) + I          (between spikes, not while refractory)
    v > v_threshold  ->  spike, v = v_reset, refractory for refractory_s

``I`` is the sensor drive (dimensionless, the voltage it would hold ``v`` at), written by
the tick.  A synapse ``pre -> post`` of weight ``w`` makes ``v_post += w`` when ``pre``
spikes (a current pulse shorter than ``dt``: the "delta" synapse most neuromorphic chips
implement), after ``delay_s``.  Each plastic synapse follows its ``rule``: Oja's
(``"oja"``, the default and the paper's: :mod:`snn_rat.model.oja`) or the error-driven
three-factor rule (``"error"``, a spiking Rescorla-Wagner: :mod:`snn_rat.model.error_rule`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from ..core.resources import load_spec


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
    """One named neuron.  ``population`` groups neurons for export and plots (``grid_0``
    and ``grid_1`` are both ``grid``); by default it is the name without a trailing
    ``_<number>``.  Any LIF parameter given here replaces the circuit's default for this
    neuron."""

    name: str
    population: str = ""
    tau_m_s: float | None = None
    v_threshold: float | None = None
    v_reset: float | None = None
    refractory_s: float | None = None

    def validate(self, check) -> None:
        check.that(self.name.isidentifier(), "name", f"must be an identifier (got {self.name!r})")
        check.that(self.population == "" or self.population.isidentifier(), "population",
                   f"must be an identifier (got {self.population!r})")
        if self.tau_m_s is not None:
            check.that(self.tau_m_s > 0, "tau_m_s", f"must be > 0 (got {self.tau_m_s})")
        if self.refractory_s is not None:
            check.that(self.refractory_s >= 0, "refractory_s", f"must be >= 0 (got {self.refractory_s})")

    @property
    def group(self) -> str:
        """The population: ``population`` if given, else the name less a ``_<number>`` tail."""
        return self.population or re.sub(r"_\d+$", "", self.name)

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


RULES = ("oja", "error")


@dataclass(frozen=True)
class OjaSpec:
    """One plastic synapse ``pre -> post`` and its learning rule, in spike form.

    ``rule = "oja"`` (:mod:`snn_rat.model.oja`): at each post spike
    ``w += eta (x - y w)``, ``x``/``y`` the pre/post traces (time constants
    ``tau_pre_s``/``tau_post_s``, s).

    ``rule = "error"`` (:mod:`snn_rat.model.error_rule`): at each pre spike
    ``w += eta (gain r - y - decay w)``, ``r`` the trace of the ``teacher`` neuron's
    spikes (time constant ``tau_teacher_s``, s: the third factor, e.g. the bump's
    vibration) and ``y`` the post trace; the post neuron's own response, and with
    ``decay > 0`` the cue's own weight, are the prediction, so the weight stops growing
    when they predict the teacher and falls when the teacher stays away, below the post
    neuron's threshold too when ``decay > 0`` (``tau_pre_s`` is not used).

    Either way the weight is kept within ``[w_min, w_max]``."""

    pre: str
    post: str
    rule: str = "oja"
    eta: float = 0.01
    tau_pre_s: float = 0.5
    tau_post_s: float = 0.5
    w_min: float = 0.0
    w_max: float = 2.0
    teacher: str | None = None     # "error" only: the neuron whose spikes are the teaching signal
    gain: float = 1.0              # "error" only: the target, gain x the teacher's trace
    tau_teacher_s: float = 0.5     # "error" only: the teacher trace's time constant (s)
    decay: float = 0.0             # "error" only: the cue's own weight in the prediction (per pre spike)
    # keys added after runs were hashed: left out of the hash at their defaults
    HASH_NEUTRAL = {"teacher": None, "gain": 1.0, "tau_teacher_s": 0.5, "decay": 0.0}

    def validate(self, check) -> None:
        check.that(self.rule in RULES, "rule", f"must be one of {RULES} (got {self.rule!r})")
        check.positive(self, "eta", "tau_pre_s", "tau_post_s", "tau_teacher_s")
        check.that(self.w_max > self.w_min, "w_max", f"must be above w_min ({self.w_min})")
        if self.rule == "error":
            check.that(self.teacher is not None, "teacher",
                       "must name the neuron whose spikes teach an 'error' rule (e.g. \"vibration\")")
            check.positive(self, "gain")
            check.non_negative(self, "decay")
        else:
            for key, default in self.HASH_NEUTRAL.items():
                check.that(getattr(self, key) == default, key,
                           f"belongs to rule = 'error' (this synapse's rule is {self.rule!r})")


PlasticSpec = OjaSpec  # the name that says what it is: a plastic synapse of either rule


@dataclass(frozen=True)
class CircuitSpec:
    """Neurons, synapses, the list of plastic synapses (``[[plastic]]``) and LIF defaults."""

    name: str
    description: str = ""
    dt_s: float = 0.001
    lif: LifParams = field(default_factory=LifParams)
    neurons: tuple[NeuronSpec, ...] = ()
    synapses: tuple[SynapseSpec, ...] = ()
    plastic: tuple[OjaSpec, ...] = ()

    def validate(self, check) -> None:
        check.positive(self, "dt_s")
        check.that(len(self.neurons) > 0, "neurons", "must list at least one neuron")
        names = [n.name for n in self.neurons]
        seen = set()
        for i, n in enumerate(names):
            check.that(n not in seen, f"neurons[{i}].name", f"duplicates neuron {n!r}")
            seen.add(n)
        for i, n in enumerate(self.neurons):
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
        learned = set()
        for i, p in enumerate(self.plastic):
            check.that((p.pre, p.post) in pairs, f"plastic[{i}]",
                       f"names {p.pre} -> {p.post}, which is not in [[synapses]]")
            check.that((p.pre, p.post) not in learned, f"plastic[{i}]", f"duplicates {p.pre} -> {p.post}")
            learned.add((p.pre, p.post))
            if p.teacher is not None:
                check.that(p.teacher in seen, f"plastic[{i}].teacher",
                           f"names no neuron ({p.teacher!r}; neurons: {', '.join(names)})")
                check.that(p.teacher not in (p.pre, p.post), f"plastic[{i}].teacher",
                           f"must be a third neuron, not the synapse's own pre or post ({p.teacher!r})")

    # ---------------------------------------------------------------- queries

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(n.name for n in self.neurons)

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"circuit {self.name!r} has no neuron {name!r}") from None

    def populations(self) -> dict[str, list[int]]:
        """Neuron indices of each population, in spec order (populations in order of first
        appearance)."""
        out: dict[str, list[int]] = {}
        for k, n in enumerate(self.neurons):
            out.setdefault(n.group, []).append(k)
        return out

    def synapse_index(self, pre: str, post: str) -> int:
        for i, s in enumerate(self.synapses):
            if (s.pre, s.post) == (pre, post):
                return i
        raise KeyError(f"circuit {self.name!r} has no synapse {pre} -> {post}")

    def plastic_indices(self) -> list[int]:
        """Index in :attr:`synapses` of each plastic synapse, in ``[[plastic]]`` order."""
        return [self.synapse_index(p.pre, p.post) for p in self.plastic]

    def plastic_labels(self) -> list[str]:
        """``pre->post`` of each plastic synapse."""
        return [f"{p.pre}->{p.post}" for p in self.plastic]

    def initial_weights(self) -> list[float]:
        """Every synapse's weight as the file gives it, in spec order."""
        return [s.weight for s in self.synapses]

    def driven(self) -> set[str]:
        """Neurons some synapse projects onto; the others take their input from outside."""
        return {s.post for s in self.synapses}

    def projecting(self) -> set[str]:
        """Neurons with at least one outgoing synapse."""
        return {s.pre for s in self.synapses}


def load_circuit(name: str | Path = "associative", overrides: tuple[str, ...] = ()) -> CircuitSpec:
    """Load and validate a circuit file (a path or a name in ``circuits/``).

    ``--set circuit.KEY=VALUE`` overrides apply (``circuit.plastic[0].eta=0.02``).
    """
    return load_spec(CircuitSpec, name, "circuits", "circuit", overrides)[0]
