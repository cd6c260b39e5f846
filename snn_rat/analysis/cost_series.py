"""The cost report over robot time: effective ACs per second by presynaptic population, in
bins, from the same spikes and weights as :func:`snn_rat.analysis.cost.phase_cost` (what
``cost.png``, :mod:`snn_rat.plots.cost`, draws)."""

from __future__ import annotations

import numpy as np

from ..model.circuit import CircuitSpec
from .cost import acs_per_activation, layers, spike_steps


def acs_by_population(spec: CircuitSpec, weights, spike_i, spike_t, duration_s: float, tick_t=None,
                      plastic_w=None, bin_s: float = 1.0) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Effective ACs per second of robot time (operations/s) in bins of ``bin_s`` seconds
    (the last one shorter where the phase is), by the population of the presynaptic
    neuron: ``(start_s, width_s, {population: ACs/s per bin})``, every population with a
    synapse leaving it; ``sum(rate * width_s)`` over the populations and bins is the
    phase's effective AC count (:func:`snn_rat.analysis.cost.phase_cost`'s ``synops.effective_acs``)."""
    dt = spec.dt_s
    n_steps = int(round(duration_s / dt))
    per_bin = max(1, int(round(bin_s / dt)))
    n_bins = -(-n_steps // per_bin)
    start = np.arange(n_bins) * per_bin
    width = (np.minimum(start + per_bin, n_steps) - start) * dt
    ls = layers(spec, weights)
    idx, steps = spike_steps(spike_i, spike_t, dt, n_steps)
    per = acs_per_activation(ls, idx, steps, dt, tick_t, plastic_w)
    pres = {i for lay in ls for i in lay.pre_idx}
    out = {}
    for pop, members in spec.populations().items():
        if pres & set(members):
            mine = np.isin(idx, members)
            counts = np.bincount(steps[mine] // per_bin, weights=per[mine], minlength=n_bins)[:n_bins]
            out[pop] = counts / width
    return start * dt, width, out
