"""The frozen circuit of a NIR file mapped onto SynSense Xylo's integer specification.

:func:`map_circuit` turns a circuit read from the project's NIR export
(:func:`snn_rat.backends.fixed_point.parse_nir`, every neuron a ``LIF``) into the arrays of
``XyloSim.from_specification`` (Rockpool 3.1, ``rockpool.devices.xylo.syns61201``, the
Xylo Audio 2 SNN core: 16 input channels, 1000 hidden neurons, 8 readout neurons, two
synaptic currents per hidden neuron, 8-bit weights, 16-bit states).  The simulator runs in
its side environment (:mod:`snn_rat.backends.xylo_env`); this module is numpy only.

Xylo's neuron, each time step (``xylosim`` 0.1.3, ``src/v2/cpp``): the spikes of the step
add their weight ``W << shift`` to a synaptic current ``I``; ``I -= I >> dash_syn``;
``V += I - (V >> dash_mem)`` (each decay at least 1 in magnitude); while ``V >= threshold``
a spike and ``V -= threshold``.  The project's LIF (Brian2): ``v`` jumps by ``w`` one step
after a presynaptic spike, leaks with ``tau_m``, spikes when ``v > v_threshold``, resets to
``v_reset`` and is refractory for ``refractory_s``.  What the mapping changes
(:attr:`XyloMap.changes` lists them for the circuit at hand):

1. the circuit's input neurons (no synapse drives them) become Xylo's input channels,
   carrying their recorded spikes (at most 16: ``spatial_memory``'s 27 are refused); every
   other neuron is a hidden neuron; a motor neuron (``motion``) is a hidden neuron with a
   readout neuron that relays its spikes (one step later, as Xylo's readout does);
2. ``tau_m`` becomes a power of two: the ``dash_mem`` whose decay ``1 - 2^-dash_mem`` per
   step is nearest in log to ``exp(-dt / tau_m)`` (20 ms -> 16 ms, 100 ms -> 128 ms);
3. the jump becomes a synaptic current of ``dash_syn = 1`` (halved each step; 0 would
   empty it before it reaches the membrane), and each weight is divided by that current's
   peak membrane response, so one spike's peak lift of ``V`` is the jump ``w``; Brian2's
   one-step hop is taken up by the current's rise (a spike is fed in the step it was
   emitted);
4. weights and thresholds become integers: one scale ``S`` (threshold = ``S``) and one
   bit shift per weight matrix, ``W = round(w S / (gain 2^shift))`` in ``[-128, 127]``,
   with ``S`` chosen to make the largest relative rounding error of the weights smallest;
5. the reset to ``v_reset = 0`` becomes Xylo's subtraction of the threshold (the overshoot
   is kept), the refractory period is dropped (Xylo has none), ``v > v_th`` becomes
   ``V >= threshold``; ``v_leak`` and ``v_reset`` other than 0 are refused;
6. no learning: the plastic synapses keep the weights of the NIR file (the frozen circuit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

MAX_INPUTS, MAX_HIDDEN, MAX_OUTPUTS = 16, 1000, 8
DASH_SYN = 1


@dataclass(frozen=True)
class XyloMap:
    """A circuit on Xylo: ``inputs`` (input channel -> neuron name), ``hidden`` (hidden
    neuron -> name), ``outputs`` (readout neuron -> the hidden neuron it relays), ``spec``
    (the keyword arguments of ``XyloSim.from_specification``), ``scale`` (state units per
    unit of the project's ``v``), the weights as Xylo holds them back in the project's units
    (``weights_effective``, synapse order) and ``changes`` (what the mapping changed)."""

    names: tuple[str, ...]
    dt_s: float
    inputs: tuple[str, ...]
    hidden: tuple[str, ...]
    outputs: tuple[str, ...]
    spec: dict
    scale: int
    weights_effective: np.ndarray
    changes: tuple[str, ...] = field(default=())


def dash_for_tau(tau_s: float, dt_s: float, max_dash: int = 15) -> int:
    """The ``dash`` whose per-step decay ``1 - 2^-dash`` is nearest in log to ``exp(-dt/tau)``."""
    def tau_of(d):
        return -dt_s / math.log(1.0 - 2.0 ** -d)
    return min(range(1, max_dash + 1), key=lambda d: abs(math.log(tau_of(d) / tau_s)))


def tau_of_dash(dash: int, dt_s: float) -> float:
    """The time constant (s) of a per-step decay ``1 - 2^-dash``."""
    return -dt_s / math.log(1.0 - 2.0 ** -dash)


def psp_gain(dash_mem: int, dash_syn: int = DASH_SYN, steps: int = 4096) -> float:
    """The peak of ``V`` after one input of 1 into a current of ``dash_syn`` (real
    arithmetic): the factor by which Xylo's response to a weight falls short of a jump."""
    a, b = 1.0 - 2.0 ** -dash_mem, 1.0 - 2.0 ** -dash_syn
    i, v, peak = 1.0, 0.0, 0.0
    for _ in range(steps):
        i *= b
        v = v * a + i
        peak = max(peak, v)
        if i < 1e-9:
            break
    return peak


def _shift_for(values: np.ndarray, scale: int, bits: int) -> int:
    top = 2 ** (bits - 1) - 1
    m = float(np.max(np.abs(values))) if values.size else 0.0
    s = 0
    while m * scale / 2 ** s > top + 0.5:
        s += 1
    return s


def _quantise(values: np.ndarray, scale: int, shift: int) -> np.ndarray:
    return np.rint(values * scale / 2 ** shift).astype(np.int64)


def map_circuit(circuit, outputs=("motion",), weight_bits: int = 8, scale_range=(512, 8192)) -> XyloMap:
    """``circuit`` (a :class:`~snn_rat.backends.fixed_point.nir_circuit.NirCircuit`) as a
    Xylo specification; ``outputs`` the neurons read out (each gets a readout neuron).

    The steps, each a function of this module: :func:`assign_neurons` (input channels,
    hidden and readout neurons, Xylo's limits), :func:`membrane_decays` (``dash_mem`` and
    the current's peak response per hidden neuron), :func:`threshold_units` (each weight
    in threshold units over that response), :func:`choose_scale` (threshold and bit
    shifts), :func:`weight_matrices` (the 8-bit matrices), :func:`specification` (the
    keyword arguments of ``XyloSim.from_specification``) and :func:`change_list`."""
    names, dt = tuple(circuit.names), float(circuit.dt_s)
    inputs, hidden, outputs = assign_neurons(circuit, outputs)
    dash_mem, gain, vth = membrane_decays(circuit, hidden)
    x, from_input = threshold_units(circuit, inputs, gain, vth)
    err, scale, (shift_in, shift_rec) = choose_scale(x, from_input, weight_bits, scale_range)
    w_in, w_rec, q, eff = weight_matrices(circuit, inputs, hidden, x, from_input, scale, (shift_in, shift_rec),
                                          gain, vth, weight_bits)
    spec = specification(w_in, w_rec, hidden, outputs, dash_mem, scale, (shift_in, shift_rec), dt, weight_bits)
    changes = change_list(circuit, inputs, hidden, outputs, dash_mem, gain, err, scale, (shift_in, shift_rec),
                          from_input, q, eff)
    return XyloMap(names=names, dt_s=dt, inputs=inputs, hidden=hidden, outputs=outputs, spec=spec, scale=scale,
                   weights_effective=eff, changes=tuple(changes))


def assign_neurons(circuit, outputs) -> tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...]]:
    """``(inputs, hidden, outputs)``: the neurons no synapse drives (Xylo's input
    channels), the driven ones (hidden neurons), and the read-out ones; refuses a circuit
    beyond Xylo's 16 inputs, 1000 hidden or 8 readout neurons, an output that is no hidden
    neuron, and a hidden neuron whose ``v_leak`` or ``v_reset`` is not 0."""
    names = tuple(circuit.names)
    driven = set(int(j) for j in circuit.post)
    inputs = tuple(n for k, n in enumerate(names) if k not in driven)
    hidden = tuple(n for k, n in enumerate(names) if k in driven)
    if len(inputs) > MAX_INPUTS:
        raise ValueError(f"the circuit has {len(inputs)} input neurons ({', '.join(inputs)}); Xylo has "
                         f"{MAX_INPUTS} input channels")
    if len(hidden) > MAX_HIDDEN:
        raise ValueError(f"the circuit has {len(hidden)} driven neurons; Xylo has {MAX_HIDDEN} hidden neurons")
    outputs = tuple(outputs)
    if len(outputs) > MAX_OUTPUTS or any(o not in hidden for o in outputs):
        raise ValueError(f"outputs {outputs}: each must be a driven neuron of the circuit ({', '.join(hidden)}), "
                         f"at most {MAX_OUTPUTS}")
    for key in ("v_leak", "v_reset"):
        bad = [names[j] for j in range(len(names)) if names[j] in hidden and abs(getattr(circuit, key)[j]) > 1e-12]
        if bad:
            raise ValueError(f"{key} of {bad} is not 0; Xylo's neurons rest and reset at 0")
    return inputs, hidden, outputs


def membrane_decays(circuit, hidden) -> tuple[dict[str, int], dict[str, float], dict[str, float]]:
    """Per hidden neuron: ``dash_mem`` (its ``tau_m`` as a power of two,
    :func:`dash_for_tau`), the peak membrane response to a unit input through a current of
    :data:`DASH_SYN` (:func:`psp_gain`, dimensionless) and its ``v_threshold`` (the
    project's units of ``v``)."""
    idx = {n: k for k, n in enumerate(circuit.names)}
    dt = float(circuit.dt_s)
    dash_mem = {n: dash_for_tau(float(circuit.tau_s[idx[n]]), dt) for n in hidden}
    gain = {n: psp_gain(dash_mem[n]) for n in hidden}
    vth = {n: float(circuit.v_threshold[idx[n]]) for n in hidden}
    return dash_mem, gain, vth


def threshold_units(circuit, inputs, gain, vth) -> tuple[np.ndarray, np.ndarray]:
    """Each synapse's weight in threshold units of its post neuron, divided by that
    neuron's current gain (synapse order), and whether it comes from an input channel
    (``weights_in``) rather than a hidden neuron (``weights_rec``)."""
    names = tuple(circuit.names)
    x = np.array([float(w) / vth[names[b]] / gain[names[b]] for w, b in zip(circuit.weights, circuit.post)])
    from_input = np.array([names[a] in inputs for a in circuit.pre], dtype=bool)
    return x, from_input


def choose_scale(x: np.ndarray, from_input: np.ndarray, weight_bits: int,
                 scale_range=(512, 8192)) -> tuple[float, int, list[int]]:
    """``(err, scale, [shift_in, shift_rec])``: the threshold ``scale`` (state units per
    threshold) in ``scale_range`` whose weights, quantised to ``weight_bits`` with the
    smallest bit shift of each matrix that fits them, have the smallest largest relative
    rounding error ``err`` (the first such scale)."""
    best = None
    for scale in range(scale_range[0], scale_range[1] + 1):
        shifts = [_shift_for(x[m], scale, weight_bits) for m in (from_input, ~from_input)]
        err = 0.0
        for m, s in zip((from_input, ~from_input), shifts):
            nz = m & (x != 0)
            if nz.any():
                q = _quantise(x[nz], scale, s) * 2 ** s / scale
                err = max(err, float(np.max(np.abs(q - x[nz]) / np.abs(x[nz]))))
        if best is None or err < best[0] - 1e-12:
            best = (err, scale, shifts)
    return best


def weight_matrices(circuit, inputs, hidden, x, from_input, scale: int, shifts, gain, vth,
                    weight_bits: int) -> tuple[np.ndarray, np.ndarray, list[int], np.ndarray]:
    """``(w_in, w_rec, q, eff)``: the integer matrices ``(inputs, hidden, 2)`` and
    ``(hidden, hidden, 2)`` (every synapse on Xylo's first synaptic current), each
    synapse's integer weight ``q`` and the weight Xylo holds back in the project's units
    (synapse order); refuses a matrix entry beyond ``weight_bits``."""
    names = tuple(circuit.names)
    shift_in, shift_rec = shifts
    w_in = np.zeros((len(inputs), len(hidden), 2), np.int64)
    w_rec = np.zeros((len(hidden), len(hidden), 2), np.int64)
    eff = np.zeros(len(circuit.weights))
    qs = []
    for k, (a, b) in enumerate(zip(circuit.pre, circuit.post)):
        pre, post = names[a], names[b]
        s = shift_in if from_input[k] else shift_rec
        q = int(_quantise(np.array([x[k]]), scale, s)[0])
        if from_input[k]:
            w_in[inputs.index(pre), hidden.index(post), 0] += q
        else:
            w_rec[hidden.index(pre), hidden.index(post), 0] += q
        eff[k] = q * 2 ** s / scale * gain[post] * vth[post]
        qs.append(q)
    top = 2 ** (weight_bits - 1) - 1
    if max(np.abs(w_in).max(initial=0), np.abs(w_rec).max(initial=0)) > top + 1:
        raise ValueError("a weight does not fit Xylo's 8 bits (two synapses onto one pair?)")
    return w_in, w_rec, qs, eff


def specification(w_in, w_rec, hidden, outputs, dash_mem, scale: int, shifts, dt: float, weight_bits: int) -> dict:
    """The keyword arguments of ``XyloSim.from_specification``: the weight matrices, the
    readout (each output's hidden neuron onto its readout neuron at the largest weight,
    threshold half of it: one output spike per hidden spike, the step after), the decays,
    the thresholds (``scale`` state units), the bit shifts and ``dt`` (s)."""
    shift_in, shift_rec = shifts
    nh, no = len(hidden), len(outputs)
    top = 2 ** (weight_bits - 1) - 1
    w_out = np.zeros((nh, no), np.int64)
    for j, o in enumerate(outputs):
        w_out[hidden.index(o), j] = top
    return {
        "weights_in": w_in, "weights_rec": w_rec, "weights_out": w_out,
        "dash_mem": np.array([dash_mem[n] for n in hidden]), "dash_syn": np.full(nh, DASH_SYN),
        "dash_syn_2": np.full(nh, DASH_SYN), "dash_mem_out": np.full(no, 1), "dash_syn_out": np.full(no, 1),
        "threshold": np.array([int(round(scale * 1.0)) for _ in hidden]),
        "threshold_out": np.full(no, top // 2),
        "weight_shift_in": shift_in, "weight_shift_rec": shift_rec, "weight_shift_out": 0,
        "dt": dt,
    }


def change_list(circuit, inputs, hidden, outputs, dash_mem, gain, err: float, scale: int, shifts,
                from_input, q, eff) -> list[str]:
    """What the mapping changed, one sentence each: the neurons' roles, each hidden
    neuron's decays, the threshold and shifts with the largest rounding error, every
    synapse's weight before and after, the reset and refractory period, the frozen
    plastic synapses."""
    names, dt = tuple(circuit.names), float(circuit.dt_s)
    idx = {n: k for k, n in enumerate(names)}
    shift_in, shift_rec = shifts
    changes = [f"input channels: {', '.join(inputs)} ({len(inputs)} of {MAX_INPUTS}; their recorded spikes); "
               f"hidden neurons: {', '.join(hidden)}; readout: "
               + ", ".join(f"{o} relayed by readout {j}" for j, o in enumerate(outputs))]
    for n in hidden:
        tau = float(circuit.tau_s[idx[n]])
        changes.append(f"{n}: tau_m {tau * 1e3:g} ms -> dash_mem {dash_mem[n]} ({tau_of_dash(dash_mem[n], dt) * 1e3:.1f} ms); "
                       f"jump -> current of dash_syn {DASH_SYN} ({tau_of_dash(DASH_SYN, dt) * 1e3:.2f} ms), "
                       f"weights / {gain[n]:.4f} (its peak response)")
    changes.append(f"threshold {scale} state units (v_threshold 1 -> {scale}); weight shift in {shift_in}, "
                   f"recurrent {shift_rec}; largest relative weight rounding error {err:.2%}")
    for k, (a, b) in enumerate(zip(circuit.pre, circuit.post)):
        s = shift_in if from_input[k] else shift_rec
        changes.append(f"{names[a]} -> {names[b]}: w {float(circuit.weights[k]):.6g} -> {q[k]} << {s} "
                       f"(as Xylo holds it: {eff[k]:.6g})")
    refr = sorted({float(circuit.refractory_s[idx[n]]) for n in hidden})
    changes.append("reset to 0 -> subtraction of the threshold (the overshoot kept); refractory period "
                   f"{', '.join(f'{r * 1e3:g} ms' for r in refr)} -> none; v > v_th -> V >= threshold")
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
