"""Weights as a neuromorphic chip stores them: few-bit mantissas with a shared exponent.

Loihi keeps 8-bit synaptic weights with one power-of-two exponent per synapse group.  Here
each population pair (one NIR ``Linear``) shares an exponent; the plastic synapse is its
own group.
"""

from __future__ import annotations

import math

import numpy as np

from .spec import CircuitSpec


def populations(spec: CircuitSpec) -> dict[str, list[int]]:
    """Neuron indices of each kind, in spec order (kinds in order of first appearance)."""
    out: dict[str, list[int]] = {}
    for k, n in enumerate(spec.neurons):
        out.setdefault(n.kind, []).append(k)
    return out


def quantize(w: np.ndarray, bits: int) -> tuple[np.ndarray, int]:
    """Weights on a signed ``bits``-bit mantissa with one shared power-of-two exponent (the
    Loihi scheme): ``w_q = m 2^e``, ``|m| <= 2^(bits-1) - 1``.  Returns ``(w_q, e)``."""
    if bits < 2:
        raise ValueError(f"weight_bits must be >= 2 (got {bits})")
    w = np.asarray(w, dtype=float)
    top = float(np.max(np.abs(w))) if w.size else 0.0
    mmax = 2 ** (bits - 1) - 1
    if top == 0:
        return w.copy(), 0
    e = math.ceil(math.log2(top / mmax))
    return np.clip(np.round(w / 2.0 ** e), -mmax, mmax) * 2.0 ** e, e


def quantize_spec_weights(spec: CircuitSpec, weights: np.ndarray, bits: int) -> np.ndarray:
    """Quantise each population pair's weights (one NIR ``Linear``) with its own exponent."""
    kind_of = {n.name: n.kind for n in spec.neurons}
    out = np.asarray(weights, dtype=float).copy()
    groups: dict[tuple[str, str], list[int]] = {}
    plastic = spec.plastic_index()
    for k, s in enumerate(spec.synapses):
        key = ("plastic", "") if k == plastic else (kind_of[s.pre], kind_of[s.post])
        groups.setdefault(key, []).append(k)
    for idx in groups.values():
        out[idx], _ = quantize(out[idx], bits)
    return out
