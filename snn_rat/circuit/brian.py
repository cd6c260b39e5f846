"""The circuit spec as one explicit ``brian2.Network`` (runtime mode).

All neurons live in one ``NeuronGroup`` and all synapses in one ``Synapses`` object (each
object costs a fixed overhead per time step, whatever its size), indexed by the spec's
names.  Inputs are written through raw arrays (:meth:`BrianCircuit.drive`), never through
unit-checked attribute writes, because the tick writes them 20 times per simulated
second.

Schedule within a step: state update, threshold, reset, synaptic effects (``on_pre``
before ``on_post``).  The reset is moved before the synapses (Brian2's default puts it
after them, so a jump arriving in the step its target fires would be wiped); a zero
``delay_s`` still reaches the target one step after the presynaptic spike (it is added
after the target's state update and threshold).  Refractoriness holds ``v`` (no leak, no
threshold) for ``refractory_s`` after a spike; jumps arriving then still add to ``v``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import brian2 as b2
import numpy as np

from .spec import CircuitSpec

LIF_EQUATIONS = """
dv/dt = (v_rest - v + I) / tau_m : 1 (unless refractory)
I : 1
tau_m : second (constant)
t_ref : second (constant)
v_rest : 1 (constant)
v_th : 1 (constant)
v_reset : 1 (constant)
nspk : 1
"""

SYNAPSE_MODEL = """
w : 1
plastic : 1 (constant)
eta : 1 (constant)
w_min : 1 (constant)
w_max : 1 (constant)
taux : second (constant)
tauy : second (constant)
learning : 1 (shared)
dx/dt = -x / taux : 1 (event-driven)
dy/dt = -y / tauy : 1 (event-driven)
"""
# Oja in spike form (snn_rat.circuit.oja): on a post spike, before its own trace increment
OJA_ON_POST = """
w = w + learning * plastic * (clip(w + eta * (x - y * w), w_min, w_max) - w)
y += 1
"""
ON_PRE_TRACE = "x += 1"


@dataclass
class PhaseSpikes:
    """Spikes of one run: neuron indices and times (s, from the start of the run)."""

    i: np.ndarray
    t: np.ndarray


class BrianCircuit:
    """Owns the Brian2 network of a :class:`~snn_rat.circuit.spec.CircuitSpec`.

    ``tick(t_s)`` (optional) is called at the start of every ``tick_period_s`` as a
    ``NetworkOperation``; it reads :meth:`take_spike_counts` and writes :meth:`drive`.
    """

    def __init__(self, spec: CircuitSpec, *, dt_s: float | None = None, seed: int = 0,
                 tick: Callable[[float], None] | None = None, tick_period_s: float = 0.05,
                 codegen: str = "cython"):
        b2.prefs.codegen.target = codegen
        b2.seed(seed)  # nothing in the circuit draws random numbers; seeded all the same
        self.spec = spec
        self.dt_s = spec.dt_s if dt_s is None else dt_s
        dt = self.dt_s * b2.second
        n = len(spec.neurons)
        self.index = {name: k for k, name in enumerate(spec.names)}
        self.G = b2.NeuronGroup(n, LIF_EQUATIONS, threshold="v > v_th", reset="v = v_reset\nnspk += 1",
                                refractory="t_ref", method="exact", dt=dt, name="neurons")
        # reset right after the threshold, before this step's synaptic inputs arrive: an
        # input in the step a neuron fires then counts towards the next spike instead of
        # being wiped by the reset (Brian2's default puts resets after synapses)
        self.G.resetter["spike"].when = "thresholds"
        self.G.resetter["spike"].order = 1
        lif = [nrn.lif(spec.lif) for nrn in spec.neurons]
        self.G.tau_m = np.array([p.tau_m_s for p in lif]) * b2.second
        self.G.t_ref = np.array([p.refractory_s for p in lif]) * b2.second
        self.G.v_rest = np.array([p.v_rest for p in lif])
        self.G.v_th = np.array([p.v_threshold for p in lif])
        self.G.v_reset = np.array([p.v_reset for p in lif])
        self.G.v = self.G.v_rest

        self.S = b2.Synapses(self.G, self.G, SYNAPSE_MODEL, on_pre=f"v_post += w\n{ON_PRE_TRACE}",
                             on_post=OJA_ON_POST, dt=dt, name="synapses")
        pre = np.array([self.index[s.pre] for s in spec.synapses], dtype=int)
        post = np.array([self.index[s.post] for s in spec.synapses], dtype=int)
        self.S.connect(i=pre, j=post)
        # Brian2 may order synapses differently from the spec: map spec order -> synapse index
        si, sj = np.asarray(self.S.i[:]), np.asarray(self.S.j[:])
        self.syn_index = np.array([int(np.flatnonzero((si == a) & (sj == b))[0]) for a, b in zip(pre, post)])
        self.S.delay[self.syn_index] = np.array([s.delay_s for s in spec.synapses]) * b2.second
        self.S.w_min = -np.inf
        self.S.w_max = np.inf
        self.S.taux = 1 * b2.second
        self.S.tauy = 1 * b2.second
        self.plastic = spec.plastic_index()
        if self.plastic is not None:
            p, k = spec.plasticity, int(self.syn_index[self.plastic])
            self.S.plastic[k] = 1
            self.S.eta[k] = p.eta
            self.S.w_min[k] = p.w_min
            self.S.w_max[k] = p.w_max
            self.S.taux[k] = p.tau_pre_s * b2.second
            self.S.tauy[k] = p.tau_post_s * b2.second
        self.spikes = b2.SpikeMonitor(self.G, name="spikes")
        objects = [self.G, self.S, self.spikes]
        if tick is not None:
            self.op = b2.NetworkOperation(lambda: tick(self.t), dt=tick_period_s * b2.second,
                                          when="start", name="tick")
            objects.append(self.op)
        self.net = b2.Network(*objects)
        # raw views: writes to these arrays reach the simulation without unit checks
        self._I = self.G.variables["I"].get_value()
        self._nspk = self.G.variables["nspk"].get_value()
        self._w = self.S.variables["w"].get_value()
        self.reset_state(weights=None, learning=False)

    # ------------------------------------------------------------------ state

    def reset_state(self, weights: np.ndarray | None = None, learning: bool = False) -> None:
        """Membrane at rest, traces and counters at zero, drives off; ``weights`` in spec
        order (the circuit file's by default)."""
        self.G.v = self.G.v_rest
        self._I[:] = 0.0
        self._nspk[:] = 0.0
        self.S.x = 0
        self.S.y = 0
        w = np.array([s.weight for s in self.spec.synapses]) if weights is None else np.asarray(weights, float)
        self._w[self.syn_index] = w
        self.S.learning = 1.0 if learning else 0.0

    def drive(self, values: np.ndarray) -> None:
        """Set every neuron's drive ``I`` (raw write, spec order)."""
        self._I[:] = values

    def take_spike_counts(self) -> np.ndarray:
        """Spikes of each neuron since the last call (and reset the counters)."""
        out = self._nspk.copy()
        self._nspk[:] = 0.0
        return out

    def weights(self) -> np.ndarray:
        """Current synaptic weights in spec order."""
        return self._w[self.syn_index].copy()

    def plastic_weight(self) -> float:
        if self.plastic is None:
            raise ValueError(f"circuit {self.spec.name!r} has no plastic synapse")
        return float(self._w[self.syn_index[self.plastic]])

    @property
    def t(self) -> float:
        return float(self.net.t / b2.second)

    def run(self, duration_s: float) -> PhaseSpikes:
        """One ``Network.run`` of ``duration_s``; returns the spikes it produced (also
        kept in :attr:`last_spikes`, which holds the spikes so far if the run is interrupted)."""
        n0 = self.spikes.num_spikes
        t0 = self.t
        try:
            self.net.run(duration_s * b2.second)
        finally:
            i = np.asarray(self.spikes.i[n0:], dtype=int)
            t = np.asarray(self.spikes.t[n0:] / b2.second) - t0
            self.last_spikes = PhaseSpikes(i=i, t=t)
        return self.last_spikes
