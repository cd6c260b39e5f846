"""The ``xylo`` backend: a frozen circuit on ``XyloSim`` in the closed loop.

The circuit's input neurons (no synapse drives them: the encoder's sensor neurons) stay on
the host, stepped as Brian2 steps them (:mod:`snn_rat.backends.brian2`; exact integration,
``v_rest = 0`` here as in the circuit files)::

    v <- (v_rest + I) + (v - v_rest - I) exp(-dt / tau_m)     (not while refractory)
    spike if v > v_th: v <- v_reset, refractory for round(t_ref / dt) steps

with the drives ``I`` the loop writes each tick (:meth:`XyloBackend.set_drives`); their
spikes of each control period are one raster into a persistent ``XyloSim``
(:class:`snn_rat.backends.xylo_env.XyloProcess`, in the Xylo side environment), which runs
the mapped driven neurons (:func:`snn_rat.backends.xylo.map_circuit`) on from its state and
gives back their spikes, which the loop reads with :meth:`XyloBackend.take_spike_counts`.
Xylo has no on-chip learning: :meth:`XyloBackend.reset` refuses ``learning=True``, so
this backend runs frozen phases (a test or control phase with the learned weights).  A
driven neuron's drive must be 0 (Xylo's hidden neurons take no host current).
"""

from __future__ import annotations

import weakref
from typing import Callable

import numpy as np

from . import SpikeTrains


class XyloBackend:
    """The :class:`~snn_rat.backends.Backend` protocol over ``XyloSim`` for frozen phases;
    ``spec`` the circuit (:class:`~snn_rat.model.circuit.CircuitSpec`), ``graph`` its NIR
    graph or file (:func:`snn_rat.export.nir.roundtrip`), which is mapped."""

    @classmethod
    def build(cls, spec, ctx) -> "XyloBackend":
        """The backend of a run (:class:`snn_rat.backends.BuildContext`): the circuit's NIR
        graph, its time step and control period."""
        return cls(spec, graph=ctx.nir_graph("xylo"), dt_s=ctx.dt_s, tick_period_s=ctx.tick_period_s)

    def __init__(self, spec, *, graph=None, dt_s: float | None = None, tick_period_s: float = 0.05, env=None):
        from .fixed_point import parse_nir
        from .fixed_point.nir_circuit import read_graph
        from .xylo_env import XyloProcess

        if graph is None:
            raise ValueError("the xylo backend is built from the circuit's NIR graph: pass graph= (a nir.NIRGraph "
                             "or a NIR file; snn_rat.export.nir.roundtrip(spec) writes and reads one)")
        self.circuit = parse_nir(read_graph(graph))
        self.spec = spec
        self.names = tuple(spec.names)
        self.dt_s = float(spec.dt_s if dt_s is None else dt_s)
        self.tick_period_s = tick_period_s
        driven = {self.names.index(s.post) for s in spec.synapses}
        self._inputs = np.array([k for k in range(len(self.names)) if k not in driven], dtype=int)
        lif = [spec.neurons[k].lif(spec.lif) for k in self._inputs]
        self._decay = np.exp(-self.dt_s / np.array([p.tau_m_s for p in lif]))
        self._v_rest = np.array([p.v_rest for p in lif])
        self._v_th = np.array([p.v_threshold for p in lif])
        self._v_reset = np.array([p.v_reset for p in lif])
        self._refr = np.array([int(round(p.refractory_s / self.dt_s)) for p in lif])
        self._proc = XyloProcess(env)
        weakref.finalize(self, self._proc.close)
        self.xmap = None
        self.reset()

    def reset(self, weights: np.ndarray | None = None, learning: bool = False) -> None:
        """Map the circuit at ``weights`` (spec order; the file's by default) and load it into
        a fresh simulator; the input neurons at rest.  ``learning`` must be ``False``."""
        from dataclasses import replace

        from .xylo import map_circuit

        if learning:
            raise ValueError("the xylo backend has no on-chip learning: it runs frozen phases only "
                             "(plasticity = false)")
        self._w = np.array(self.spec.initial_weights() if weights is None else weights, dtype=float)
        self.xmap = map_circuit(replace(self.circuit, weights=self._w.copy()))
        if tuple(self.xmap.names) != self.names:
            raise ValueError(f"the mapped circuit's neurons {self.xmap.names} are not the spec's {self.names}")
        self._proc.load(self.xmap.spec)
        self._hidden = np.array([self.names.index(n) for n in self.xmap.neurons], dtype=int)
        self._v = self._v_rest.copy()
        self._since = np.full(len(self._inputs), 10 ** 9)       # steps since each input's last spike
        self._drive = np.zeros(len(self.names))
        self._counts = np.zeros(len(self.names))
        self.t_step = 0
        self._stop_requested = False

    def set_drives(self, values: np.ndarray) -> None:
        """Every neuron's drive ``I`` (spec order); a driven neuron's must be 0."""
        values = np.asarray(values, dtype=float)
        if np.any(values[self._hidden] != 0):
            raise ValueError("the xylo backend drives only the circuit's input neurons")
        self._drive = values.copy()

    def take_spike_counts(self) -> np.ndarray:
        """Spikes of each neuron since the last call (and reset the counters)."""
        out, self._counts = self._counts, np.zeros(len(self.names))
        return out

    def weights(self) -> np.ndarray:
        return self._w.copy()

    def plastic_weights(self) -> np.ndarray:
        return self._w[self.spec.plastic_indices()].copy()

    def snapshot(self) -> dict[str, np.ndarray]:
        """The input neurons' membranes (the driven ones' are Xylo's integers: NaN here),
        drives and weights (spec order)."""
        v = np.full(len(self.names), np.nan)
        v[self._inputs] = self._v
        return {"t_s": np.array(self.t_step * self.dt_s), "v": v, "I": self._drive.copy(), "weights": self.weights()}

    def stop(self) -> None:
        """End the current :meth:`run` after the time step under way (call from the tick)."""
        self._stop_requested = True

    def _input_steps(self, n: int) -> np.ndarray:
        """``n`` steps of the input neurons at constant drives: their spike raster."""
        I = self._drive[self._inputs]
        raster = np.zeros((n, len(self._inputs)), np.int64)
        for s in range(n):
            free = self._since >= self._refr
            target = self._v_rest + I
            self._v = np.where(free, target + (self._v - target) * self._decay, self._v)
            fired = free & (self._v > self._v_th)
            self._v[fired] = self._v_reset[fired]
            self._since = np.where(fired, 0, self._since) + 1
            raster[s] = fired
        return raster

    def run(self, duration_s: float, tick: Callable[[float], None] | None = None,
            tick_period_s: float | None = None) -> SpikeTrains:
        """Simulate ``duration_s``, calling ``tick(t_s)`` at the start of every control
        period; each period's input spikes go to ``XyloSim`` as one raster."""
        if tick_period_s is not None and abs(tick_period_s - self.tick_period_s) > 1e-12:
            raise ValueError(f"this backend ticks every {self.tick_period_s} s (got {tick_period_s})")
        n_steps = int(round(duration_s / self.dt_s))
        per = int(round(self.tick_period_s / self.dt_s))
        step0 = self.t_step
        self._stop_requested = False
        steps, idx = [], []
        s = 0
        while s < n_steps:
            if tick is not None and s % per == 0:
                tick(self.t_step * self.dt_s)
            chunk = 1 if self._stop_requested else min(per - s % per, n_steps - s)
            raster = self._input_steps(chunk)
            hidden = self._proc.run(raster)[:, :len(self._hidden)]
            for cols, names in ((raster, self._inputs), (hidden, self._hidden)):
                st, c = np.nonzero(cols)
                for a, b in zip(st, c):
                    steps.extend([self.t_step + a] * int(cols[a, b]))
                    idx.extend([names[b]] * int(cols[a, b]))
                np.add.at(self._counts, names, cols.sum(0))
            self.t_step += chunk
            s += chunk
            if self._stop_requested:
                break
        order = np.argsort(np.array(steps, dtype=np.int64), kind="stable")
        self.last_spikes = SpikeTrains(i=np.array(idx, dtype=int)[order],
                                       t=(np.array(steps, dtype=float)[order] - step0) * self.dt_s)
        return self.last_spikes
