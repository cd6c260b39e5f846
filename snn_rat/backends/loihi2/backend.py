"""The closed-loop ``loihi2`` backend (:class:`Loihi2Backend`): the whole circuit, sensor
neurons included, in the :class:`~.engine.Engine` of Lava's fixed-point arithmetic."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .. import SpikeTrains
from ..fixed_point import FixedPointBackend, FixedPointFormat, parse_nir, read_graph
from .engine import Engine
from .mapping import VTH_SHIFT, DenseProcess, bias_of, map_circuit, quantise


class Loihi2Backend(FixedPointBackend):
    """The ``fixed_point`` backend with ``preset = "loihi2"``: the whole circuit, sensor
    neurons included (as ``LIF`` processes driven by their bias), in Lava's fixed-point
    arithmetic, closed loop, learning included.  Built from the circuit's NIR file as the
    ``fixed_point`` backend is; ``seed`` derives the learning rule's ``rng_seed`` (one per
    reset, so every phase starts its own streams)."""

    @classmethod
    def build(cls, spec, ctx) -> "Loihi2Backend":
        """The backend of a run (:class:`snn_rat.backends.BuildContext`): the circuit's NIR
        graph, the ``[fixed_point]`` table with its preset ``loihi2`` (Lava's widths are
        fixed, so the table holds nothing else), the run's seed for the rule's streams."""
        fmt = ctx.sections.get("fixed_point") or FixedPointFormat()
        if fmt.preset == "custom":
            fmt = replace(fmt, preset="loihi2")
        return cls(spec, dt_s=ctx.dt_s, tick_period_s=ctx.tick_period_s, graph=ctx.nir_graph("loihi2"),
                   fmt=fmt, seed=ctx.seed)

    def __init__(self, spec=None, *, graph=None, dt_s: float | None = None, tick_period_s: float = 0.05,
                 fmt=None, seed: int = 0):
        from ...core import seeding

        if graph is None:
            raise ValueError("the loihi2 preset is built from the circuit's NIR graph: pass graph= (a nir.NIRGraph "
                             "or a NIR file)")
        c = parse_nir(read_graph(graph))
        if spec is not None and tuple(spec.names) != c.names:
            raise ValueError(f"the NIR graph's neurons {c.names} are not the circuit's {tuple(spec.names)}")
        if dt_s is not None and abs(float(dt_s) - c.dt_s) > 1e-12:
            raise ValueError(f"the loihi2 preset steps at the NIR file's dt = {c.dt_s} s (got dt_s = {dt_s})")
        self.circuit = c
        self.lava = map_circuit(c, inputs="lif")
        self.fmt = fmt
        self.names = c.names
        self.dt_s = c.dt_s
        self.tick_period_s = tick_period_s
        self._seed, self._seeding = seed, seeding
        self.engine = Engine(self.lava)
        self._spec_of = [c.names.index(nm) for nm in self.engine.flat_names]
        self._lif_of = [p for p in self.lava.lifs for _ in p.neurons]
        self._where: dict[int, tuple[DenseProcess, int, int]] = {}
        for d in self.lava.denses:
            for row, col, k in d.entries:
                self._where[k] = (d, row, col)
        self._plastic_k = [p["k"] for p in c.plastic]
        self.t_step = 0
        self.last_spikes = SpikeTrains(i=np.zeros(0, dtype=int), t=np.zeros(0))
        self.reset()

    def reset(self, weights: np.ndarray | None = None, learning: bool = False) -> None:
        """Membranes and traces at 0, drives off, weights (spec order, the NIR file's by
        default) as Lava's 8-bit integers, and the learning rule's streams anew."""
        c = self.circuit
        w = c.weights if weights is None else np.asarray(weights, dtype=float)
        if w.shape != c.weights.shape:
            raise ValueError(f"weights must have one value per synapse ({c.weights.size}), got {w.shape}")
        if not np.all(np.isfinite(w)) or np.any(w < 0):
            raise ValueError(f"the loihi2 preset holds finite excitatory weights only (got {w.tolist()})")
        self._resets = getattr(self, "_resets", -1) + 1
        rng_seed = int(self._seeding.rng(self._seed, f"loihi2/rng_seed/{self._resets}").integers(0, 2 ** 30))
        ints = {}
        for d in self.lava.denses:
            if d.port == "third":                 # the teacher's spikes: no synapse of the circuit
                ints[d.name] = d.weights.copy()
                continue
            post = self.lava.lif(d.post)
            W = np.zeros_like(d.weights)
            for row, col, k in d.entries:
                W[row, col] = quantise(w[k], post.beta * post.vth, d.weight_exp)
            ints[d.name] = W
        self.engine.rng_seed = rng_seed
        self.engine.reset(ints)
        self.engine.bias = [0] * self.engine.n
        self._drive = np.zeros(len(c.names))
        self._counts = [0] * len(c.names)
        self.learning = bool(learning)

    def set_drives(self, values: np.ndarray) -> None:
        """Every neuron's drive ``I`` (spec order), as Lava's ``bias_mant << bias_exp``.

        The encoder's drive is for the circuit's neuron, refractory for ``t_ref`` after a
        spike (``v`` held for ``R - 1`` steps, ``R = t_ref / dt``, as Brian2 and the
        ``fixed_point`` backend hold it); Lava's LIF is never refractory, so a drive above
        threshold is remapped to keep the period asked for: with
        ``q = ln((I - v_reset) / (I - theta))`` (the climb from reset to threshold, in
        ``tau_m``), ``q' = q + (R - 1) dt / tau_m`` and ``I' = (theta e^q' - v_reset) / (e^q' - 1)``."""
        values = np.asarray(values, dtype=float)
        self._drive = values.copy()
        c = self.circuit
        bias = self.engine.bias
        for f, s in enumerate(self._spec_of):
            i = float(values[s]) + float(c.v_leak[s])
            theta, reset, ref = float(c.v_threshold[s]), float(c.v_reset[s]), float(c.refractory_s[s])
            held = max(int(round(ref / self.dt_s)) - 1, 0)
            if held and i > theta:
                q = math.log((i - reset) / (i - theta)) + held * self.dt_s / float(c.tau_s[s])
                eq = math.exp(min(q, 700.0))
                i = (theta * eq - reset) / (eq - 1.0)
            bias[f] = bias_of(i, self._lif_of[f])

    def _weight(self, k: int) -> float:
        d, row, col = self._where[k]
        return float(self.lava.weight_value(d, row, col, self.engine.W[d.name][row][col]))

    def weights(self) -> np.ndarray:
        return np.array([self._weight(k) for k in range(len(self.circuit.weights))])

    def plastic_weights(self) -> np.ndarray:
        return np.array([self._weight(k) for k in self._plastic_k])

    def integer_state(self) -> dict[str, np.ndarray]:
        """The raw integers (spec order): membranes, biases, the weights, and per plastic
        synapse (the circuit's order) its pre and post trace."""
        e = self.engine
        v = np.zeros(len(self.names), dtype=np.int64)
        b = np.zeros(len(self.names), dtype=np.int64)
        for f, s in enumerate(self._spec_of):
            v[s], b[s] = e.v[f], e.bias[f]
        W = np.array([self.engine.W[d.name][r][col] for d, r, col in (self._where[k] for k in range(len(self._where)))],
                     dtype=np.int64)
        where = [self._where[k] for k in self._plastic_k]
        return {"v": v, "bias": b, "weights": W,
                "pre_trace": np.array([e.X[d.name][col] for d, _, col in where], dtype=np.int64),
                "post_trace": np.array([e.Y[d.name][row] for d, row, _ in where], dtype=np.int64)}

    def snapshot(self) -> dict[str, np.ndarray]:
        """Membranes (in units of the threshold), drives, weights and traces (in spikes)."""
        e = self.engine
        v = np.zeros(len(self.names))
        for f, s in enumerate(self._spec_of):
            v[s] = e.v[f] / float(self._lif_of[f].vth << VTH_SHIFT)
        n_syn = len(self.circuit.weights)
        x, y = np.zeros(n_syn), np.zeros(n_syn)
        for d in e.learners:
            for row, col, k in d.entries:
                x[k], y[k] = e.X[d.name][col], e.Y[d.name][row]
        return {"t_s": np.array(self.t), "v": v, "I": self._drive.copy(), "weights": self.weights(),
                "pre_trace": x, "post_trace": y}

    def _steps(self, n_steps: int, spike_steps: list, spike_idx: list) -> None:
        step = self.t_step
        counts, spec_of, eng, learning = self._counts, self._spec_of, self.engine, self.learning
        try:
            for _ in range(n_steps):
                for f in eng.step(None, learning):
                    s = spec_of[f]
                    counts[s] += 1
                    spike_steps.append(step)
                    spike_idx.append(s)
                step += 1
        finally:
            self.t_step = step
