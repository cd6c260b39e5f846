"""The ``fixed_point`` backend: the circuit in a neuromorphic chip's integer arithmetic,
built from its NIR file, learning included.

The backend reads the circuit from a NIR graph (:func:`snn_rat.export.nir.roundtrip`
writes one and reads it back with ``nir.read``; ``snn-rat export nir --inputs drives``
writes the same file): every neuron a ``LIF``, every synapse group a ``Linear``, the Oja
rule of each plastic synapse from ``metadata["plasticity"]``.  It then steps integer state
at the circuit's ``dt``, in the form of Loihi's compartments and learning engine
(Davies et al. 2018, IEEE Micro 38(1); Lava's ``PyLifModelBitAcc`` and
``Loihi2FLearningRule``).  Every width is a key of :class:`FixedPointFormat`.

Membrane (``membrane_bits``, signed, saturating).  ``v`` is held in units of
``S = 2^(membrane_bits - 1 - membrane_headroom_bits)`` per unit of the circuit's ``v``
(threshold 1 -> ``S``; room for ``2^membrane_headroom_bits`` thresholds either way: above
the threshold a neuron fires whatever the excess, so an excitatory circuit needs little).
Each step, in Lava's order::

    v <- sign(v) * ((|v| * (2^D - dv)) >> D) + u + b        (not refractory)
    spike if v > theta;  then v <- v_reset

and for ``R = round(t_ref / dt)`` steps after a spike the neuron is refractory as Brian2's
``(unless refractory)`` makes it: ``v`` is held for the first ``R - 1`` of them (no decay, no
bias, no threshold), and every input that reaches it in those ``R`` steps (spikes emitted
from its own spike's step on) is dropped, as Brian2 drops the jumps onto a refractory
neuron.

with ``D = decay_bits`` (12 on Loihi), ``dv = floor(2^D (1 - exp(-dt / tau_m)))``, ``u`` the
sum of the integer weights of the spikes emitted in the step before (one step per hop, as
Brian2 delivers them), and the bias ``b = round((v_rest + I) S dv / 2^D)`` from the drive
``I`` (so the integer neuron settles where the float one does, ``v = v_rest + I``).

Weights (``weight_bits``).  Each NIR ``Linear`` is a synapse group with one shared
power-of-two exponent ``e >= 0``: a synapse stores the mantissa ``m`` with
``|m| <= 2^weight_bits - 1`` when the group is excitatory only (``w >= 0`` and, for a plastic
synapse, ``w_min >= 0``: Loihi's excitatory sign mode) and ``2^(weight_bits - 1) - 1``
otherwise, and adds ``m 2^e`` to ``u`` of its target.  Lava's order adds the input after the
decay, where Brian2 adds the jump ``w`` before the next step's decay, so the stored value is
the jump decayed once, ``m 2^e = round(w beta' S)`` with ``beta' = (2^D - dv) / 2^D`` of the
target; :meth:`FixedPointBackend.weights` reports ``w = m 2^e / (beta' S)``.  The exponent
of a fixed group is the smallest that holds its largest weight; that of a plastic synapse
the smallest that holds ``max(|w_min|, |w_max|)``, so learning never outgrows it.

Traces (``trace_bits``, unsigned, saturating at ``2^trace_bits - 1``).  A pre trace ``X``
and a post trace ``Y`` per plastic synapse, each spike adding the impulse
``i = floor((2^trace_bits - 1) / trace_max_spikes)`` (``x = X / i`` in spikes), decayed
each step by ``X <- (X (2^D - dx) + r) >> D``, ``dx = round(2^D (1 - exp(-dt / tau)))``,
with ``r = 2^(D-1)`` (``rounding = "nearest"``) or ``r`` uniform in ``[0, 2^D)`` from a
seeded stream (``"stochastic"``, as Loihi decays its traces).

Learning (the Oja rule as a sum of products, as the learning engines evaluate it).  At a
post spike, after the pre trace took this step's pre spike and before the post trace
takes its own (the spike form of :mod:`snn_rat.model.oja`)::

    dm = A X - B Y m,    A = beta' eta S / (2^e i_x),    B = eta / i_y

with ``A`` and ``B`` held as ``coefficient_bits``-bit mantissas times powers of two; the
sum is formed exactly in a wide accumulator and shifted back to the weight's LSB with the
same ``rounding``: to nearest, or stochastically (add a uniform random number below the
LSB, then truncate), so that an update of a fraction of one weight step is kept with that
probability.  Then ``m <- clip(m + dm, m_min, m_max)`` from ``w_min``, ``w_max``.

Same seed, same integers: the only randomness is the backend's own stream.

With ``preset = "loihi2"``, :func:`snn_rat.backends.make_backend` builds the ``loihi2``
backend (:class:`snn_rat.backends.loihi2.Loihi2Backend`) instead: the
circuit in the arithmetic of Lava's fixed-point process models (Loihi 2), whose widths are
fixed.

The package: :mod:`.arithmetic` (the format and the integer helpers), :mod:`.nir_circuit`
(the circuit read from its NIR graph) and :mod:`.backend` (:class:`FixedPointBackend`).
"""

from .arithmetic import (MAX_TAU_ERROR, MEMBRANE_ROUNDINGS, PRESETS, ROUNDINGS, WIDE, FixedPointFormat, coefficient,
                         decay_steps, shift_round)
from .backend import FixedPointBackend
from .nir_circuit import NirCircuit, parse_nir, read_graph

__all__ = ["FixedPointBackend", "FixedPointFormat", "WIDE", "NirCircuit", "parse_nir", "read_graph", "decay_steps",
           "coefficient", "shift_round", "ROUNDINGS", "PRESETS", "MEMBRANE_ROUNDINGS", "MAX_TAU_ERROR"]
