"""Lava's widths and the mapping of a circuit to Lava processes (:func:`map_circuit`): its
input neurons as spike sources (``RingBuffer``) or ``LIF`` processes, the others as ``LIF``
processes, its synapse groups as ``Dense`` / ``LearningDense`` with 8-bit weights
(:func:`quantise`), the Oja rule as a ``Loihi2FLearningRule`` and the error rule as a
``Loihi3FLearningRule`` of Lava literals (:mod:`.rules`: :func:`literal`, and the threshold
shared by several plastic connections onto one neuron, :func:`~.rules.fit_rules`); a drive as a ``LIF`` bias (:func:`bias_of`); recorded spikes as the
sources' data (:func:`input_raster`).  The arithmetic: :mod:`snn_rat.backends.loihi2`."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# the rule's widths and literals live in .rules; this module re-exports them
from .rules import (MAX_LITERAL_EXP, MAX_LITERAL_MANT, MIN_LITERAL_EXP, WEIGHT_BITS, Rule,  # noqa: F401
                    fit_error_rules, fit_rules, literal)

DECAY_SHIFT = 12          # decays are 12-bit: v * (4096 - dv) >> 12
UV_BITS = 24              # u and v are 24-bit signed
V_MAX = (1 << (UV_BITS - 1)) - 1
VTH_BITS = 17             # vth is 17-bit unsigned, shifted left by 6
VTH_SHIFT = 6
ACT_SHIFT = 6             # a_in is shifted left by 6 before it joins u
ACT_BITS = 16             # the activation between Dense and LIF is 16-bit signed
TRACE_BITS = 7            # learning traces x1, y1: 0..127
ACC_BITS = 15             # learning accumulator (unsigned width)
ACC_FRACTION = 7          # the weight is shifted left by 7 in the accumulator
S_MANT_BITS = 4           # the literal's mantissa counts as 4 bits in the product width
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
    traces: tuple[int, int] | None = None   # an error rule's post neuron: (y1 tau, y2 tau) in steps
    y3: int = 0                             # ... and the constant y3 it sends (its rules' decay term)

    @property
    def beta(self) -> float:
        """``beta' = (4096 - dv) / 4096``: the share of ``v`` one step's decay keeps."""
        return (4096 - self.dv) / 4096.0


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
    port: str = "a_in"            # or "third": the teacher's spikes into the post's third-factor input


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


def map_circuit(nir_circuit, inputs: str = "spikes", max_vth: int = (1 << VTH_BITS) - 1,
                max_drive: float = 10.0) -> Loihi2Circuit:
    """Lava processes for a circuit read from its NIR file
    (:func:`snn_rat.backends.fixed_point.parse_nir`).

    ``inputs = "spikes"``: input neurons (no incoming synapse) become spike sources
    (``RingBuffer``), played from a recording.  ``inputs = "lif"`` (the closed loop): they
    are ``LIF`` processes too, driven by their bias (:meth:`Loihi2Backend.set_drives`), with
    the largest power-of-two ``vth`` whose bias for a drive of ``max_drive`` still fits
    Lava's 13-bit mantissa and 3-bit exponent.

    A ``LearningDense`` learns every entry of its matrix, so the plastic synapses make the
    processes: the post neuron of a plastic synapse is a process of its own, and its
    pre neurons share one only when they have the same plastic synapses (same post
    neurons, same rule), sensor or not; then each ``LearningDense`` holds plastic synapses
    of one rule and nothing else.  The other neurons share one process per kind and time
    constant.  Several plastic connections onto one neuron share its ``vth``
    (:func:`~.rules.fit_rules`, :func:`~.rules.fit_error_rules`), each with its own weight
    exponent.  An error rule's post neuron keeps two traces (``LifProcess.traces``), sends
    a constant third (``LifProcess.y3``, the scale of its rules' decay term ``C x0 y3 w``)
    and gets its teacher's spikes through a ``Dense`` into its third-factor input.
    """
    if inputs not in ("spikes", "lif"):
        raise ValueError(f"inputs must be 'spikes' or 'lif' (got {inputs!r})")
    c = nir_circuit
    plastic = {p["k"]: p for p in c.plastic}
    for p in plastic.values():
        if p["rule"] not in ("oja", "error"):
            raise ValueError(f"the loihi2 preset maps Oja's rule and the error rule; plastic synapse "
                             f"{c.names[c.pre[p['k']]]}->{c.names[c.post[p['k']]]} has rule {p['rule']!r}")
    sources, groups = _group_neurons(c, plastic, inputs)
    _check_lif_groups(c, groups)
    conns = _connections(c, plastic, sources, groups)
    lifs = []
    fitted: dict[str, tuple[int, Rule]] = {}   # plastic connection -> (its exponent, its rule)
    for key, members in groups.items():
        onto = [(_conn_name(ck), plastic[ks[0]]) for ck, ks in conns.items() if ck[1] == key and ck[2]]
        lif, fit = _lif_process(c, key, members, plastic, onto, max_vth, max_drive)
        fitted.update(fit)
        lifs.append(lif)
    lif_by = {p.name: p for p in lifs}
    denses = [_dense_process(c, ck, ks, plastic, fitted, sources, lif_by) for ck, ks in conns.items()]
    denses += _teacher_denses(c, plastic, sources, groups)
    return Loihi2Circuit(names=c.names, dt_s=c.dt_s, sources={k: tuple(v) for k, v in sources.items()},
                         lifs=tuple(lifs), denses=tuple(denses))


def _rule_key(p: dict) -> tuple:
    if p["rule"] == "error":
        return ("error", int(p["teacher"])) + tuple(float(p[k]) for k in ("eta", "gain", "tau_teacher_s",
                                                                           "tau_post_s", "w_min", "w_max")) \
            + (float(p.get("decay", 0.0)),)
    return tuple(float(p[k]) for k in ("eta", "tau_pre_s", "tau_post_s", "w_min", "w_max"))


def _group_neurons(c, plastic: dict, inputs: str) -> tuple[dict[str, list[str]], dict[str, list[int]]]:
    """The neurons by process: spike sources (names, with ``inputs = "spikes"``) and LIF
    processes (indices).  A plastic post neuron is alone; plastic pre neurons (sensor or
    not) share a process when their plastic synapses are the same (post neurons and
    rules), named after their common prefix; the others one per kind and time constant
    (the sources one ``sensors``)."""
    names = c.names
    has_input = np.zeros(len(names), dtype=bool)
    has_input[c.post] = True
    plastic_post = {int(c.post[k]) for k in plastic}
    signature: dict[int, list] = {}
    for k, p in plastic.items():
        signature.setdefault(int(c.pre[k]), []).append((int(c.post[k]), _rule_key(p)))
    buckets: dict[tuple, list[int]] = {}
    for i in range(len(names)):
        source = bool(not has_input[i] and inputs == "spikes")
        kind = "lif" if has_input[i] else "sensor"
        if i in plastic_post:
            key: tuple = ("post", i)
        elif i in signature:
            key = ("pre", source, kind, float(c.tau_s[i]), tuple(sorted(signature[i])))
        else:
            key = ("rest", source, kind, float(c.tau_s[i]) if not source else 0.0)
        buckets.setdefault(key, []).append(i)
    sources: dict[str, list[str]] = {}
    groups: dict[str, list[int]] = {}
    for key, members in buckets.items():
        if key[0] == "rest":
            name = "sensors" if key[1] else f"{key[2]}_tau{key[3] * 1e3:g}ms"
        else:
            name = names[members[0]] if len(members) == 1 else _common_name([names[i] for i in members])
        while name in sources or name in groups or (len(members) > 1 and name in names):
            name += "_"
        if key[0] != "post" and key[1]:
            sources[name] = [names[i] for i in members]
        else:
            groups[name] = members
    return sources, groups


def _common_name(members: list[str]) -> str:
    """The longest common prefix of ``members`` without its trailing ``_`` (``place_0``,
    ``place_1`` -> ``place``), else ``members[0]`` with ``_group``."""
    prefix = members[0]
    for nm in members[1:]:
        while not nm.startswith(prefix):
            prefix = prefix[:-1]
    prefix = prefix.rstrip("_")
    return prefix or f"{members[0]}_group"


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
                 groups: dict[str, list[int]]) -> dict[tuple, list[int]]:
    """The synapses by connection process: (pre process, post process, the plastic
    synapses' rule or None) -> synapse indices.  A plastic connection holds every pair of
    its pre and post neurons (a ``LearningDense`` would grow a missing one)."""
    names = c.names
    process_of = {nm: key for key, members in sources.items() for nm in members}   # neuron -> its process
    process_of.update({names[i]: key for key, members in groups.items() for i in members})
    size = {key: len(members) for key, members in list(sources.items()) + list(groups.items())}
    conns: dict[tuple, list[int]] = {}
    for k in range(len(c.pre)):
        pre_p, post_p = process_of[names[c.pre[k]]], process_of[names[c.post[k]]]
        conns.setdefault((pre_p, post_p, _rule_key(plastic[k]) if k in plastic else None), []).append(k)
    for (pre_p, post_p, rule), ks in conns.items():
        if rule is not None and len(ks) != size[pre_p] * size[post_p]:
            raise ValueError(f"plastic connection {pre_p}->{post_p}: {len(ks)} plastic synapses for "
                             f"{size[pre_p]} x {size[post_p]} neurons; a LearningDense learns every pair")
    return conns


def _conn_name(ck: tuple) -> str:
    """A connection's name: ``PRE_to_POST`` of its processes (one plastic connection per
    pair of processes, since pre neurons share a process only with the same rules)."""
    return f"{ck[0]}_to_{ck[1]}"


def _lif_process(c, key: str, members: list[int], plastic: dict, onto: list[tuple[str, dict]], max_vth: int,
                 max_drive: float) -> tuple[LifProcess, dict[str, tuple[int, Rule]]]:
    """The LIF process of neurons ``members``: its 12-bit decay and its threshold, and
    per plastic connection onto it (``onto``: name, rule) its exponent and rule."""
    tau = float(c.tau_s[members[0]])
    dv = int(math.floor(4096 * (1.0 - math.exp(-c.dt_s / tau))))
    beta = (4096 - dv) / 4096.0
    ks_in = [k for k in range(len(c.post)) if int(c.post[k]) in members]
    vth_cap = _vth_cap(c, ks_in, plastic, dv, beta, max_vth, max_drive)
    fit: dict[str, tuple[int, Rule]] = {}
    kinds = {p["rule"] for _, p in onto}
    traces, y3 = None, 0
    if kinds == {"error"}:
        vth, fit = fit_error_rules(key, onto, beta, vth_cap, c.dt_s)
        traces = _error_traces(key, onto, fit)
        y3 = max(r.y3 for _, r in fit.values())
    elif onto:
        if len(kinds) > 1:
            raise ValueError(f"LIF process {key}: the loihi2 preset maps Oja's rule or the error rule onto one "
                             f"neuron, not both")
        vth, fit = fit_rules(key, onto, beta, vth_cap, c.dt_s)
    else:
        vth = 1 << int(math.floor(math.log2(vth_cap)))
    return LifProcess(name=key, neurons=tuple(c.names[i] for i in members), tau_s=tau, dv=dv, vth=vth,
                      traces=traces, y3=y3), fit


def _error_traces(key: str, onto: list[tuple[str, dict]], fit: dict) -> tuple[int, int]:
    """The post neuron's two traces, ``y1`` its own and ``y2`` its teacher's (taus in
    steps): one teacher, one ``tau_post`` and one ``tau_teacher`` for every error rule onto
    it (a neuron sends one ``y1`` and one ``y2``)."""
    seen = {(int(p["teacher"]), fit[name][1].y_tau, fit[name][1].teacher_tau) for name, p in onto}
    if len(seen) > 1:
        raise ValueError(f"LIF process {key}: its error rules need one teacher, one tau_post_s and one "
                         f"tau_teacher_s (the neuron sends one post trace y1 and one teacher trace y2); got "
                         f"(teacher, tau_post, tau_teacher in steps) {sorted(seen)}")
    _, y_tau, r_tau = seen.pop()
    return y_tau, r_tau


def _teacher_denses(c, plastic: dict, sources: dict[str, list[str]],
                    groups: dict[str, list[int]]) -> list[DenseProcess]:
    """Per error rule's post neuron, a ``Dense`` from its teacher's process into its
    third-factor input (``port = "third"``): weight 1 at the teacher, 0 elsewhere, so the
    neuron receives its teacher's spikes (one step later, as every ``Dense`` delivers)."""
    names = c.names
    process_of = {nm: key for key, members in sources.items() for nm in members}
    process_of.update({names[i]: key for key, members in groups.items() for i in members})
    teacher_of = {int(c.post[k]): int(p["teacher"]) for k, p in plastic.items() if p["rule"] == "error"}
    out = []
    for post, teacher in sorted(teacher_of.items()):
        pre_p, post_p = process_of[names[teacher]], process_of[names[post]]
        members = sources.get(pre_p) or [names[i] for i in groups[pre_p]]
        W = np.zeros((1, len(members)), dtype=np.int64)
        W[0, members.index(names[teacher])] = 1
        out.append(DenseProcess(name=f"{pre_p}_teaches_{post_p}", pre=pre_p, post=post_p, weights=W,
                                weight_exp=0, port="third"))
    return out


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


def _dense_process(c, ck: tuple, ks: list[int], plastic: dict, fitted: dict[str, tuple[int, Rule]],
                   sources: dict[str, list[str]], lif_by: dict[str, LifProcess]) -> DenseProcess:
    """The ``Dense`` (a plastic connection: ``LearningDense``) of synapses ``ks`` from
    process ``ck[0]`` to ``ck[1]``: their 8-bit weights and the smallest exponent that
    holds the largest (for a plastic one, the exponent its rule was fitted for)."""
    names = c.names
    pre_p, post_p, rule = ck
    name = _conn_name(ck)
    post = lif_by[post_p]
    beta = post.beta
    pre_members = sources.get(pre_p) or list(lif_by[pre_p].neurons)
    tops = [plastic[k]["w_max"] if k in plastic else c.weights[k] for k in ks]
    top = max(tops) * beta * post.vth
    e = int(math.ceil(math.log2(top / ((1 << WEIGHT_BITS) - 1)))) if top > 0 else 0
    if rule is not None:
        e = fitted[name][0]          # the exponent the rule's literal A was chosen for
    W = np.zeros((len(post.neurons), len(pre_members)), dtype=np.int64)
    entries = []
    for k in ks:
        row = post.neurons.index(names[c.post[k]])
        col = pre_members.index(names[c.pre[k]])
        W[row, col] = quantise(c.weights[k], beta * post.vth, e)
        entries.append((row, col, k))
    return DenseProcess(name=name, pre=pre_p, post=post_p, weights=W, weight_exp=e,
                        rule=fitted[name][1] if rule is not None else None, entries=tuple(entries))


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
