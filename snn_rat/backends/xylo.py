"""The frozen circuit of a NIR file mapped onto SynSense Xylo's integer specification.

:func:`map_circuit` turns a circuit read from the project's NIR export
(:func:`snn_rat.backends.fixed_point.parse_nir`, every neuron a ``LIF``) into the arrays of
``XyloSim.from_specification`` (Rockpool 3.1, ``rockpool.devices.xylo.syns61201``, the
Xylo Audio 2 SNN core: 16 input channels, 1000 hidden neurons, 8 readout neurons, two
synaptic currents per hidden neuron, 8-bit weights, 16-bit states).  The simulator runs in
its side environment (:mod:`snn_rat.backends.xylo_env`); this module is numpy only.

The two neuron models, per time step ``n`` of ``dt`` (1 ms here):

Brian2 (the project's LIF, :mod:`snn_rat.backends.brian2`; ``a = exp(-dt / tau_m)``)::

    v <- a v                              (not while refractory)
    spike if v > v_th; then v <- 0 and refractory for r = refractory_s / dt steps
    v <- v + sum of w over the step's presynaptic spikes   (dropped while refractory)

so a jump ``w`` made at step ``n`` is first tested at ``n + 1`` as ``a w``, and the test
value of a train of jumps since the last spike is ``u(k) = sum w a^(k - n_i)`` (``k > n_i``).

Xylo (``xylosim`` 0.1.3, ``XyloIAFNeuron::evolve``, all integers, 16-bit saturating
``clip``; ``dec(x, d) = x >> d``, or ``sign(x)`` where that is 0)::

    I_j <- clip(I_j + sum W_in 2^s_in (input spikes of step n) + sum W_rec 2^s_rec (hidden spikes of n - 1))
    I_j <- I_j - dec(I_j, dash_syn_j)                                   j = 1, 2
    V   <- clip(V + clip(-dec(V, dash_mem) + I_1 + I_2 + bias))
    while V >= threshold: a spike, V <- V - threshold                     (at most 31 a step)

(``-dec`` is int16: ``-(-32768)`` stays ``-32768``).  With ``dash_mem = 0`` the membrane
forgets its last value, ``V = I_1 + I_2``, and a weight ``W`` into current ``j`` gives
``V(k) = W b_j^(k+1)`` at step ``n + k`` with ``b_j = 1 - 2^-dash_syn_j``: the membrane
*is* the two currents, tested in the step of the input (one step before Brian2's test).

The mapping rule, the same for every hidden neuron (:attr:`XyloMap.changes` lists it for
the circuit at hand):

1. the circuit's input neurons (no synapse drives them) become Xylo's input channels,
   carrying their recorded spikes (at most 16: ``spatial_memory``'s 27 are refused); every
   other neuron is a hidden neuron; a motor neuron (``motion``) is a hidden neuron with a
   readout neuron that relays its spikes (one step later, as Xylo's readout does);
2. **the post-synaptic response** ``a^k`` (after the test step) **is two exponentials**:
   ``dash_mem = 0``, currents of ``d1`` and ``d2 = d1 + 1`` with
   ``tau(d1) <= tau_m < tau(d2)``, ``tau(d) = -dt / ln(1 - 2^-d)``; each weight is split
   ``c1 : c2`` (``c1 + c2 = 1``) so the response's area over its value at the test step is
   Brian2's, ``sum_k a^k = 1 / (1 - a)``:
   ``sum_j c_j (2^d_j - 1) = (sum_j c_j b_j) / (1 - a)``, i.e. ``c2 = A1 / (A1 - A2)``,
   ``A_j = 2^d_j - 1 - b_j / (1 - a)`` (the DC gain of an integrator, as in Brian2);
3. **the threshold condition of one spike**: per neuron a gain ``G`` (state units per unit
   of ``w``) with ``W_j = round(c_j w G / 2^s_in)``, and a threshold of its own,
   ``threshold = floor(V0 v_th / (a w*)) + 1`` where ``V0`` is the integer response (step 0)
   of the neuron's synapse ``w*`` nearest its single-spike condition (smallest
   ``|a w - v_th|``): Xylo fires on that spike from rest exactly when Brian2 does
   (``a w > v_th``); ``G`` is the largest for which the neuron's states stay within 16 bits
   (``threshold (1 + sum_i a w_i / v_th) < 2^15``) and one ``s_in`` fits every weight in 8 bits;
4. **the reset to 0 and the refractory period** by saturation (``weight_shift_rec = 8``;
   ``W << s`` is 16-bit, so one recurrent spike brings at most ``-128 << 8 = -2^15``, and
   each spike is added with saturation): the neuron's spike at ``n`` puts ``-2^15`` on
   current 1 at ``n + 1`` (``V < 0``: no second spike), and a chain of four helper hidden
   neurons (``NAME~1`` .. ``NAME~4``: ``dash_mem 0``, one current of ``dash_syn 1``,
   threshold ``16000``; each fires once, a step after the one before) puts ``-2^15`` on
   current 1 at ``n + 2`` (now saturated at ``-2^15``, whatever it held), restores it at
   ``n + 3`` by exactly what the saturated value decayed to,
   ``2^15 - 2^(15 - d) = 256 (128 - 2^(7 - d))``, and does the same to current 2 at
   ``n + 3``, ``n + 4`` and ``n + 5``: both currents restart from 0, as ``v`` does, and no
   spike is possible meanwhile (``V < 0``).  The two currents are erased one after the
   other so that ``V = I_1 + I_2`` never reaches ``-2^15`` (with ``dash_mem = 0`` it would
   stay there: ``-dec(-2^15, 0)`` is ``-2^15`` in 16 bits).  Inputs of ``n + 1`` and
   ``n + 2`` are dropped, as Brian2's refractory period drops them; current 2's share of
   inputs at ``n + 3`` and ``n + 4`` is dropped too;
5. the plastic synapses keep the weights of the NIR file (no learning on Xylo).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

MAX_INPUTS, MAX_HIDDEN, MAX_OUTPUTS = 16, 1000, 8
STATE_MAX = 2 ** 15 - 1          # 16-bit states
SHIFT_REC = 8                    # -128 << 8 = -2^15, the most one spike can bring (W << s is 16-bit)
N_HELPERS = 4                    # the reset's chain: erase, restore + erase, erase, restore
HELPER_THRESHOLD = 16000         # a helper's first response, 32512 - (32512 >> 1) = 16256, fires it once
HELPER_WEIGHT = 127              # 127 << 8 = 32512 onto the next helper's current
ERASE_WEIGHT = -128
MAX_SHIFT = 8                    # 127 << 8 still fits 16 bits
MAX_DASH = 15


@dataclass(frozen=True)
class XyloMap:
    """A circuit on Xylo: ``inputs`` (input channel -> name), ``hidden`` (hidden neuron ->
    name: the driven ``neurons``, then their reset helpers), ``outputs`` (readout -> the
    hidden neuron it relays), ``spec`` (``XyloSim.from_specification``'s keywords),
    ``thresholds`` (state units), ``weights_effective`` (the weights as Xylo holds them, in
    the project's units, synapse order) and ``changes`` (what the mapping changed)."""

    names: tuple[str, ...]
    dt_s: float
    inputs: tuple[str, ...]
    hidden: tuple[str, ...]
    neurons: tuple[str, ...]
    outputs: tuple[str, ...]
    spec: dict
    thresholds: dict
    weights_effective: np.ndarray
    changes: tuple[str, ...] = field(default=())


def tau_of_dash(dash: int, dt_s: float) -> float:
    """The time constant (s) of a per-step decay ``1 - 2^-dash``."""
    return -dt_s / math.log(1.0 - 2.0 ** -dash)


def current_pair(tau_s: float, dt_s: float) -> tuple[int, int, float]:
    """``(d1, d2, c2)``: the two synaptic decays bracketing ``tau_s`` (``tau(d1) <= tau_s <
    tau(d2)``, ``d2 = d1 + 1``) and the share ``c2`` of each weight on the slower one that
    gives the response ``c1 b1^(k+1) + c2 b2^(k+1)`` the area of Brian2's ``a^(k+1)``
    relative to its first value (``b_j = 1 - 2^-d_j``, ``a = exp(-dt / tau_s)``):
    ``c2 = A1 / (A1 - A2)``, ``A_j = 2^d_j - 1 - b_j / (1 - a)``.  Refuses a time constant
    outside ``[tau(1), tau(15))``."""
    if not tau_of_dash(1, dt_s) <= tau_s < tau_of_dash(MAX_DASH, dt_s):
        raise ValueError(f"tau_m {tau_s * 1e3:g} ms is outside what two Xylo currents can make at dt "
                         f"{dt_s * 1e3:g} ms ([{tau_of_dash(1, dt_s) * 1e3:.2f}, {tau_of_dash(MAX_DASH, dt_s) * 1e3:.0f}) ms)")
    d1 = max(d for d in range(1, MAX_DASH) if tau_of_dash(d, dt_s) <= tau_s)
    d2 = d1 + 1
    a = math.exp(-dt_s / tau_s)
    A = [2.0 ** d - 1 - (1 - 2.0 ** -d) / (1 - a) for d in (d1, d2)]
    return d1, d2, A[0] / (A[0] - A[1])


def _dec(x: int, d: int) -> int:
    """Xylo's decay step ``x >> d``, or ``sign(x)`` where that is 0."""
    dx = x >> d
    return dx if dx != 0 else (1 if x > 0 else -1 if x < 0 else 0)


def first_response(q: tuple[int, int], dashes: tuple[int, int], shift: int) -> int:
    """``V`` in the step of one input spike from rest: ``sum_j (W_j 2^s) - dec(W_j 2^s, d_j)``."""
    return sum(w * 2 ** shift - _dec(w * 2 ** shift, d) for w, d in zip(q, dashes))


def restore_weight(dash: int) -> int:
    """The recurrent weight (``<< SHIFT_REC``) that brings a current saturated at ``-2^15``
    and decayed once back to 0: ``(2^15 - 2^(15 - dash)) / 2^8``, rounded where not whole
    (``dash`` above 7)."""
    return int(round((2 ** 15 + _dec(-2 ** 15, dash)) / 2 ** SHIFT_REC))


def map_circuit(circuit, outputs=("motion",), weight_bits: int = 8) -> XyloMap:
    """``circuit`` (a :class:`~snn_rat.backends.fixed_point.nir_circuit.NirCircuit`) as a
    Xylo specification; ``outputs`` the neurons read out (each gets a readout neuron).

    The steps, each a function of this module: :func:`assign_neurons` (input channels,
    driven and readout neurons, Xylo's limits), :func:`neuron_parameters` (per driven
    neuron its two currents, the split of its weights and its reference synapse),
    :func:`weight_matrices` (gains, the 8-bit matrices, the thresholds, the reset helpers),
    :func:`specification` and :func:`change_list`."""
    names, dt = tuple(circuit.names), float(circuit.dt_s)
    inputs, neurons, outputs = assign_neurons(circuit, outputs)
    params = neuron_parameters(circuit, neurons)
    w_in, w_rec, thresholds, shift_in, q, eff = weight_matrices(circuit, inputs, neurons, params, weight_bits)
    hidden = neurons + tuple(f"{n}~{k}" for n in neurons for k in range(1, N_HELPERS + 1))
    spec = specification(w_in, w_rec, hidden, neurons, outputs, params, thresholds, shift_in, dt, weight_bits)
    changes = change_list(circuit, inputs, neurons, outputs, params, thresholds, shift_in, q, eff)
    return XyloMap(names=names, dt_s=dt, inputs=inputs, hidden=hidden, neurons=neurons, outputs=outputs, spec=spec,
                   thresholds=thresholds, weights_effective=eff, changes=tuple(changes))


def assign_neurons(circuit, outputs) -> tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...]]:
    """``(inputs, driven, outputs)``: the neurons no synapse drives (Xylo's input
    channels), the driven ones (hidden neurons, each with two reset helpers), and the
    read-out ones; refuses a circuit beyond Xylo's 16 inputs, 1000 hidden or 8 readout
    neurons, an output that is no driven neuron, a driven neuron whose ``v_leak`` or
    ``v_reset`` is not 0, or whose refractory period is not 2 steps (the reset takes two)."""
    names = tuple(circuit.names)
    driven = set(int(j) for j in circuit.post)
    inputs = tuple(n for k, n in enumerate(names) if k not in driven)
    hidden = tuple(n for k, n in enumerate(names) if k in driven)
    if len(inputs) > MAX_INPUTS:
        raise ValueError(f"the circuit has {len(inputs)} input neurons ({', '.join(inputs)}); Xylo has "
                         f"{MAX_INPUTS} input channels")
    if (1 + N_HELPERS) * len(hidden) > MAX_HIDDEN:
        raise ValueError(f"the circuit has {len(hidden)} driven neurons, each {1 + N_HELPERS} on Xylo (its "
                         f"{N_HELPERS} reset helpers); Xylo has {MAX_HIDDEN} hidden neurons")
    outputs = tuple(outputs)
    if len(outputs) > MAX_OUTPUTS or any(o not in hidden for o in outputs):
        raise ValueError(f"outputs {outputs}: each must be a driven neuron of the circuit ({', '.join(hidden)}), "
                         f"at most {MAX_OUTPUTS}")
    for key in ("v_leak", "v_reset"):
        bad = [names[j] for j in range(len(names)) if names[j] in hidden and abs(getattr(circuit, key)[j]) > 1e-12]
        if bad:
            raise ValueError(f"{key} of {bad} is not 0; Xylo's neurons rest and reset at 0")
    dt = float(circuit.dt_s)
    bad = [names[j] for j in range(len(names))
           if names[j] in hidden and int(round(float(circuit.refractory_s[j]) / dt)) != 2]
    if bad:
        raise ValueError(f"the refractory period of {bad} is not 2 steps; the reset by saturation takes two")
    return inputs, hidden, outputs


def neuron_parameters(circuit, neurons) -> dict[str, dict]:
    """Per driven neuron: ``tau`` (s), ``a`` (``exp(-dt/tau)``), ``vth``, its currents'
    ``dashes`` and weight shares ``c`` (:func:`current_pair`), and ``ref``, the index of
    its synapse nearest the single-spike condition (smallest ``|a w - v_th|``)."""
    idx = {n: k for k, n in enumerate(circuit.names)}
    dt = float(circuit.dt_s)
    out = {}
    for n in neurons:
        tau = float(circuit.tau_s[idx[n]])
        d1, d2, c2 = current_pair(tau, dt)
        a = math.exp(-dt / tau)
        vth = float(circuit.v_threshold[idx[n]])
        syn = [k for k, b in enumerate(circuit.post) if int(b) == idx[n]]
        ref = min(syn, key=lambda k: (abs(a * float(circuit.weights[k]) - vth), k))
        out[n] = {"tau": tau, "a": a, "vth": vth, "dashes": (d1, d2), "c": (1.0 - c2, c2), "ref": ref,
                  "synapses": syn}
    return out


def weight_matrices(circuit, inputs, neurons, params, weight_bits: int):
    """``(w_in, w_rec, thresholds, shift_in, q, eff)``: the integer matrices (inputs x
    hidden x 2, hidden x hidden x 2: the driven neurons, then their reset helpers), each
    synapse ``round(c_j w gain / 2^s)`` on current ``j`` (:func:`input_gains`; one input
    shift ``s`` fitting every weight in 8 bits, ``s = 8`` from a driven neuron), the
    thresholds and held weights (:func:`thresholds_and_weights`), the reset
    (:func:`reset_weights`), and each synapse's integer pair ``q``."""
    names = tuple(circuit.names)
    top = 2 ** (weight_bits - 1) - 1
    nh = (1 + N_HELPERS) * len(neurons)
    hidx = {n: k for k, n in enumerate(neurons)}
    per_unit = input_gains(circuit, neurons, params)
    from_input = [names[a] in inputs for a in circuit.pre]
    raw = [abs(float(w)) * per_unit[names[b]] * c for w, b, fi in zip(circuit.weights, circuit.post, from_input)
           if fi for c in params[names[b]]["c"]]
    shift_in = 0
    while raw and max(raw) / 2 ** shift_in > top + 0.5:
        shift_in += 1
    if shift_in > MAX_SHIFT:
        raise ValueError(f"input weights need a shift of {shift_in}; W << s is 16-bit on Xylo (at most {MAX_SHIFT})")
    w_in = np.zeros((len(inputs), nh, 2), np.int64)
    w_rec = np.zeros((nh, nh, 2), np.int64)
    q = []
    for k, (a, b) in enumerate(zip(circuit.pre, circuit.post)):
        post = names[b]
        s = shift_in if from_input[k] else SHIFT_REC
        pair = tuple(int(round(float(circuit.weights[k]) * per_unit[post] * c / 2 ** s)) for c in params[post]["c"])
        q.append(pair)
        for j in range(2):
            if from_input[k]:
                w_in[inputs.index(names[a]), hidx[post], j] += pair[j]
            else:
                w_rec[hidx[names[a]], hidx[post], j] += pair[j]
    thresholds, eff = thresholds_and_weights(circuit, neurons, params, q, from_input, shift_in)
    reset_weights(w_rec, neurons, params)
    if max(np.abs(w_in).max(initial=0), np.abs(w_rec).max(initial=0)) > top + 1:
        raise ValueError("a weight does not fit Xylo's 8 bits")
    return w_in, w_rec, thresholds, shift_in, q, eff


def input_gains(circuit, neurons, params) -> dict[str, float]:
    """Per driven neuron the state units put into its currents per unit of ``w``:
    ``a G / sum_j c_j b_j`` (first response ``a w G``), ``G`` the largest gain with
    ``G v_th (1 + sum_i a |w_i| / v_th) <= 2^15 - 1``."""
    out = {}
    for n in neurons:
        p = params[n]
        load = 1.0 + sum(p["a"] * abs(float(circuit.weights[k])) / p["vth"] for k in p["synapses"])
        b = [1.0 - 2.0 ** -d for d in p["dashes"]]
        out[n] = p["a"] * STATE_MAX / load / p["vth"] / sum(c * bj for c, bj in zip(p["c"], b))
    return out


def thresholds_and_weights(circuit, neurons, params, q, from_input, shift_in: int) -> tuple[dict, np.ndarray]:
    """The threshold per driven neuron, ``floor(V0 v_th / (a w*)) + 1`` (``V0`` the integer
    first response of its reference synapse), and each synapse's weight as Xylo holds it
    (the ``w`` whose Brian2 test value ``a w`` its first response is)."""
    names = tuple(circuit.names)
    thresholds = {}
    for n in neurons:
        p, r = params[n], params[n]["ref"]
        v0 = first_response(q[r], p["dashes"], shift_in if from_input[r] else SHIFT_REC)
        thresholds[n] = int(math.floor(v0 * p["vth"] / (p["a"] * float(circuit.weights[r])))) + 1
        if not 0 < thresholds[n] <= STATE_MAX:
            raise ValueError(f"{n}: threshold {thresholds[n]} does not fit Xylo's 16 bits")
    eff = np.zeros(len(circuit.weights))
    for k, b in enumerate(circuit.post):
        p = params[names[b]]
        v0 = first_response(q[k], p["dashes"], shift_in if from_input[k] else SHIFT_REC)
        eff[k] = v0 * p["vth"] / (p["a"] * thresholds[names[b]])
    return thresholds, eff


def reset_weights(w_rec: np.ndarray, neurons, params) -> None:
    """Add the reset to ``w_rec``: the neuron's spike (step n) puts -2^15 on its current 1
    (n + 1); helper 1 (firing at n + 1) saturates it (n + 2); helper 2 restores it and hits
    current 2 (n + 3); helper 3 saturates current 2 (n + 4); helper 4 restores it (n + 5)."""
    for i, n in enumerate(neurons):
        h = [len(neurons) + N_HELPERS * i + k for k in range(N_HELPERS)]
        d1, d2 = params[n]["dashes"]
        w_rec[i, i, 0] += ERASE_WEIGHT
        w_rec[i, h[0], 0] = HELPER_WEIGHT
        for k in range(N_HELPERS - 1):
            w_rec[h[k], h[k + 1], 0] = HELPER_WEIGHT
        w_rec[h[0], i, 0] += ERASE_WEIGHT
        w_rec[h[1], i, 0] += restore_weight(d1)
        w_rec[h[1], i, 1] += ERASE_WEIGHT
        w_rec[h[2], i, 1] += ERASE_WEIGHT
        w_rec[h[3], i, 1] += restore_weight(d2)


def specification(w_in, w_rec, hidden, neurons, outputs, params, thresholds, shift_in: int, dt: float,
                  weight_bits: int) -> dict:
    """The keyword arguments of ``XyloSim.from_specification``: the weight matrices, the
    readout (each output's hidden neuron onto its readout neuron at the largest weight,
    threshold half of it: one output spike per hidden spike, the step after), the decays
    (``dash_mem`` 0; each driven neuron's two currents, each helper's ``dash_syn`` 1), the
    thresholds, the bit shifts and ``dt`` (s)."""
    nh, no = len(hidden), len(outputs)
    top = 2 ** (weight_bits - 1) - 1
    w_out = np.zeros((nh, no), np.int64)
    for j, o in enumerate(outputs):
        w_out[hidden.index(o), j] = top
    helpers = nh - len(neurons)
    return {
        "weights_in": w_in, "weights_rec": w_rec, "weights_out": w_out,
        "dash_mem": np.zeros(nh, np.int64),
        "dash_syn": np.array([params[n]["dashes"][0] for n in neurons] + [1] * helpers),
        "dash_syn_2": np.array([params[n]["dashes"][1] for n in neurons] + [1] * helpers),
        "dash_mem_out": np.full(no, 1), "dash_syn_out": np.full(no, 1),
        "threshold": np.array([thresholds[n] for n in neurons] + [HELPER_THRESHOLD] * helpers),
        "threshold_out": np.full(no, top // 2),
        "weight_shift_in": shift_in, "weight_shift_rec": SHIFT_REC, "weight_shift_out": 0,
        "dt": dt,
    }


def response_error(p: dict, start: int = 0, steps: int | None = None) -> float:
    """The largest gap, in units of the first value, between the two currents' response
    ``sum_j c_j b_j^(k+1) / sum_j c_j b_j`` and Brian2's ``a^k`` (``p`` one neuron of
    :func:`neuron_parameters`) over ``start <= k < steps`` (default ``5 tau / dt``)."""
    dt = -p["tau"] * math.log(p["a"])
    steps = steps or int(5 * p["tau"] / dt)
    b = [1.0 - 2.0 ** -d for d in p["dashes"]]
    k = np.arange(start, steps)
    h = sum(c * bj ** (k + 1) for c, bj in zip(p["c"], b)) / sum(c * bj for c, bj in zip(p["c"], b))
    return float(np.max(np.abs(h - p["a"] ** k)))


def change_list(circuit, inputs, neurons, outputs, params, thresholds, shift_in: int, q, eff) -> list[str]:
    """What the mapping changed, one sentence each: the neurons' roles, each driven
    neuron's currents, split, response error and threshold, every synapse's weight before
    and after, the reset and refractory period, the frozen plastic synapses."""
    names, dt = tuple(circuit.names), float(circuit.dt_s)
    changes = [f"input channels: {', '.join(inputs)} ({len(inputs)} of {MAX_INPUTS}; their recorded spikes); "
               f"hidden neurons: {', '.join(neurons)}, and {N_HELPERS} reset helpers each (NAME~1 .. NAME~{N_HELPERS}); readout: "
               + ", ".join(f"{o} relayed by readout {j}" for j, o in enumerate(outputs))]
    for n in neurons:
        p = params[n]
        d1, d2 = p["dashes"]
        changes.append(
            f"{n}: tau_m {p['tau'] * 1e3:g} ms -> dash_mem 0 (V = I1 + I2), currents dash_syn {d1} "
            f"({tau_of_dash(d1, dt) * 1e3:.1f} ms) and {d2} ({tau_of_dash(d2, dt) * 1e3:.1f} ms) sharing each weight "
            f"{p['c'][0]:.3f} : {p['c'][1]:.3f} (Brian2's response area); largest response gap "
            f"{response_error(p):.3f} of the first value over 5 tau_m; threshold {thresholds[n]} state units, set by "
            f"{names[circuit.pre[p['ref']]]} -> {n} (a w = {p['a'] * float(circuit.weights[p['ref']]):.5g} against "
            f"v_th {p['vth']:g}); tested in the step of the input, one step before Brian2")
    changes.append(f"weight shift in {shift_in}, recurrent {SHIFT_REC}")
    for k, (a, b) in enumerate(zip(circuit.pre, circuit.post)):
        s = shift_in if names[a] in inputs else SHIFT_REC
        changes.append(f"{names[a]} -> {names[b]}: w {float(circuit.weights[k]):.6g} -> ({q[k][0]}, {q[k][1]}) << {s} "
                       f"(first response as Brian2's a w for w = {eff[k]:.6g})")
    inexact = sorted({d for n in neurons for d in params[n]["dashes"]
                      if restore_weight(d) * 2 ** SHIFT_REC != 2 ** 15 + _dec(-2 ** 15, d)})
    changes.append(
        "reset to 0 and refractory period 2 ms -> the spike puts -2^15 on current 1 the next step and a chain of "
        f"{N_HELPERS} helpers saturates it, restores it to 0, then does the same to current 2 (steps n+1 .. n+5): "
        "both currents restart from 0" + ("" if not inexact else
        f" (a current of dash {', '.join(map(str, inexact))} is restored to within "
        f"{2 ** (SHIFT_REC - 1)} state units: its decayed saturation is no multiple of 2^{SHIFT_REC})")
        + "; inputs of the two steps after the spike are dropped, as in Brian2; current 2's share of inputs "
        "in the two steps after those is dropped too; a step with V >= 2 thresholds gives two spikes")
    if circuit.plastic:
        changes.append("no learning: " + ", ".join(f"{names[circuit.pre[p['k']]]} -> {names[circuit.post[p['k']]]}"
                                                   for p in circuit.plastic) + " frozen at the file's weight")
    return changes


def input_raster(xmap: XyloMap, spike_i, spike_t, n_steps: int, delay_steps: int = 0) -> np.ndarray:
    """The raster ``(n_steps, n_inputs)`` of recorded spikes (neuron index of
    ``xmap.names``, time in s) of the input neurons; a spike of step ``k`` in row
    ``k + delay_steps``."""
    r = np.zeros((n_steps, len(xmap.inputs)), np.int64)
    i = np.asarray(spike_i, dtype=np.int64)
    s = np.floor(np.asarray(spike_t, dtype=float) / xmap.dt_s + 1e-6).astype(np.int64) + delay_steps
    for c, name in enumerate(xmap.inputs):
        steps = s[(i == xmap.names.index(name)) & (s >= 0) & (s < n_steps)]
        np.add.at(r[:, c], steps, 1)
    return r
