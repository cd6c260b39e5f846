"""The ``loihi2`` preset: the circuit in the arithmetic of Lava's fixed-point process
models, so that this project and Lava's Loihi 2 simulation can be compared step for step.

Lava (``lava-nc`` 0.10, the public toolchain for Loihi 2) simulates a chip with three
process models, whose integer arithmetic this module reproduces in plain Python integers
(:class:`Engine`, shared by :func:`replay` and the closed-loop :class:`Loihi2Backend`):

``LIF`` (``PyLifModelBitAcc``), per step ``t``::

    u[t] = a_in[t] << 6                              (du = 4095: the current lasts one step)
    v[t] = sign(v) (|v[t-1]| (4096 - dv) >> 12) + u[t] + bias
    v clipped to +-(2^23 - 1); spike if v[t] > vth << 6, then v[t] = 0

with a 12-bit ``dv = floor(4096 (1 - exp(-dt / tau_m)))`` and a 17-bit ``vth``.  Lava's
fixed-point LIF has no refractory period; the preset has none either (Brian2's 2 ms is
the first difference between the two and the float circuit).

``Dense`` (``PyDenseModelBitAcc``): 8-bit excitatory weights ``W`` (0-255) and one
exponent ``e`` per connection process; the spikes of step ``t`` give
``a_out = (sum W) << e`` to the neurons at step ``t + 1``.  A jump ``w`` of the circuit
(threshold 1) into a neuron of threshold ``vth`` is ``W = round(w beta' vth / 2^e)`` with
``beta' = (4096 - dv) / 4096``: Lava adds the input after the step's decay, Brian2 before
the next one.  Every exponent is the smallest that holds the connection's largest weight
(for a plastic one: ``w_max``) in 8 bits; the sum of one step's inputs must fit the 16-bit
activation.

``LearningDense`` (``PyLearningDenseModelBitApproximate``) with a ``Loihi2FLearningRule``
evaluated every step (``t_epoch = 1``).  Traces are 7-bit counters (impulse 1 per
spike, so a trace counts spikes, saturating at 127) that decay each step by
``X <- floor(X exp(-1/tau)) + [r < frac]`` with one uniform ``r`` per step shared by the
traces of a process (Lava's ``TraceRandom``).  Oja's rule, at a post spike, in Lava's
sum-of-products form::

    dw = A * y0 * x1 - B * y0 * (y1 - 1) * w

``x1`` is the pre trace after this step's pre spike, ``y1 - 1`` the post trace before its
own spike (the spike form of :mod:`snn_rat.model.oja`).  ``A = m_a 2^e_a`` and
``B = m_b 2^e_b`` are Lava literals (mantissa 1-7, exponent -7 to 8, what Lava's
``ProductSeries`` accepts unchanged); the learning engine
forms each product in a 15-bit accumulator whose weight has 7 fraction bits, shifts the
``y1 w`` product right by 5 bits (its factors are 7 + 9 bits wide), and rounds the new
weight stochastically with one uniform number per step (``ConnVarRandom``, seed 2 in
Lava).  In the circuit's units::

    eta_eff = m_b 2^(e_b - 5)          (the smallest Lava holds: 2^-12 = 2.4e-4)
    A = eta_eff beta' vth / 2^e         so  dw = eta_eff (x - y w)

so the preset picks ``B`` nearest the circuit's ``eta`` and then the post neuron's ``vth``
that makes ``A`` a Lava literal exactly (up to the rounding of ``vth``).  The weight is
bounded by its 8 bits (0-255), not by the rule's ``w_min`` / ``w_max``: Lava's learning
engine clips to the weight's range only (the default circuit: 255 is ``w = 3.98``, above
its ``w_max = 3``).  With plasticity off (a frozen phase) the traces still run; only the
weights stay.

Timing: a sensor spike recorded at step ``s`` is played from a ``RingBuffer`` at Lava's
time step ``s + 1`` (its steps count from 1) and reaches its target neurons at ``s + 2``
(source -> Dense -> LIF), where Brian2 delivers it at step ``s + 1``; neuron-to-neuron
spikes take one step in both.  So a spike at Lava's time step ``T`` is Brian2's step
``T - 1``, the numbering :func:`replay` returns.  The colour spike that a motion spike
follows is one step older in Lava than in Brian2, so its trace has decayed once more at
the update (``exp(-1/500)``: 0.2%).

In the closed loop (:class:`Loihi2Backend`) the sensor neurons are ``LIF`` processes too,
driven by ``bias_mant << bias_exp`` (13-bit signed mantissa, exponent 0-7), their drives
remapped for a neuron that is never refractory (:meth:`Loihi2Backend.set_drives`); a
sensor spike then reaches its targets one step later, as in Brian2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import SpikeTrains
from .fixed_point import FixedPointBackend, parse_nir, read_graph

DECAY_SHIFT = 12          # decays are 12-bit: v * (4096 - dv) >> 12
UV_BITS = 24              # u and v are 24-bit signed
V_MAX = (1 << (UV_BITS - 1)) - 1
VTH_BITS = 17             # vth is 17-bit unsigned, shifted left by 6
VTH_SHIFT = 6
ACT_SHIFT = 6             # a_in is shifted left by 6 before it joins u
ACT_BITS = 16             # the activation between Dense and LIF is 16-bit signed
WEIGHT_BITS = 8           # Dense weights: 8-bit magnitude (excitatory: 0..255)
TRACE_BITS = 7            # learning traces x1, y1: 0..127
ACC_BITS = 15             # learning accumulator (unsigned width)
ACC_FRACTION = 7          # the weight is shifted left by 7 in the accumulator
S_MANT_BITS = 4           # the literal's mantissa counts as 4 bits in the product width
MIN_LITERAL_EXP = -7      # Lava refuses a literal m 2^e with e < -7 ...
MAX_LITERAL_EXP = 8       # ... or e > 8
MAX_LITERAL_MANT = 7      # ... or |m| > 7 (an even one it halves first, raising e)
CONN_RANDOM_SEED = 2      # Lava's ConnVarRandom() default seed
BIAS_MANT_BITS = 13       # LIF bias: 13-bit signed mantissa ...
BIAS_EXP_MAX = 7          # ... shifted left by a 3-bit exponent


@dataclass(frozen=True)
class LifProcess:
    """A Lava ``LIF`` process: neurons with one time constant and threshold."""

    name: str
    neurons: tuple[str, ...]
    tau_s: float
    dv: int
    vth: int

    @property
    def beta(self) -> float:
        """``beta' = (4096 - dv) / 4096``: the share of ``v`` one step's decay keeps."""
        return (4096 - self.dv) / 4096.0


@dataclass(frozen=True)
class Rule:
    """Oja's rule of one plastic synapse as a ``Loihi2FLearningRule``."""

    a_mant: int
    a_exp: int
    b_mant: int
    b_exp: int
    x_tau: int            # steps
    y_tau: int
    eta: float            # the circuit's
    eta_eff: float        # what the literal B makes of it

    @property
    def dw(self) -> str:
        """The rule as Lava's ``dw`` string."""
        return (f"{self.a_mant}*2^{self.a_exp} * y0 * x1 - "
                f"{self.b_mant}*2^{self.b_exp} * y0 * (y1 - 1) * w")


@dataclass(frozen=True)
class DenseProcess:
    """A Lava ``Dense`` (or, with ``rule``, ``LearningDense``) from a source to a LIF process."""

    name: str
    pre: str                      # a source or LIF process
    post: str                     # a LIF process
    weights: np.ndarray           # (n_post, n_pre) integers 0..255
    weight_exp: int
    rule: Rule | None = None
    entries: tuple[tuple[int, int, int], ...] = ()   # (row, column, the circuit's synapse index)


@dataclass(frozen=True)
class Loihi2Circuit:
    """The circuit as Lava processes: input neurons as spike sources (``RingBuffer``),
    the others as ``LIF`` processes, synapse groups as ``Dense`` / ``LearningDense``."""

    names: tuple[str, ...]
    dt_s: float
    sources: dict[str, tuple[str, ...]]
    lifs: tuple[LifProcess, ...]
    denses: tuple[DenseProcess, ...]

    def lif(self, name: str) -> LifProcess:
        return next(p for p in self.lifs if p.name == name)

    def weight_value(self, dense: DenseProcess, row: int, col: int, w_int) -> np.ndarray:
        """The circuit's jump weight ``w`` of the integer weight ``W`` of ``dense[row, col]``."""
        post = self.lif(dense.post)
        return np.asarray(w_int, dtype=float) * 2.0 ** dense.weight_exp / (post.beta * post.vth)


def literal(value: float) -> tuple[int, int]:
    """``value > 0`` as a Lava literal ``m 2^e`` (``1 <= m <= 7``, ``-7 <= e <= 8``, the
    scaling constants Lava's ``ProductSeries`` accepts unchanged), nearest in ratio;
    refuses a value below half the smallest, ``2^-7``."""
    best = None
    for e in range(MIN_LITERAL_EXP, MAX_LITERAL_EXP + 1):
        m = int(round(value / 2.0 ** e))
        if 1 <= m <= MAX_LITERAL_MANT:
            err = abs(math.log(m * 2.0 ** e / value))
            if best is None or err < best[0] - 1e-12:
                best = (err, m, e)
    if best is None:
        raise ValueError(f"{value:g} is below Lava's smallest learning-rule literal 2^{MIN_LITERAL_EXP} "
                         f"(Lava refuses a smaller exponent)")
    return best[1], best[2]


def map_circuit(nir_circuit, inputs: str = "spikes", max_vth: int = (1 << VTH_BITS) - 1,
                max_drive: float = 10.0) -> Loihi2Circuit:
    """Lava processes for a circuit read from its NIR file
    (:func:`snn_rat.backends.fixed_point.parse_nir`).

    ``inputs = "spikes"``: input neurons (no incoming synapse) become spike sources
    (``RingBuffer``), played from a recording.  ``inputs = "lif"`` (the closed loop): they
    are ``LIF`` processes too, driven by their bias (:meth:`Loihi2Backend.set_drives`), with
    the largest power-of-two ``vth`` whose bias for a drive of ``max_drive`` still fits
    Lava's 13-bit mantissa and 3-bit exponent.  A pre neuron of a plastic synapse gets a
    process of its own (a ``LearningDense`` learns every synapse it holds), and so does a
    post neuron; the others share one per time constant.
    """
    if inputs not in ("spikes", "lif"):
        raise ValueError(f"inputs must be 'spikes' or 'lif' (got {inputs!r})")
    c = nir_circuit
    names = c.names
    n = len(names)
    has_input = np.zeros(n, dtype=bool)
    has_input[c.post] = True
    plastic = {p["k"]: p for p in c.plastic}
    plastic_pre = {int(c.pre[k]) for k in plastic}
    plastic_post = {int(c.post[k]) for k in plastic}
    for k in plastic:
        if has_input[c.pre[k]]:
            raise ValueError(f"plastic synapse {names[c.pre[k]]}->{names[c.post[k]]}: the loihi2 preset maps "
                             f"plastic synapses from input neurons only")
    sources: dict[str, list[str]] = {}
    groups: dict[str, list[int]] = {}
    for i in range(n):
        alone = i in plastic_pre or i in plastic_post
        if not has_input[i] and inputs == "spikes":
            sources.setdefault(names[i] if alone else "sensors", []).append(names[i])
        else:
            kind = "lif" if has_input[i] else "sensor"
            groups.setdefault(names[i] if alone else f"{kind}_tau{c.tau_s[i] * 1e3:g}ms", []).append(i)
    for key, members in groups.items():
        for attr in ("v_leak", "v_reset", "v_threshold", "tau_s"):
            vals = {float(getattr(c, attr)[i]) for i in members}
            want = {0.0} if attr in ("v_leak", "v_reset") else ({1.0} if attr == "v_threshold" else vals)
            if len(vals) > 1 or vals != want:
                raise ValueError(f"LIF process {key}: the loihi2 preset maps v_rest = v_reset = 0, a threshold "
                                 f"of 1 and one time constant per process (got {attr} {sorted(vals)})")
    process_of = {nm: key for key, members in sources.items() for nm in members}   # neuron -> its process
    process_of.update({names[i]: key for key, members in groups.items() for i in members})
    conns: dict[tuple[str, str, int | None], list[int]] = {}
    for k in range(len(c.pre)):
        pre_p, post_p = process_of[names[c.pre[k]]], process_of[names[c.post[k]]]
        conns.setdefault((pre_p, post_p, k if k in plastic else None), []).append(k)
    lifs = []
    rules: dict[int, Rule] = {}
    plastic_exp: dict[int, int] = {}
    bias_top = ((1 << (BIAS_MANT_BITS - 1)) - 1) << BIAS_EXP_MAX
    for key, members in groups.items():
        tau = float(c.tau_s[members[0]])
        dv = int(math.floor(4096 * (1.0 - math.exp(-c.dt_s / tau))))
        beta = (4096 - dv) / 4096.0
        ks_in = [k for k in range(len(c.post)) if int(c.post[k]) in members]
        # the largest input of one step (every synapse at its top weight) must fit 16 bits
        top_sum = sum((plastic[k]["w_max"] if k in plastic else c.weights[k]) for k in ks_in)
        vth_cap = min(max_vth, int(((1 << (ACT_BITS - 1)) - 1) / (beta * max(top_sum, 1e-9))))
        if not ks_in:
            # a driven input neuron: its bias for max_drive, vth 2^6 dv / 4096 * I, must fit
            vth_cap = min(vth_cap, int(bias_top / ((1 << VTH_SHIFT) * dv / 4096.0 * max_drive)))
        plastic_in = [k for k in ks_in if k in plastic]
        if len(plastic_in) > 1:
            raise ValueError(f"LIF process {key}: {len(plastic_in)} plastic synapses onto one neuron; the loihi2 "
                             f"preset maps one (its rule's literal fixes the neuron's vth)")
        if plastic_in:
            k = plastic_in[0]
            p = plastic[k]
            b_mant, b_exp = literal(p["eta"] * 2.0 ** 5)
            eta_eff = b_mant * 2.0 ** (b_exp - 5)
            # vth / 2^e = A / (eta_eff beta): take the largest literal A whose w_max fits 8 bits
            a_top = ((1 << WEIGHT_BITS) - 1) * eta_eff / p["w_max"]
            cands = [(m * 2.0 ** e, m, e) for e in range(MIN_LITERAL_EXP, MAX_LITERAL_EXP + 1)
                     for m in range(1, MAX_LITERAL_MANT + 1) if m * 2.0 ** e <= a_top]
            if not cands:
                raise ValueError(f"plastic synapse {names[c.pre[k]]}->{names[c.post[k]]}: no learning-rule "
                                 f"literal fits w_max = {p['w_max']} in 8-bit weights")
            a_val, a_mant, a_exp = max(cands)
            ratio = a_val / (eta_eff * beta)              # vth / 2^e of the plastic connection
            e = int(math.floor(math.log2(vth_cap / ratio)))
            vth = int(round(ratio * 2.0 ** e))
            plastic_exp[k] = e
            rules[k] = Rule(a_mant=a_mant, a_exp=a_exp, b_mant=b_mant, b_exp=b_exp,
                            x_tau=int(round(p["tau_pre_s"] / c.dt_s)), y_tau=int(round(p["tau_post_s"] / c.dt_s)),
                            eta=float(p["eta"]), eta_eff=eta_eff)
        else:
            vth = 1 << int(math.floor(math.log2(vth_cap)))
        lifs.append(LifProcess(name=key, neurons=tuple(names[i] for i in members), tau_s=tau, dv=dv, vth=vth))
    lif_by = {p.name: p for p in lifs}
    denses = []
    for (pre_p, post_p, kp), ks in conns.items():
        post = lif_by[post_p]
        beta = post.beta
        pre_members = sources.get(pre_p) or list(lif_by[pre_p].neurons)
        tops = [plastic[k]["w_max"] if k in plastic else c.weights[k] for k in ks]
        top = max(tops) * beta * post.vth
        e = int(math.ceil(math.log2(top / ((1 << WEIGHT_BITS) - 1)))) if top > 0 else 0
        if kp is not None:
            e = plastic_exp[kp]          # the exponent the rule's literal A was chosen for
        W = np.zeros((len(post.neurons), len(pre_members)), dtype=np.int64)
        entries = []
        for k in ks:
            row = post.neurons.index(names[c.post[k]])
            col = pre_members.index(names[c.pre[k]])
            W[row, col] = quantise(c.weights[k], beta * post.vth, e)
            entries.append((row, col, k))
        name = f"{pre_p}_to_{post_p}" if kp is None else f"{names[c.pre[kp]]}_to_{names[c.post[kp]]}"
        denses.append(DenseProcess(name=name, pre=pre_p, post=post_p, weights=W, weight_exp=e,
                                   rule=rules.get(kp) if kp is not None else None, entries=tuple(entries)))
    return Loihi2Circuit(names=names, dt_s=c.dt_s, sources={k: tuple(v) for k, v in sources.items()},
                         lifs=tuple(lifs), denses=tuple(denses))


def quantise(w: float, scale: float, exp: int) -> int:
    """The 8-bit excitatory weight of a jump ``w`` (``W = round(w scale / 2^exp)``)."""
    return min(max(int(round(w * scale / 2.0 ** exp)), 0), (1 << WEIGHT_BITS) - 1)


def bias_of(drive: float, lif: LifProcess) -> int:
    """Lava's ``bias_mant << bias_exp`` for the drive ``I`` (``v`` settles at ``I``): the
    ideal ``I (vth << 6) dv / 4096`` with a 13-bit signed mantissa and the smallest
    exponent (0-7) that holds it, saturating at the largest."""
    ideal = drive * (lif.vth << VTH_SHIFT) * lif.dv / 4096.0
    top = (1 << (BIAS_MANT_BITS - 1)) - 1
    exp = 0
    while exp < BIAS_EXP_MAX and abs(ideal) / 2.0 ** exp > top:
        exp += 1
    mant = int(min(max(round(ideal / 2.0 ** exp), -top - 1), top))
    return mant << exp


def input_raster(circuit: Loihi2Circuit, spikes_i: np.ndarray, spikes_t: np.ndarray, n_steps: int) -> dict:
    """Per source process, its ``RingBuffer`` data ``(n_neurons, n_steps)`` from recorded
    spikes (neuron index in the circuit's order, time in s): column ``s`` holds the
    spikes of step ``s``."""
    steps = np.rint(np.asarray(spikes_t, dtype=float) / circuit.dt_s).astype(np.int64)
    idx = np.asarray(spikes_i, dtype=np.int64)
    out = {}
    for src, members in circuit.sources.items():
        data = np.zeros((len(members), n_steps), dtype=np.int8)
        for j, nm in enumerate(members):
            s = steps[(idx == circuit.names.index(nm)) & (steps >= 0) & (steps < n_steps)]
            data[j, s] = 1
        out[src] = data
    return out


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
    Lava's fixed-point models step them (see the module), in plain Python integers."""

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
        self._dx = {d.name: float(np.exp(-1 / np.array([d.rule.x_tau]))[0]) for d in self.learners}
        self._dy = {d.name: float(np.exp(-1 / np.array([d.rule.y_tau]))[0]) for d in self.learners}
        self._into = {p.name: [d.name for d in c.denses if d.post == p.name] for p in c.lifs}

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
        for d in c.denses:
            s_in = raster_column[d.pre] if raster_column is not None and d.pre in raster_column else fired_by[d.pre]
            W = self.W[d.name]
            on = [j for j, s in enumerate(s_in) if s]
            out = [sum(row[j] for j in on) for row in W]
            e = d.weight_exp
            self.a_buff[d.name] = [x << e for x in out] if e > 0 else [x >> -e for x in out]
            if d.rule is not None:
                self._learn(d, on, fired_by[d.post], learning)
        return fired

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


# --------------------------------------------------------------------------- the closed loop


class Loihi2Backend(FixedPointBackend):
    """The ``fixed_point`` backend with ``preset = "loihi2"``: the whole circuit, sensor
    neurons included (as ``LIF`` processes driven by their bias), in Lava's fixed-point
    arithmetic, closed loop, learning included.  Built from the circuit's NIR file as the
    ``fixed_point`` backend is; ``seed`` derives the learning rule's ``rng_seed`` (one per
    reset, so every phase starts its own streams)."""

    def __init__(self, spec=None, *, graph=None, dt_s: float | None = None, tick_period_s: float = 0.05,
                 fmt=None, seed: int = 0):
        from ..core import seeding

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
        """The raw integers (spec order): membranes, biases, the weights, the traces of
        each plastic synapse."""
        e = self.engine
        v = np.zeros(len(self.names), dtype=np.int64)
        b = np.zeros(len(self.names), dtype=np.int64)
        for f, s in enumerate(self._spec_of):
            v[s], b[s] = e.v[f], e.bias[f]
        W = np.array([self.engine.W[d.name][r][col] for d, r, col in (self._where[k] for k in range(len(self._where)))],
                     dtype=np.int64)
        return {"v": v, "bias": b, "weights": W,
                "pre_trace": np.array([e.X[d.name][0] for d in e.learners], dtype=np.int64),
                "post_trace": np.array([e.Y[d.name][0] for d in e.learners], dtype=np.int64)}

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
