"""The ``fixed_point`` backend itself: :class:`FixedPointBackend` steps the integer
circuit of a NIR graph (:mod:`.nir_circuit`) in the format of :mod:`.arithmetic`, as
:mod:`snn_rat.backends.fixed_point` describes."""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from .. import SpikeTrains
from .arithmetic import FixedPointFormat, coefficient, decay_steps, shift_round
from .nir_circuit import parse_nir, read_graph


class FixedPointBackend:
    """The :class:`~snn_rat.backends.Backend` protocol over the integer circuit of a NIR
    graph (see :mod:`snn_rat.backends.fixed_point`).  ``graph``: a ``nir.NIRGraph`` or the
    path of a NIR file; ``spec`` (optional) must name the same neurons; ``seed`` seeds the
    rounding stream."""

    @classmethod
    def build(cls, spec, ctx) -> "FixedPointBackend":
        """The backend of a run (:class:`snn_rat.backends.BuildContext`): the circuit's NIR
        graph, the experiment's ``[fixed_point]`` table as its format, the run's seed for
        its rounding stream."""
        return cls(spec, dt_s=ctx.dt_s, tick_period_s=ctx.tick_period_s, graph=ctx.nir_graph("fixed_point"),
                   fmt=ctx.sections.get("fixed_point"), seed=ctx.seed)

    def __init__(self, spec=None, *, graph=None, dt_s: float | None = None, tick_period_s: float = 0.05,
                 fmt: FixedPointFormat | None = None, seed: int = 0):
        from ...core import seeding

        if graph is None:
            raise ValueError("the fixed_point backend is built from the circuit's NIR graph: pass graph= (a "
                             "nir.NIRGraph or a NIR file; snn_rat.export.nir.roundtrip(spec) writes and reads one)")
        self.circuit = c = parse_nir(read_graph(graph))
        if spec is not None and tuple(spec.names) != c.names:
            raise ValueError(f"the NIR graph's neurons {c.names} are not the circuit's {tuple(spec.names)}")
        self.fmt = fmt or FixedPointFormat()
        self.names = c.names
        self.dt_s = c.dt_s if dt_s is None else float(dt_s)
        self.tick_period_s = tick_period_s
        self._seed, self._seeding = seed, seeding
        f = self.fmt
        dt = self.dt_s
        self.D = f.decay_bits
        one = 1 << self.D
        self.S = 1 << (f.membrane_bits - 1 - f.membrane_headroom_bits)
        self.v_max = (1 << (f.membrane_bits - 1)) - 1
        dv = [decay_steps(t, dt, self.D, f"neuron {nm}", floor=True) for t, nm in zip(c.tau_s, c.names)]
        self._a = [one - d for d in dv]                       # v <- v * a >> D
        self._beta = np.array(self._a, dtype=float) / one     # beta' of each neuron
        self._bias_scale = self.S * np.array(dv, dtype=float) / one
        self._theta = [int(round(x * self.S)) for x in c.v_threshold]
        self._v_reset = [int(round(x * self.S)) for x in c.v_reset]
        self._v_rest = [int(round(x * self.S)) for x in c.v_leak]
        self._refractory = [max(int(round(r / dt)), 0) for r in c.refractory_s]   # R, in steps
        # chip units per unit of jump weight, per synapse: beta' of the target times S
        self._scale = self._beta[c.post] * self.S
        self._groups: dict[str, list[int]] = {}
        for k, g in enumerate(c.group):
            self._groups.setdefault(g, []).append(k)
        self._plastic_k = [p["k"] for p in c.plastic]
        plastic_of = {p["k"]: p for p in c.plastic}
        self._signed = {g: any(c.weights[k] < 0 or (k in plastic_of and plastic_of[k]["w_min"] < 0) for k in ks)
                        for g, ks in self._groups.items()}
        for p in c.plastic:
            if not (math.isfinite(p["w_min"]) and math.isfinite(p["w_max"])):
                raise ValueError(f"plastic synapse {c.names[c.pre[p['k']]]}->{c.names[c.post[p['k']]]}: the "
                                 f"fixed_point backend needs finite w_min and w_max (they fix the weight's exponent)")
        tb = f.trace_bits
        self._trace_max = (1 << tb) - 1
        self._impulse = max(1, int(self._trace_max // f.trace_max_spikes))
        self._trace_a = []
        for p in c.plastic:   # the first trace: the pre's (Oja) or the teacher's (error rule)
            pre, post = c.names[c.pre[p["k"]]], c.names[c.post[p["k"]]]
            first = ("tau_pre_s", "pre") if p["rule"] == "oja" else ("tau_teacher_s", "teacher")
            ax = one - decay_steps(p[first[0]], dt, self.D, f"{first[1]} trace of {pre}->{post}")
            ay = one - decay_steps(p["tau_post_s"], dt, self.D, f"post trace of {pre}->{post}")
            self._trace_a.append((ax, ay))
        self.t_step = 0
        self.last_spikes = SpikeTrains(i=np.zeros(0, dtype=int), t=np.zeros(0))
        self.reset()

    # ------------------------------------------------------------------ state

    def _mantissa_range(self, group: str) -> tuple[int, int]:
        bits = self.fmt.weight_bits
        if self._signed[group]:
            top = (1 << (bits - 1)) - 1
            return -top, top
        return 0, (1 << bits) - 1

    def reset(self, weights: np.ndarray | None = None, learning: bool = False) -> None:
        """Membranes at rest, traces and counters at zero, drives off; ``weights`` (spec
        order, the NIR file's by default) quantised to each group's format."""
        c = self.circuit
        w = c.weights if weights is None else np.asarray(weights, dtype=float)
        self._check_weights(w)
        self._restart_rounding_stream()
        self._quantise_weights(w)
        self._reset_state(learning)
        self._set_learning_coefficients()

    def _check_weights(self, w: np.ndarray) -> None:
        """Refuse weights of the wrong shape, non-finite ones, and a negative weight in a
        group that the NIR file makes excitatory only."""
        c = self.circuit
        if w.shape != c.weights.shape:
            raise ValueError(f"weights must have one value per synapse ({c.weights.size}), got {w.shape}")
        if not np.all(np.isfinite(w)):
            raise ValueError(f"weights must be finite (got {w.tolist()})")
        for g, ks in self._groups.items():
            bad = [k for k in ks if w[k] < 0 and not self._signed[g]]
            if bad:
                raise ValueError(f"synapse group {g!r} is excitatory only in the NIR file (unsigned mantissas); "
                                 f"it cannot hold the negative weight {w[bad[0]]} of synapse "
                                 f"{c.names[c.pre[bad[0]]]}->{c.names[c.post[bad[0]]]}")

    def _restart_rounding_stream(self) -> None:
        """A new rounding stream for this reset: it restarts at every reset, so a phase's
        draws do not depend on how many the phases before it made."""
        self._resets = getattr(self, "_resets", -1) + 1
        self._rng = self._seeding.rng(self._seed, f"fixed_point/rounding/{self._resets}")

    def _quantise_weights(self, w: np.ndarray) -> None:
        """Each synapse's mantissa ``m`` and its group's exponent ``e`` for the jump
        weights ``w``: the smallest exponent that holds the group's largest weight (for a
        plastic synapse, the larger of ``|w_min|``, ``|w_max|``)."""
        c = self.circuit
        self._m = [0] * len(w)
        self._e = [0] * len(w)
        plastic = {p["k"]: p for p in c.plastic}
        for g, ks in self._groups.items():
            lo, hi = self._mantissa_range(g)
            tops = [max(abs(plastic[k]["w_min"]), abs(plastic[k]["w_max"])) if k in plastic else abs(w[k])
                    for k in ks]
            top = max(t * self._scale[k] for t, k in zip(tops, ks))
            e = max(0, math.ceil(math.log2(top / hi))) if top > 0 else 0
            for k in ks:
                self._m[k] = int(min(max(round(w[k] * self._scale[k] / 2.0 ** e), lo), hi))
                self._e[k] = e

    def _reset_state(self, learning: bool) -> None:
        """The wiring, the integer weights ``m 2^e``, membranes at rest, refractory
        counters, inputs, traces and spike counters at zero, the drives off."""
        c = self.circuit
        n = len(c.names)
        # out[i]: (target, synapse) of every synapse leaving neuron i
        self._out = [[] for _ in range(n)]
        for k, (i, j) in enumerate(zip(c.pre, c.post)):
            self._out[int(i)].append((int(j), k))
        self._w_int = [m << e for m, e in zip(self._m, self._e)]
        self._v = list(self._v_rest)
        self._ref = [0] * n
        self._u = [0] * n          # inputs for the next step (spikes of this one)
        self._bias = [int(round(x * s)) for x, s in zip(c.v_leak, self._bias_scale)]
        self._drive = np.zeros(n)
        self._counts = [0] * n
        self.learning = bool(learning)
        self._X = [0] * len(c.plastic)
        self._Y = [0] * len(c.plastic)

    def _set_learning_coefficients(self) -> None:
        """Each plastic synapse's learning rule as integers (``A``, ``B`` and the shift of
        the accumulator, the mantissa bounds from ``w_min``, ``w_max``), and its mantissa
        clipped to those bounds."""
        c = self.circuit
        self._coef = []
        for p, k in zip(c.plastic, self._plastic_k):
            j = int(c.post[k])
            lo, hi = self._mantissa_range(c.group[k])
            step = 2.0 ** self._e[k] / self._scale[k]   # one mantissa step in w
            # Oja: dm = A X - B Y m at a post spike; error rule: dm = A R - B Y - C m at a pre spike
            unit = self._beta[j] * p["eta"] * self.S / (2.0 ** self._e[k] * self._impulse)  # dw = eta -> dm
            a_m, a_s = coefficient(unit * p.get("gain", 1.0), self.fmt.coefficient_bits)
            b_m, b_s = coefficient(p["eta"] / self._impulse if p["rule"] == "oja" else unit,
                                   self.fmt.coefficient_bits)
            # the error rule's decay: dw = -eta decay w -> dm = -C m (no decay: C = 0, shift 0)
            c_m, c_s = coefficient(p["eta"] * p.get("decay", 0.0), self.fmt.coefficient_bits)
            shift = max(0, -a_s, -b_s, -c_s)
            if shift > 62:
                raise ValueError(f"plastic synapse {k}: the learning rule's coefficients need a {shift}-bit "
                                 f"accumulator; raise fixed_point.coefficient_bits or eta")
            self._coef.append({"a": a_m << (a_s + shift), "b": b_m << (b_s + shift),
                               "c": c_m << (c_s + shift), "shift": shift,
                               "lo": max(lo, math.ceil(p["w_min"] / step - 1e-9)),
                               "hi": min(hi, math.floor(p["w_max"] / step + 1e-9)),
                               "pre": int(c.pre[k]), "post": j, "k": k, "error": p["rule"] == "error",
                               "teacher": p.get("teacher", -1)})
            self._m[k] = min(max(self._m[k], self._coef[-1]["lo"]), self._coef[-1]["hi"])
            self._w_int[k] = self._m[k] << self._e[k]

    def set_drives(self, values: np.ndarray) -> None:
        """Every neuron's drive ``I`` (spec order), as the integer bias ``b``."""
        values = np.asarray(values, dtype=float)
        self._drive = values.copy()
        self._bias = np.rint((values + self.circuit.v_leak) * self._bias_scale).astype(np.int64).tolist()

    def take_spike_counts(self) -> np.ndarray:
        """Spikes of each neuron since the last call (and reset the counters)."""
        out = np.array(self._counts, dtype=float)
        self._counts = [0] * len(self._counts)
        return out

    def _weight(self, k: int) -> float:
        return self._w_int[k] / self._scale[k]

    def weights(self) -> np.ndarray:
        """Every synapse's weight in spec order, as the circuit's jump ``w`` (from ``m 2^e``)."""
        return np.array([self._weight(k) for k in range(len(self._w_int))])

    def plastic_weights(self) -> np.ndarray:
        return np.array([self._weight(k) for k in self._plastic_k])

    def integer_state(self) -> dict[str, np.ndarray]:
        """The raw integers: membranes, mantissas, exponents, traces."""
        return {"v": np.array(self._v, dtype=np.int64), "mantissa": np.array(self._m, dtype=np.int64),
                "exponent": np.array(self._e, dtype=np.int64), "pre_trace": np.array(self._X, dtype=np.int64),
                "post_trace": np.array(self._Y, dtype=np.int64), "bias": np.array(self._bias, dtype=np.int64)}

    def snapshot(self) -> dict[str, np.ndarray]:
        """Membranes, drives, traces and weights (spec order) in the circuit's units."""
        n_syn = len(self._w_int)
        x, y = np.zeros(n_syn), np.zeros(n_syn)
        for q, k in enumerate(self._plastic_k):
            x[k], y[k] = self._X[q] / self._impulse, self._Y[q] / self._impulse
        return {"t_s": np.array(self.t), "v": np.array(self._v, dtype=float) / self.S, "I": self._drive.copy(),
                "weights": self.weights(), "pre_trace": x, "post_trace": y}

    def stop(self) -> None:
        """End the current :meth:`run` after the time step under way (call from the tick)."""
        self._stop_requested = True

    @property
    def t(self) -> float:
        return self.t_step * self.dt_s

    # ------------------------------------------------------------------ simulation

    def run(self, duration_s: float, tick: Callable[[float], None] | None = None,
            tick_period_s: float | None = None) -> SpikeTrains:
        """Simulate ``duration_s``, calling ``tick(t_s)`` at the start of every control
        period; returns the spikes (also :attr:`last_spikes`, kept if the run is cut)."""
        if tick_period_s is not None and abs(tick_period_s - self.tick_period_s) > 1e-12:
            raise ValueError(f"this backend ticks every {self.tick_period_s} s (got {tick_period_s})")
        n_steps = int(round(duration_s / self.dt_s))
        per = int(round(self.tick_period_s / self.dt_s))
        step0 = self.t_step
        self._stop_requested = False
        steps: list[int] = []
        idx: list[int] = []
        try:
            s = 0
            while s < n_steps:
                if tick is not None and s % per == 0:
                    tick(self.t)
                chunk = 1 if self._stop_requested else min(per - s % per, n_steps - s)
                self._steps(chunk, steps, idx)
                s += chunk
                if self._stop_requested:
                    break
        finally:
            self.last_spikes = SpikeTrains(i=np.array(idx, dtype=int),
                                           t=(np.array(steps, dtype=float) - step0) * self.dt_s)
        return self.last_spikes

    def _steps(self, n_steps: int, spike_steps: list, spike_idx: list) -> None:
        """``n_steps`` steps of the integer circuit at constant drives."""
        D = self.D
        v, ref, u, bias = self._v, self._ref, self._u, self._bias
        a, theta, v_reset, refractory = self._a, self._theta, self._v_reset, self._refractory
        out, w_int, counts = self._out, self._w_int, self._counts
        v_max, v_min = self.v_max, -self.v_max
        n = len(v)
        rng_list = None
        learn = self.learning and self._coef
        if learn and self.fmt.rounding == "stochastic":
            rng_list = self._rng.integers(0, 1 << D, size=(n_steps, 2 * len(self._coef))).tolist()
        half = 1 << (D - 1)
        r_v = half if self.fmt.membrane_rounding == "nearest" else 0
        step = self.t_step
        try:
            for s in range(n_steps):
                fired = None
                for i in range(n):
                    r = ref[i]
                    if r > 1:       # held: no decay, no bias, no threshold, inputs dropped
                        ref[i] = r - 1
                        continue
                    q = v[i] * a[i]
                    x = ((q + r_v) >> D if q >= 0 else -((r_v - q) >> D)) + bias[i]
                    if r:           # the last refractory step: it integrates, but drops inputs
                        ref[i] = 0
                    else:
                        x += u[i]
                    if x > v_max:
                        x = v_max
                    elif x < v_min:
                        x = v_min
                    if x > theta[i]:
                        x = v_reset[i]
                        ref[i] = refractory[i]
                        if fired is None:
                            fired = [i]
                        else:
                            fired.append(i)
                    v[i] = x
                u = [0] * n
                if fired is not None:
                    for i in fired:
                        counts[i] += 1
                        spike_steps.append(step)
                        spike_idx.append(i)
                        for j, k in out[i]:
                            u[j] += w_int[k]
                if learn:
                    self._learn(fired, rng_list[s] if rng_list is not None else None, half)
                step += 1
        finally:  # an interrupt between steps leaves a consistent state
            self._u = u
            self.t_step = step

    def _learn(self, fired, rand, half) -> None:
        """One step of the learning engine: trace decay, impulses, the Oja update at post
        spikes (before the post trace's own impulse), the error rule's at pre spikes (after
        the teacher's impulse, before the post's)."""
        D = self.D
        X, Y = self._X, self._Y
        tmax, imp = self._trace_max, self._impulse
        for q, co in enumerate(self._coef):
            ax, ay = self._trace_a[q]
            rx, ry = (half, half) if rand is None else (rand[2 * q], rand[2 * q + 1])
            X[q] = (X[q] * ax + rx) >> D
            Y[q] = (Y[q] * ay + ry) >> D
            if fired is not None and co["error"]:
                self._learn_error(q, co, fired)
            elif fired is not None:
                if co["pre"] in fired:
                    X[q] = min(X[q] + imp, tmax)
                if co["post"] in fired:
                    k = co["k"]
                    dm = shift_round(co["a"] * X[q] - co["b"] * Y[q] * self._m[k], co["shift"],
                                     self.fmt.rounding, self._rng)
                    if dm:
                        m = min(max(self._m[k] + dm, co["lo"]), co["hi"])
                        self._m[k] = m
                        self._w_int[k] = m << self._e[k]
                    Y[q] = min(Y[q] + imp, tmax)

    def _learn_error(self, q: int, co: dict, fired) -> None:
        """The error rule's step for plastic synapse ``q`` (its first trace the teacher's)."""
        X, Y = self._X, self._Y
        tmax, imp = self._trace_max, self._impulse
        if co["teacher"] in fired:
            X[q] = min(X[q] + imp, tmax)
        if co["pre"] in fired:
            k = co["k"]
            dm = shift_round(co["a"] * X[q] - co["b"] * Y[q] - co["c"] * self._m[k], co["shift"],
                             self.fmt.rounding, self._rng)
            if dm:
                m = min(max(self._m[k] + dm, co["lo"]), co["hi"])
                self._m[k] = m
                self._w_int[k] = m << self._e[k]
        if co["post"] in fired:
            Y[q] = min(Y[q] + imp, tmax)
