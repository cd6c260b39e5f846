"""The ``loihi2`` preset: the circuit in the arithmetic of Lava's fixed-point process
models, so that this project and Lava's Loihi 2 simulation can be compared step for step.

Lava (``lava-nc`` 0.10, the public toolchain for Loihi 2) simulates a chip with three
process models, whose integer arithmetic this module reproduces in numpy:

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
``B = m_b 2^e_b`` are Lava literals (4-bit mantissa, exponent >= -7); the learning engine
forms each product in a 15-bit accumulator whose weight has 7 fraction bits, shifts the
``y1 w`` product right by 5 bits (its factors are 7 + 9 bits wide), and rounds the new
weight stochastically with one uniform number per step (``ConnVarRandom``, seed 2 in
Lava).  In the circuit's units::

    eta_eff = m_b 2^(e_b - 5)          (the smallest Lava can hold: 2^-12 = 2.4e-4)
    A = eta_eff beta' vth / 2^e         so  dw = eta_eff (x - y w)

so the preset picks ``B`` nearest the circuit's ``eta`` and then the post neuron's ``vth``
that makes ``A`` a Lava literal exactly (up to the rounding of ``vth``).

Timing: a sensor spike recorded at step ``s`` is played from a ``RingBuffer`` at Lava's
time step ``s + 1`` (its steps count from 1) and reaches its target neurons at ``s + 2``
(source -> Dense -> LIF), where Brian2 delivers it at step ``s + 1``; neuron-to-neuron
spikes take one step in both.  So a spike at Lava's time step ``T`` is Brian2's step
``T - 1``, the numbering :func:`replay` returns.  The colour spike that a motion spike
follows is one step older in Lava than in Brian2, so its trace has decayed once more at
the update (``exp(-1/500)``: 0.2%).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

DECAY_SHIFT = 12          # decays are 12-bit: v * (4096 - dv) >> 12
UV_BITS = 24              # u and v are 24-bit signed
VTH_BITS = 17             # vth is 17-bit unsigned, shifted left by 6
VTH_SHIFT = 6
ACT_SHIFT = 6             # a_in is shifted left by 6 before it joins u
ACT_BITS = 16             # the activation between Dense and LIF is 16-bit signed
WEIGHT_BITS = 8           # Dense weights: 8-bit magnitude (excitatory: 0..255)
TRACE_BITS = 7            # learning traces x1, y1: 0..127
ACC_BITS = 15             # learning accumulator (unsigned width)
ACC_FRACTION = 7          # the weight is shifted left by 7 in the accumulator
S_MANT_BITS = 4           # the literal's mantissa counts as 4 bits in the product width
MIN_LITERAL_EXP = -7      # a literal m 2^e with e < -7 shifts by a negative count: it is 0
CONN_RANDOM_SEED = 2      # Lava's ConnVarRandom() default seed


@dataclass(frozen=True)
class LifProcess:
    """A Lava ``LIF`` process: neurons with one time constant and threshold."""

    name: str
    neurons: tuple[str, ...]
    tau_s: float
    dv: int
    vth: int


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
    synapses: tuple[int, ...] = ()   # the circuit's synapse index of each nonzero entry, row-major


@dataclass(frozen=True)
class Loihi2Circuit:
    """The circuit as Lava processes: input neurons as spike sources (``RingBuffer``),
    the others as ``LIF`` processes, synapse groups as ``Dense`` / ``LearningDense``."""

    names: tuple[str, ...]
    dt_s: float
    sources: dict[str, tuple[str, ...]]
    lifs: tuple[LifProcess, ...]
    denses: tuple[DenseProcess, ...]
    process_of: dict[str, tuple[str, int]] = field(default_factory=dict)   # neuron -> (process, index)

    def lif(self, name: str) -> LifProcess:
        return next(p for p in self.lifs if p.name == name)

    def weight_value(self, dense: DenseProcess, row: int, col: int, w_int) -> np.ndarray:
        """The circuit's jump weight ``w`` of the integer weight ``W`` of ``dense[row, col]``."""
        post = self.lif(dense.post)
        beta = (4096 - post.dv) / 4096.0
        return np.asarray(w_int, dtype=float) * 2.0 ** dense.weight_exp / (beta * post.vth)

    def summary(self) -> dict:
        """The mapping in numbers (for docs and the comparison's header)."""
        out = {"lif": {p.name: {"neurons": list(p.neurons), "tau_s": p.tau_s, "dv": p.dv, "vth": p.vth}
                       for p in self.lifs},
               "dense": {}}
        for d in self.denses:
            entry = {"pre": d.pre, "post": d.post, "weight_exp": d.weight_exp, "weights": d.weights.tolist()}
            if d.rule is not None:
                entry["dw"] = d.rule.dw
                entry.update(x_tau=d.rule.x_tau, y_tau=d.rule.y_tau, eta=d.rule.eta, eta_eff=d.rule.eta_eff)
            out["dense"][d.name] = entry
        return out


def literal(value: float) -> tuple[int, int]:
    """``value > 0`` as a Lava literal ``m 2^e`` (``1 <= m <= 15``, ``e >= -7``), nearest
    in ratio; refuses a value below the smallest literal, which Lava would make 0."""
    best = None
    for e in range(MIN_LITERAL_EXP, 16):
        m = int(round(value / 2.0 ** e))
        if 1 <= m < (1 << S_MANT_BITS):
            err = abs(math.log(m * 2.0 ** e / value))
            if best is None or err < best[0] - 1e-12:
                best = (err, m, e)
    if best is None:
        raise ValueError(f"{value:g} is below Lava's smallest learning-rule literal 2^{MIN_LITERAL_EXP} "
                         f"(a smaller exponent shifts by a negative count, which numpy makes 0)")
    return best[1], best[2]


def map_circuit(nir_circuit, max_vth: int = (1 << VTH_BITS) - 1) -> Loihi2Circuit:
    """Lava processes for a circuit read from its NIR file
    (:func:`snn_rat.backends.fixed_point.parse_nir`).

    Input neurons (no incoming synapse) become spike sources: one for every pre neuron of
    a plastic synapse (a ``LearningDense`` learns every synapse it holds), one for the
    rest.  The other neurons become ``LIF`` processes, one per time constant, except that
    the post neuron of a plastic synapse gets a process of its own.
    """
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
    for i in range(n):
        if not has_input[i]:
            key = names[i] if i in plastic_pre else "sensors"
            sources.setdefault(key, []).append(names[i])
    groups: dict[str, list[int]] = {}
    for i in range(n):
        if has_input[i]:
            key = names[i] if i in plastic_post else f"lif_tau{c.tau_s[i] * 1e3:g}ms"
            groups.setdefault(key, []).append(i)
    for key, members in groups.items():
        for attr in ("v_leak", "v_reset", "v_threshold"):
            vals = {float(getattr(c, attr)[i]) for i in members}
            if len(vals) > 1 or (attr != "v_threshold" and vals != {0.0}):
                raise ValueError(f"LIF process {key}: the loihi2 preset needs v_rest = v_reset = 0 and one "
                                 f"threshold per process (got {attr} {sorted(vals)})")
    process_of: dict[str, tuple[str, int]] = {}
    for key, members in sources.items():
        for j, nm in enumerate(members):
            process_of[nm] = (key, j)
    for key, members in groups.items():
        for j, i in enumerate(members):
            process_of[names[i]] = (key, j)
    # synapses per (pre process, post process), a plastic synapse alone
    conns: dict[tuple[str, str, int | None], list[int]] = {}
    for k in range(len(c.pre)):
        pre_p, post_p = process_of[names[c.pre[k]]][0], process_of[names[c.post[k]]][0]
        conns.setdefault((pre_p, post_p, k if k in plastic else None), []).append(k)
    lifs = []
    rules: dict[int, Rule] = {}
    plastic_exp: dict[int, int] = {}
    for key, members in groups.items():
        i0 = members[0]
        tau = float(c.tau_s[i0])
        dv = int(math.floor(4096 * (1.0 - math.exp(-c.dt_s / tau))))
        beta = (4096 - dv) / 4096.0
        theta = float(c.v_threshold[i0])
        if theta != 1.0:
            raise ValueError(f"LIF process {key}: the loihi2 preset maps a threshold of 1 (got {theta})")
        ks_in = [k for k in range(len(c.post)) if int(c.post[k]) in members]
        # the largest input of one step (every synapse at its top weight) must fit 16 bits
        top_sum = sum((plastic[k]["w_max"] if k in plastic else c.weights[k]) for k in ks_in) / theta
        vth_cap = min(max_vth, int(((1 << (ACT_BITS - 1)) - 1) / (beta * max(top_sum, 1e-9))))
        plastic_in = [k for k in ks_in if k in plastic]
        if plastic_in:
            k = plastic_in[0]
            p = plastic[k]
            b_mant, b_exp = literal(p["eta"] * 2.0 ** 5)
            eta_eff = b_mant * 2.0 ** (b_exp - 5)
            # vth / 2^e = A / (eta_eff beta): take the largest literal A whose w_max fits 8 bits
            a_top = ((1 << WEIGHT_BITS) - 1) * eta_eff / (p["w_max"] / theta)
            cands = [(m * 2.0 ** e, m, e) for e in range(MIN_LITERAL_EXP, 8) for m in range(1, 16)
                     if m * 2.0 ** e <= a_top]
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
        beta = (4096 - post.dv) / 4096.0
        pre_members = sources.get(pre_p) or list(lif_by[pre_p].neurons)
        tops = [plastic[k]["w_max"] if k in plastic else c.weights[k] for k in ks]
        top = max(tops) * beta * post.vth
        e = int(math.ceil(math.log2(top / ((1 << WEIGHT_BITS) - 1)))) if top > 0 else 0
        if kp is not None:
            e = plastic_exp[kp]          # the exponent the rule's literal A was chosen for
        W = np.zeros((len(post.neurons), len(pre_members)), dtype=np.int64)
        order = []
        for k in ks:
            row = post.neurons.index(names[c.post[k]])
            col = pre_members.index(names[c.pre[k]])
            W[row, col] = min(max(int(round(c.weights[k] * beta * post.vth / 2.0 ** e)), 0), (1 << WEIGHT_BITS) - 1)
            order.append((row, col, k))
        name = f"{pre_p}_to_{post_p}" if kp is None else f"{names[c.pre[kp]]}_to_{names[c.post[kp]]}"
        denses.append(DenseProcess(name=name, pre=pre_p, post=post_p, weights=W, weight_exp=e,
                                   rule=rules.get(kp) if kp is not None else None,
                                   synapses=tuple(k for _, _, k in sorted(order))))
    return Loihi2Circuit(names=names, dt_s=c.dt_s, sources={k: tuple(v) for k, v in sources.items()},
                         lifs=tuple(lifs), denses=tuple(denses), process_of=process_of)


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


class _TraceRandom:
    """Lava's ``TraceRandom`` decay stream: one draw at construction, one per advance."""

    def __init__(self, seed: int, n_steps: int):
        # two advances per step (recv_traces advances before and after the post spikes)
        self.values = np.random.default_rng(seed).random(2 * n_steps + 1)

    def at_step(self, t: int) -> float:
        return float(self.values[2 * t])


def replay(circuit: Loihi2Circuit, rasters: dict, rng_seed: int = 0, record_weights: bool = True) -> dict:
    """Run the Lava model in numpy on played-in source spikes (:func:`input_raster`).

    Returns ``spikes``: neuron name -> spike steps in Brian2's numbering (Lava's time step
    minus 1); ``weights``: plastic connection name -> integer weight after every step
    ``(n_steps, n_post, n_pre)``; ``lava_steps``: Lava's time steps of the same spikes.
    """
    n_steps = next(iter(rasters.values())).shape[1]
    lifs = {p.name: p for p in circuit.lifs}
    v = {p.name: np.zeros(len(p.neurons), dtype=np.int64) for p in circuit.lifs}
    a_buff = {d.name: np.zeros(d.weights.shape[0], dtype=np.int64) for d in circuit.denses}
    W = {d.name: d.weights.astype(np.int64).copy() for d in circuit.denses}
    s_prev = {p.name: np.zeros(len(p.neurons), dtype=bool) for p in circuit.lifs}
    vmax = (1 << (UV_BITS - 1)) - 1
    learners = [d for d in circuit.denses if d.rule is not None]
    X = {d.name: np.zeros(d.weights.shape[1], dtype=np.int64) for d in learners}
    Y = {d.name: np.zeros(d.weights.shape[0], dtype=np.int64) for d in learners}
    # Lava's LearningDense seeds: x decay rng_seed, y decay rng_seed + 2, weights ConnVarRandom(2)
    xr = {d.name: _TraceRandom(rng_seed, n_steps) for d in learners}
    yr = {d.name: _TraceRandom(rng_seed + 2, n_steps) for d in learners}
    wr = {d.name: np.random.default_rng(CONN_RANDOM_SEED).random(n_steps + 1) for d in learners}
    # Lava evaluates np.exp(-t / tau) * trace; the same float64 numbers here
    decay_x = {d.name: np.exp(-1 / np.array([d.rule.x_tau])) for d in learners}
    decay_y = {d.name: np.exp(-1 / np.array([d.rule.y_tau])) for d in learners}
    spikes = {nm: [] for p in circuit.lifs for nm in p.neurons}
    w_hist = {d.name: np.zeros((n_steps,) + d.weights.shape, dtype=np.int64) for d in learners} \
        if record_weights else {}
    tmax = (1 << TRACE_BITS) - 1
    by_post: dict[str, list] = {}
    for d in circuit.denses:
        by_post.setdefault(d.post, []).append(d)
    for t in range(1, n_steps + 1):
        # spike phase: every LIF reads the activations its connections computed at t - 1
        s_now = {}
        for name, p in lifs.items():
            a_in = np.zeros(len(p.neurons), dtype=np.int64)
            for d in by_post.get(name, ()):
                a_in += a_buff[d.name]
            u = a_in << ACT_SHIFT
            dec = v[name] * (4096 - p.dv)
            dec = np.sign(dec) * (np.abs(dec) >> DECAY_SHIFT)
            vv = np.clip(dec + u, -vmax, vmax)
            fired = vv > (p.vth << VTH_SHIFT)
            vv[fired] = 0
            v[name] = vv
            s_now[name] = fired
            for j in np.flatnonzero(fired):
                spikes[p.neurons[j]].append(t)
        for d in circuit.denses:
            s_in = (rasters[d.pre][:, t - 1].astype(bool) if d.pre in rasters else s_now[d.pre])
            acc = W[d.name][:, s_in].sum(axis=1)
            a_buff[d.name] = (acc << d.weight_exp) if d.weight_exp > 0 else (acc >> -d.weight_exp)
            if d.rule is not None:
                post_spk = s_now[d.post]
                r = d.rule
                # learning phase (t_epoch = 1): traces decay, impulses, then the rule at post spikes
                xd = decay_x[d.name] * X[d.name]
                X[d.name] = (np.floor(xd) + (xr[d.name].at_step(t) < xd % 1)).astype(np.int64)
                X[d.name][s_in] = np.minimum(X[d.name][s_in] + 1, tmax)
                yd = decay_y[d.name] * Y[d.name]
                Y[d.name] = (np.floor(yd) + (yr[d.name].at_step(t) < yd % 1)).astype(np.int64)
                Y[d.name][post_spk] = np.minimum(Y[d.name][post_spk] + 1, tmax)
                if post_spk.any():
                    w = W[d.name]
                    y0 = post_spk[:, None]
                    acc = w << ACC_FRACTION
                    # product A * y0 * x1: factors 7 bits + 4 -> no shift
                    prod = y0 * np.clip(X[d.name], -(1 << TRACE_BITS), tmax)[None, :] * r.a_mant
                    prod = _shift_product(prod, TRACE_BITS + S_MANT_BITS, r.a_exp)
                    acc = np.clip(acc + prod, -(1 << ACC_BITS) - 1, (1 << ACC_BITS) - 1)
                    # product -B * y0 * (y1 - 1) * w: factors 7 + 9 bits + 4 -> shifted right by 5
                    y1m = np.clip(Y[d.name] - 1, -(1 << TRACE_BITS), tmax)[:, None]
                    wf = np.clip(w, -(1 << (WEIGHT_BITS + 1)), (1 << (WEIGHT_BITS + 1)) - 1)
                    prod = y0 * y1m * wf * (-r.b_mant)
                    prod = _shift_product(prod, TRACE_BITS + WEIGHT_BITS + 1 + S_MANT_BITS, r.b_exp)
                    acc = np.clip(acc + prod, -(1 << ACC_BITS) - 1, (1 << ACC_BITS) - 1)
                    acc = np.maximum(acc, 0)                   # excitatory sign mode
                    q = acc / float(1 << ACC_FRACTION)
                    new = (np.floor(q) + (wr[d.name][t] < q % 1)).astype(np.int64)
                    W[d.name] = np.clip((new << ACC_FRACTION) >> ACC_FRACTION, 0, (1 << WEIGHT_BITS) - 1)
                if record_weights:
                    w_hist[d.name][t - 1] = W[d.name]
        s_prev = s_now
    del s_prev
    return {"spikes": {nm: np.array(s, dtype=np.int64) - 1 for nm, s in spikes.items()},
            "lava_steps": {nm: np.array(s, dtype=np.int64) for nm, s in spikes.items()},
            "weights": w_hist, "final_weights": {k: v.copy() for k, v in W.items()}}


def _shift_product(prod: np.ndarray, width: int, exp: int) -> np.ndarray:
    """Lava's per-product scaling: right by ``max(0, width - 15)``, then left by ``exp + 7``
    (``np.left_shift`` of a negative count gives 0, as in Lava)."""
    prod = prod.astype(np.int64)
    shift = max(0, width - ACC_BITS)
    prod = prod >> shift
    s_exp = exp + 7
    if s_exp < 0:
        return np.zeros_like(prod)
    prod = prod << s_exp
    return np.clip(prod, -(1 << ACC_BITS) - 1, (1 << ACC_BITS) - 1)
