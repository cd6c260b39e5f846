"""Weights as a neuromorphic chip stores them: few-bit mantissas with a shared exponent.

Loihi keeps 8-bit synaptic weights with one power-of-two exponent per synapse group.  Here
each population pair (one NIR ``Linear``) shares an exponent; each plastic synapse is its
own group.
"""

from __future__ import annotations

import math

import numpy as np

from .circuit import CircuitSpec

MIN_BITS, MAX_BITS = 2, 16   # a sign and one magnitude bit, up to a 16-bit word


def quantize(w: np.ndarray, bits: int) -> tuple[np.ndarray, int]:
    """Weights on a signed ``bits``-bit mantissa with one shared power-of-two exponent (the
    Loihi scheme): ``w_q = m 2^e``, ``|m| <= 2^(bits-1) - 1``.  Returns ``(w_q, e)``."""
    if isinstance(bits, bool) or not isinstance(bits, (int, np.integer)) or not MIN_BITS <= bits <= MAX_BITS:
        raise ValueError(f"weight_bits must be a whole number from {MIN_BITS} to {MAX_BITS} (got {bits!r})")
    w = np.asarray(w, dtype=float)
    top = float(np.max(np.abs(w))) if w.size else 0.0
    mmax = 2 ** (bits - 1) - 1
    if top == 0:
        return w.copy(), 0
    e = math.ceil(math.log2(top / mmax))
    return np.clip(np.round(w / 2.0 ** e), -mmax, mmax) * 2.0 ** e, e


def quantize_spec_weights(spec: CircuitSpec, weights: np.ndarray, bits: int) -> np.ndarray:
    """Quantise each population pair's weights (one NIR ``Linear``) with its own exponent;
    each plastic synapse is a group of its own."""
    group_of = {n.name: n.group for n in spec.neurons}
    out = np.asarray(weights, dtype=float).copy()
    groups: dict[tuple[str, str], list[int]] = {}
    plastic = set(spec.plastic_indices())
    for k, s in enumerate(spec.synapses):
        key = (f"plastic:{k}", "") if k in plastic else (group_of[s.pre], group_of[s.post])
        groups.setdefault(key, []).append(k)
    for idx in groups.values():
        out[idx], _ = quantize(out[idx], bits)
    return out
