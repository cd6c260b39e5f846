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
    Xylo specification; ``outputs`` the neurons read out (each gets a readout neuron)."""
    names, dt = tuple(circuit.names), float(circuit.dt_s)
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
    idx = {n: k for k, n in enumerate(names)}
    dash_mem = {n: dash_for_tau(float(circuit.tau_s[idx[n]]), dt) for n in hidden}
    gain = {n: psp_gain(dash_mem[n]) for n in hidden}
    # each synapse in threshold units of its post neuron, divided by the current's gain
    vth = {n: float(circuit.v_threshold[idx[n]]) for n in hidden}
    x = np.array([float(w) / vth[names[b]] / gain[names[b]] for w, b in zip(circuit.weights, circuit.post)])
    from_input = np.array([names[a] in inputs for a in circuit.pre], dtype=bool)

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
    err, scale, (shift_in, shift_rec) = best

    nh, ni, no = len(hidden), len(inputs), len(outputs)
    w_in = np.zeros((ni, nh, 2), np.int64)
    w_rec = np.zeros((nh, nh, 2), np.int64)
    eff = np.zeros(len(circuit.weights))
    for k, (a, b) in enumerate(zip(circuit.pre, circuit.post)):
        pre, post = names[a], names[b]
        s = shift_in if from_input[k] else shift_rec
        q = int(_quantise(np.array([x[k]]), scale, s)[0])
        if from_input[k]:
            w_in[inputs.index(pre), hidden.index(post), 0] += q
        else:
            w_rec[hidden.index(pre), hidden.index(post), 0] += q
        eff[k] = q * 2 ** s / scale * gain[post] * vth[post]
    top = 2 ** (weight_bits - 1) - 1
    if max(np.abs(w_in).max(initial=0), np.abs(w_rec).max(initial=0)) > top + 1:
        raise ValueError("a weight does not fit Xylo's 8 bits (two synapses onto one pair?)")
    # the readout: each relays its hidden neuron (weight 127 onto a threshold of 63: one
    # output spike per hidden spike, the step after)
    w_out = np.zeros((nh, no), np.int64)
    for j, o in enumerate(outputs):
        w_out[hidden.index(o), j] = top
    spec = {
        "weights_in": w_in, "weights_rec": w_rec, "weights_out": w_out,
        "dash_mem": np.array([dash_mem[n] for n in hidden]), "dash_syn": np.full(nh, DASH_SYN),
        "dash_syn_2": np.full(nh, DASH_SYN), "dash_mem_out": np.full(no, 1), "dash_syn_out": np.full(no, 1),
        "threshold": np.array([int(round(scale * 1.0)) for _ in hidden]),
        "threshold_out": np.full(no, top // 2),
        "weight_shift_in": shift_in, "weight_shift_rec": shift_rec, "weight_shift_out": 0,
        "dt": dt,
    }
    changes = [f"input channels: {', '.join(inputs)} ({ni} of {MAX_INPUTS}; their recorded spikes); hidden neurons: "
               f"{', '.join(hidden)}; readout: " + ", ".join(f"{o} relayed by readout {j}" for j, o in enumerate(outputs))]
    for n in hidden:
        tau = float(circuit.tau_s[idx[n]])
        changes.append(f"{n}: tau_m {tau * 1e3:g} ms -> dash_mem {dash_mem[n]} ({tau_of_dash(dash_mem[n], dt) * 1e3:.1f} ms); "
                       f"jump -> current of dash_syn {DASH_SYN} ({tau_of_dash(DASH_SYN, dt) * 1e3:.2f} ms), "
                       f"weights / {gain[n]:.4f} (its peak response)")
    changes.append(f"threshold {scale} state units (v_threshold 1 -> {scale}); weight shift in {shift_in}, "
                   f"recurrent {shift_rec}; largest relative weight rounding error {err:.2%}")
    for k, (a, b) in enumerate(zip(circuit.pre, circuit.post)):
        s = shift_in if from_input[k] else shift_rec
        q = int(_quantise(np.array([x[k]]), scale, s)[0])
        changes.append(f"{names[a]} -> {names[b]}: w {float(circuit.weights[k]):.6g} -> {q} << {s} "
                       f"(as Xylo holds it: {eff[k]:.6g})")
    refr = sorted({float(circuit.refractory_s[idx[n]]) for n in hidden})
    changes.append("reset to 0 -> subtraction of the threshold (the overshoot kept); refractory period "
                   f"{', '.join(f'{r * 1e3:g} ms' for r in refr)} -> none; v > v_th -> V >= threshold")
    if circuit.plastic:
        changes.append("no learning: " + ", ".join(f"{names[circuit.pre[p['k']]]} -> {names[circuit.post[p['k']]]}"
                                                   for p in circuit.plastic) + " frozen at the file's weight")
    return XyloMap(names=names, dt_s=dt, inputs=inputs, hidden=hidden, outputs=outputs, spec=spec, scale=scale,
                   weights_effective=eff, changes=tuple(changes))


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
