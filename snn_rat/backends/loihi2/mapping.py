"""Lava's widths and the mapping of a circuit to Lava processes (:func:`map_circuit`): its
input neurons as spike sources (``RingBuffer``) or ``LIF`` processes, the others as ``LIF``
processes, its synapse groups as ``Dense`` / ``LearningDense`` with 8-bit weights
(:func:`quantise`), the Oja rule as a ``Loihi2FLearningRule`` of Lava literals
(:func:`literal`); a drive as a ``LIF`` bias (:func:`bias_of`); recorded spikes as the
sources' data (:func:`input_raster`).  The arithmetic: :mod:`snn_rat.backends.loihi2`."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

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
    plastic = {p["k"]: p for p in c.plastic}
    sources, groups = _group_neurons(c, plastic, inputs)
    _check_lif_groups(c, groups)
    conns = _connections(c, plastic, sources, groups)
    lifs = []
    fitted: dict[int, tuple[int, Rule]] = {}   # plastic synapse -> (its exponent, its rule)
    for key, members in groups.items():
        lif, fit = _lif_process(c, key, members, plastic, max_vth, max_drive)
        if fit is not None:
            fitted[fit[0]] = fit[1:]
        lifs.append(lif)
    lif_by = {p.name: p for p in lifs}
    denses = [_dense_process(c, pre_p, post_p, kp, ks, plastic, fitted, sources, lif_by)
              for (pre_p, post_p, kp), ks in conns.items()]
    return Loihi2Circuit(names=c.names, dt_s=c.dt_s, sources={k: tuple(v) for k, v in sources.items()},
                         lifs=tuple(lifs), denses=tuple(denses))


def _group_neurons(c, plastic: dict, inputs: str) -> tuple[dict[str, list[str]], dict[str, list[int]]]:
    """The neurons by process: spike sources (names, with ``inputs = "spikes"``) and LIF
    processes (indices), the pre and post neuron of a plastic synapse each alone, the
    others one process per kind and time constant; refuses a plastic synapse from a
    neuron that has inputs."""
    names = c.names
    n = len(names)
    has_input = np.zeros(n, dtype=bool)
    has_input[c.post] = True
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
    return sources, groups


def _check_lif_groups(c, groups: dict[str, list[int]]) -> None:
    """Refuse a LIF process whose neurons are not at rest and reset at 0 with threshold 1,
    or do not share one time constant."""
    for key, members in groups.items():
        for attr in ("v_leak", "v_reset", "v_threshold", "tau_s"):
            vals = {float(getattr(c, attr)[i]) for i in members}
            want = {0.0} if attr in ("v_leak", "v_reset") else ({1.0} if attr == "v_threshold" else vals)
            if len(vals) > 1 or vals != want:
                raise ValueError(f"LIF process {key}: the loihi2 preset maps v_rest = v_reset = 0, a threshold "
                                 f"of 1 and one time constant per process (got {attr} {sorted(vals)})")


def _connections(c, plastic: dict, sources: dict[str, list[str]],
                 groups: dict[str, list[int]]) -> dict[tuple[str, str, int | None], list[int]]:
    """The synapses by connection process: (pre process, post process, the plastic
    synapse or None) -> synapse indices; a plastic synapse is a connection of its own."""
    names = c.names
    process_of = {nm: key for key, members in sources.items() for nm in members}   # neuron -> its process
    process_of.update({names[i]: key for key, members in groups.items() for i in members})
    conns: dict[tuple[str, str, int | None], list[int]] = {}
    for k in range(len(c.pre)):
        pre_p, post_p = process_of[names[c.pre[k]]], process_of[names[c.post[k]]]
        conns.setdefault((pre_p, post_p, k if k in plastic else None), []).append(k)
    return conns


def _lif_process(c, key: str, members: list[int], plastic: dict, max_vth: int,
                 max_drive: float) -> tuple[LifProcess, tuple[int, int, Rule] | None]:
    """The LIF process of neurons ``members``: its 12-bit decay and its threshold, and
    for the post neuron of a plastic synapse ``(synapse, exponent, rule)`` (else None)."""
    tau = float(c.tau_s[members[0]])
    dv = int(math.floor(4096 * (1.0 - math.exp(-c.dt_s / tau))))
    beta = (4096 - dv) / 4096.0
    ks_in = [k for k in range(len(c.post)) if int(c.post[k]) in members]
    vth_cap = _vth_cap(c, ks_in, plastic, dv, beta, max_vth, max_drive)
    plastic_in = [k for k in ks_in if k in plastic]
    if len(plastic_in) > 1:
        raise ValueError(f"LIF process {key}: {len(plastic_in)} plastic synapses onto one neuron; the loihi2 "
                         f"preset maps one (its rule's literal fixes the neuron's vth)")
    fit = None
    if plastic_in:
        k = plastic_in[0]
        vth, e, rule = _plastic_threshold(c, k, plastic[k], beta, vth_cap)
        fit = (k, e, rule)
    else:
        vth = 1 << int(math.floor(math.log2(vth_cap)))
    return LifProcess(name=key, neurons=tuple(c.names[i] for i in members), tau_s=tau, dv=dv, vth=vth), fit


def _vth_cap(c, ks_in: list[int], plastic: dict, dv: int, beta: float, max_vth: int, max_drive: float) -> int:
    """The largest threshold of a LIF process: one step's largest input (every synapse
    ``ks_in`` onto it at its top weight) must fit the 16-bit activation, and for a driven
    input neuron its bias for ``max_drive`` must fit Lava's bias."""
    bias_top = ((1 << (BIAS_MANT_BITS - 1)) - 1) << BIAS_EXP_MAX
    # the largest input of one step (every synapse at its top weight) must fit 16 bits
    top_sum = sum((plastic[k]["w_max"] if k in plastic else c.weights[k]) for k in ks_in)
    vth_cap = min(max_vth, int(((1 << (ACT_BITS - 1)) - 1) / (beta * max(top_sum, 1e-9))))
    if not ks_in:
        # a driven input neuron: its bias for max_drive, vth 2^6 dv / 4096 * I, must fit
        vth_cap = min(vth_cap, int(bias_top / ((1 << VTH_SHIFT) * dv / 4096.0 * max_drive)))
    return vth_cap


def _plastic_threshold(c, k: int, p: dict, beta: float, vth_cap: int) -> tuple[int, int, Rule]:
    """The post neuron's ``vth``, the connection's exponent and the rule of plastic
    synapse ``k``: ``B`` the literal nearest ``eta``, ``A`` the largest literal whose
    ``w_max`` fits 8 bits, ``vth`` what makes ``A`` exact (up to its rounding)."""
    b_mant, b_exp = literal(p["eta"] * 2.0 ** 5)
    eta_eff = b_mant * 2.0 ** (b_exp - 5)
    # vth / 2^e = A / (eta_eff beta): take the largest literal A whose w_max fits 8 bits
    a_top = ((1 << WEIGHT_BITS) - 1) * eta_eff / p["w_max"]
    cands = [(m * 2.0 ** e, m, e) for e in range(MIN_LITERAL_EXP, MAX_LITERAL_EXP + 1)
             for m in range(1, MAX_LITERAL_MANT + 1) if m * 2.0 ** e <= a_top]
    if not cands:
        raise ValueError(f"plastic synapse {c.names[c.pre[k]]}->{c.names[c.post[k]]}: no learning-rule "
                         f"literal fits w_max = {p['w_max']} in 8-bit weights")
    a_val, a_mant, a_exp = max(cands)
    ratio = a_val / (eta_eff * beta)              # vth / 2^e of the plastic connection
    e = int(math.floor(math.log2(vth_cap / ratio)))
    vth = int(round(ratio * 2.0 ** e))
    rule = Rule(a_mant=a_mant, a_exp=a_exp, b_mant=b_mant, b_exp=b_exp,
                x_tau=int(round(p["tau_pre_s"] / c.dt_s)), y_tau=int(round(p["tau_post_s"] / c.dt_s)),
                eta=float(p["eta"]), eta_eff=eta_eff)
    return vth, e, rule


def _dense_process(c, pre_p: str, post_p: str, kp: int | None, ks: list[int], plastic: dict,
                   fitted: dict[int, tuple[int, Rule]], sources: dict[str, list[str]],
                   lif_by: dict[str, LifProcess]) -> DenseProcess:
    """The ``Dense`` (``kp``: the plastic synapse, a ``LearningDense``) of synapses ``ks``
    from process ``pre_p`` to ``post_p``: their 8-bit weights and the smallest exponent
    that holds the largest (for a plastic one, the exponent its rule was fitted for)."""
    names = c.names
    post = lif_by[post_p]
    beta = post.beta
    pre_members = sources.get(pre_p) or list(lif_by[pre_p].neurons)
    tops = [plastic[k]["w_max"] if k in plastic else c.weights[k] for k in ks]
    top = max(tops) * beta * post.vth
    e = int(math.ceil(math.log2(top / ((1 << WEIGHT_BITS) - 1)))) if top > 0 else 0
    if kp is not None:
        e = fitted[kp][0]          # the exponent the rule's literal A was chosen for
    W = np.zeros((len(post.neurons), len(pre_members)), dtype=np.int64)
    entries = []
    for k in ks:
        row = post.neurons.index(names[c.post[k]])
        col = pre_members.index(names[c.pre[k]])
        W[row, col] = quantise(c.weights[k], beta * post.vth, e)
        entries.append((row, col, k))
    name = f"{pre_p}_to_{post_p}" if kp is None else f"{names[c.pre[kp]]}_to_{names[c.post[kp]]}"
    return DenseProcess(name=name, pre=pre_p, post=post_p, weights=W, weight_exp=e,
                        rule=fitted[kp][1] if kp is not None else None, entries=tuple(entries))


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
