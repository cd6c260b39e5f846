"""The integer state of the Lava processes of a :class:`~.mapping.Loihi2Circuit`, stepped
as Lava's fixed-point process models step it (:class:`Engine`), and a replay of recorded
source spikes through it (:func:`replay`)."""

from __future__ import annotations

import math

import numpy as np

from .mapping import (ACC_BITS, ACC_FRACTION, ACT_SHIFT, CONN_RANDOM_SEED, DECAY_SHIFT, S_MANT_BITS, TRACE_BITS,
                      V_MAX, VTH_SHIFT, WEIGHT_BITS, DenseProcess, Loihi2Circuit)
from .rules import C_SHIFT


Y_TAU_3F = (1 << 16) - 1    # Loihi3FLearningRule's y taus (np.iinfo(np.uint16).max)
Y1_SEED_OFFSET = 4          # the error neuron's streams: rng_seed + 4 (its own trace) ...
Y2_SEED_OFFSET = 5          # ... and + 5 (its teacher's); the LearningDense's use + 0..3


def _decay(tau: int) -> float:
    """A trace's one-step decay ``exp(-1 / tau)`` as Lava computes it (0 without a trace)."""
    return float(np.exp(-1 / np.array([tau]))[0]) if tau > 0 else 0.0


class _Stream:
    """A ``numpy.random.default_rng(seed).random(1)[0]`` stream, one draw at a time as
    Lava makes them, drawn in blocks (the same numbers)."""

    def __init__(self, seed: int, block: int = 65536):
        self._rng = np.random.default_rng(seed)
        self._block = block
        self._buf: list[float] = []
        self._pos = 0
        self.value = self.next()          # the draw made at construction

    def next(self) -> float:
        if self._pos >= len(self._buf):
            self._buf = self._rng.random(self._block).tolist()
            self._pos = 0
        v = self._buf[self._pos]
        self._pos += 1
        self.value = v
        return v


class Engine:
    """Integer state of the Lava processes of a :class:`Loihi2Circuit`, stepped exactly as
    Lava's fixed-point models step them (see :mod:`snn_rat.backends.loihi2`), in plain
    Python integers."""

    def __init__(self, circuit: Loihi2Circuit, rng_seed: int = 0):
        self.circuit = circuit
        self.rng_seed = int(rng_seed)
        self.lif_index: dict[str, list[int]] = {}
        flat = []
        for p in circuit.lifs:
            self.lif_index[p.name] = list(range(len(flat), len(flat) + len(p.neurons)))
            flat += [(p, nm) for nm in p.neurons]
        self.flat_names = [nm for _, nm in flat]
        self._a = [4096 - p.dv for p, _ in flat]
        self._theta = [p.vth << VTH_SHIFT for p, _ in flat]
        self.n = len(flat)
        self.bias = [0] * self.n
        self.reset()

    def reset(self, weights: dict[str, np.ndarray] | None = None) -> None:
        """Membranes at 0, traces at 0, activations empty, Lava's random streams from the
        start; ``weights``: connection name -> integer matrix (the mapping's by default)."""
        c = self.circuit
        self.t = 0                                   # Lava's time step of the last step made
        self.v = [0] * self.n
        self.W = {d.name: [list(map(int, row)) for row in (weights or {}).get(d.name, d.weights)]
                  for d in c.denses}
        self.a_buff = {d.name: [0] * d.weights.shape[0] for d in c.denses}
        self.learners = [d for d in c.denses if d.rule is not None]
        self.X = {d.name: [0] * d.weights.shape[1] for d in self.learners}
        self.Y = {d.name: [0] * d.weights.shape[0] for d in self.learners}
        # Lava's LearningDense: TraceRandom(rng_seed, +1) for x, (+2, +3) for y, ConnVarRandom(2)
        self._xr = {d.name: _Stream(self.rng_seed) for d in self.learners}
        self._yr = {d.name: _Stream(self.rng_seed + 2) for d in self.learners}
        self._wr = {d.name: _Stream(CONN_RANDOM_SEED) for d in self.learners}
        self._dx = {d.name: _decay(d.rule.x_tau) for d in self.learners}
        # the error rule's Loihi3FLearningRule: y taus 2^16 - 1 (the received traces barely decay)
        self._dy = {d.name: _decay(d.rule.y_tau if d.rule.kind == "oja" else Y_TAU_3F) for d in self.learners}
        self._into = {p.name: [d.name for d in c.denses if d.post == p.name and d.port == "a_in"] for p in c.lifs}
        self._third = {p.name: [d.name for d in c.denses if d.post == p.name and d.port == "third"]
                       for p in c.lifs}
        # an error rule's post neuron: its own trace y1 and its teacher's y2, each with a stream
        traced = [p for p in c.lifs if p.traces is not None]
        self.T1 = {p.name: [0] * len(p.neurons) for p in traced}
        self.T2 = {p.name: [0] * len(p.neurons) for p in traced}
        self._y3 = {p.name: [p.y3] * len(p.neurons) for p in traced}        # a constant: the decay's scale
        self.sent = {p.name: ([0] * len(p.neurons), [0] * len(p.neurons), self._y3[p.name]) for p in traced}
        self._tr = {p.name: (_Stream(self.rng_seed + Y1_SEED_OFFSET), _Stream(self.rng_seed + Y2_SEED_OFFSET),
                             _decay(p.traces[0]), _decay(p.traces[1])) for p in traced}

    def step(self, raster_column=None, learning: bool = True) -> list[int]:
        """One time step; ``raster_column``: source name -> spikes (0/1 per neuron) of the
        step.  Returns the flat indices of the LIF neurons that fired."""
        self.t += 1
        c = self.circuit
        v, a, theta, bias = self.v, self._a, self._theta, self.bias
        vmax = V_MAX
        fired_by: dict[str, list[bool]] = {}
        fired = []
        for p in c.lifs:
            idx = self.lif_index[p.name]
            a_in = [0] * len(idx)
            for dn in self._into[p.name]:
                buf = self.a_buff[dn]
                for j in range(len(idx)):
                    a_in[j] += buf[j]
            spk = [False] * len(idx)
            for j, i in enumerate(idx):
                q = v[i] * a[i]
                x = (q >> DECAY_SHIFT if q >= 0 else -((-q) >> DECAY_SHIFT)) + (a_in[j] << ACT_SHIFT) + bias[i]
                x = vmax if x > vmax else (-vmax if x < -vmax else x)
                if x > theta[i]:
                    x = 0
                    spk[j] = True
                    fired.append(i)
                v[i] = x
            fired_by[p.name] = spk
            if p.traces is not None:
                third = [sum(self.a_buff[dn][j] for dn in self._third[p.name]) for j in range(len(idx))]
                self._neuron_traces(p.name, third, spk)
        for d in c.denses:
            s_in = raster_column[d.pre] if raster_column is not None and d.pre in raster_column else fired_by[d.pre]
            W = self.W[d.name]
            on = [j for j, s in enumerate(s_in) if s]
            out = [sum(row[j] for j in on) for row in W]
            e = d.weight_exp
            self.a_buff[d.name] = [x << e for x in out] if e > 0 else [x >> -e for x in out]
            if d.rule is not None and d.rule.kind == "error":
                self._learn_error(d, on, learning)
            elif d.rule is not None:
                self._learn(d, on, fired_by[d.post], learning)
        return fired

    def _neuron_traces(self, name: str, third: list[int], spk: list[bool]) -> None:
        """The error rule's post neuron, after its spikes (the bridge's ``ErrorLIF``): the
        teacher's trace ``y2`` decays and takes the third-factor input (the teacher's spikes
        of the step before), its own ``y1`` decays; it sends both (``y1`` without this step's
        spike), then adds its spike to ``y1``.  Decays as Lava's traces: ``floor(q)`` plus 1
        when the stream's draw is below ``q``'s fraction, one draw per trace per step."""
        s1, s2, d1, d2 = self._tr[name]
        u1, u2 = s1.next(), s2.next()
        T1, T2 = self.T1[name], self.T2[name]
        tmax = (1 << TRACE_BITS) - 1
        sent1 = [0] * len(T1)
        for j in range(len(T1)):
            q = d2 * T2[j]
            T2[j] = min(max(math.floor(q) + (1 if u2 < q % 1 else 0) + third[j], 0), tmax)
            q = d1 * T1[j]
            sent1[j] = math.floor(q) + (1 if u1 < q % 1 else 0)
            T1[j] = min(sent1[j] + (1 if spk[j] else 0), tmax)
        self.sent[name] = (sent1, list(T2), self._y3[name])

    def _learn_error(self, d: DenseProcess, pre_on: list[int], learning: bool) -> None:
        """Lava's learning phase for a ``LearningDense`` of the error rule
        (``Loihi3FLearningRule``, ``t_epoch = 1``): ``y1``, ``y2`` as the post neuron sent
        them this step, decayed once more by tau ``2^16 - 1``; at each pre spike ``dw = A x0 y2
        - B x0 y1`` (and ``- C x0 y3 w``, the decay, whose ``y3 w`` product is shifted right
        by 5 bits) into the 15-bit accumulator, stochastically rounded to 8 bits."""
        name, r = d.name, d.rule
        xr, yr, wr = self._xr[name], self._yr[name], self._wr[name]
        xr.next(), yr.next(), xr.next(), yr.next()
        rw = wr.next()
        ry, dy = yr.value, self._dy[name]
        hist = []
        for y in self.sent[d.post]:
            qs = [dy * v for v in y]
            hist.append([math.floor(q) + (1 if ry < q % 1 else 0) for q in qs])
        Y1, Y2, Y3 = hist
        self.Y[name] = list(Y1)
        self.X[name] = [Y2[0]] * len(self.X[name])       # as the fixed_point backend: the teacher's trace
        if not learning or not pre_on:
            return
        lo, hi = -(1 << ACC_BITS) - 1, (1 << ACC_BITS) - 1
        tlo, thi = -(1 << TRACE_BITS), (1 << TRACE_BITS) - 1
        sa, sb, sc = r.a_exp + 7, r.b_exp + 7, r.c_exp + 7
        wlo, whi = -(1 << (WEIGHT_BITS + 1)), (1 << (WEIGHT_BITS + 1)) - 1
        W = self.W[name]
        for i, row in enumerate(W):
            pa = min(max(min(max(Y2[i], tlo), thi) * r.a_mant << sa, lo), hi)
            pb = min(max(min(max(Y1[i], tlo), thi) * -r.b_mant << sb, lo), hi)
            y3 = min(max(Y3[i], tlo), thi)
            for j in pre_on:
                acc = min(max((row[j] << ACC_FRACTION) + pa, lo), hi)
                acc = min(max(acc + pb, lo), hi)
                if r.c_mant:
                    pc = (min(max(row[j], wlo), whi) * y3 * -r.c_mant) >> C_SHIFT
                    acc = min(max(acc + min(max(pc << sc, lo), hi), lo), hi)
                acc = max(acc, 0)                              # excitatory sign mode
                q = acc / float(1 << ACC_FRACTION)
                new = math.floor(q) + (1 if rw < q % 1 else 0)
                row[j] = min(max(new, 0), (1 << WEIGHT_BITS) - 1)

    def _learn(self, d: DenseProcess, pre_on: list[int], post_spk: list[bool], learning: bool) -> None:
        """Lava's learning phase for one ``LearningDense`` (``t_epoch = 1``)."""
        name, r = d.name, d.rule
        xr, yr, wr = self._xr[name], self._yr[name], self._wr[name]
        # recv_traces advances both trace streams twice a step, run_lrn the weight stream once
        xr.next(), yr.next(), xr.next(), yr.next()
        rw = wr.next()
        rx, ry = xr.value, yr.value
        tmax = (1 << TRACE_BITS) - 1
        X, Y = self.X[name], self.Y[name]
        dx, dy = self._dx[name], self._dy[name]
        for j in range(len(X)):
            q = dx * X[j]
            X[j] = math.floor(q) + (1 if rx < q % 1 else 0)
        for j in pre_on:
            X[j] = min(X[j] + 1, tmax)
        for i in range(len(Y)):
            q = dy * Y[i]
            Y[i] = math.floor(q) + (1 if ry < q % 1 else 0)
            if post_spk[i]:
                Y[i] = min(Y[i] + 1, tmax)
        if not learning or not any(post_spk):
            return
        lo, hi = -(1 << ACC_BITS) - 1, (1 << ACC_BITS) - 1
        sa, sb = r.a_exp + 7, r.b_exp + 7
        shift_b = max(0, TRACE_BITS + WEIGHT_BITS + 1 + S_MANT_BITS - ACC_BITS)
        W = self.W[name]
        for i, spiked in enumerate(post_spk):
            if not spiked:
                continue
            y1m = min(max(Y[i] - 1, -(1 << TRACE_BITS)), tmax)
            row = W[i]
            for j in range(len(row)):
                w = row[j]
                acc = w << ACC_FRACTION
                pa = min(max(X[j], -(1 << TRACE_BITS)), tmax) * r.a_mant
                pa = min(max(pa << sa, lo), hi) if sa >= 0 else 0
                acc = min(max(acc + pa, lo), hi)
                wf = min(max(w, -(1 << (WEIGHT_BITS + 1))), (1 << (WEIGHT_BITS + 1)) - 1)
                pb = (y1m * wf * -r.b_mant) >> shift_b
                pb = min(max(pb << sb, lo), hi) if sb >= 0 else 0
                acc = min(max(acc + pb, lo), hi)
                acc = max(acc, 0)                       # excitatory sign mode
                q = acc / float(1 << ACC_FRACTION)
                new = math.floor(q) + (1 if rw < q % 1 else 0)
                row[j] = min(max(new, 0), (1 << WEIGHT_BITS) - 1)


def replay(circuit: Loihi2Circuit, rasters: dict, rng_seed: int = 0, record_weights: bool = True) -> dict:
    """Run the Lava model on played-in source spikes (:func:`input_raster`), learning on.

    Returns ``spikes``: neuron name -> spike steps in Brian2's numbering (Lava's time step
    minus 1); ``weights``: plastic connection name -> integer weight after every step
    ``(n_steps, n_post, n_pre)``.
    """
    n_steps = next(iter(rasters.values())).shape[1]
    eng = Engine(circuit, rng_seed)
    cols = {k: r.T.astype(bool).tolist() for k, r in rasters.items()}
    spikes = {nm: [] for nm in eng.flat_names}
    w_hist = {d.name: np.zeros((n_steps,) + d.weights.shape, dtype=np.int64) for d in eng.learners} \
        if record_weights else {}
    for s in range(n_steps):
        fired = eng.step({k: col[s] for k, col in cols.items()})
        for i in fired:
            spikes[eng.flat_names[i]].append(eng.t)
        for name in w_hist:
            w_hist[name][s] = eng.W[name]
    return {"spikes": {nm: np.array(s, dtype=np.int64) - 1 for nm, s in spikes.items()}, "weights": w_hist}
