"""The format of the ``fixed_point`` backend and its integer arithmetic: the widths and
rounding (:class:`FixedPointFormat`, the experiment's ``[fixed_point]`` table), the wide
format :data:`WIDE`, and the helpers that turn a time constant into an integer decay
(:func:`decay_steps`), a coefficient into a mantissa and a shift (:func:`coefficient`),
and shift an accumulator back with the format's rounding (:func:`shift_round`).  What
each width means: :mod:`snn_rat.backends.fixed_point`."""

from __future__ import annotations

import math
from dataclasses import dataclass

ROUNDINGS = ("nearest", "stochastic")
PRESETS = ("custom", "loihi2")
MEMBRANE_ROUNDINGS = ("truncate", "nearest")
MAX_TAU_ERROR = 0.1  # a decay whose quantised time constant is further off than this is refused


@dataclass(frozen=True)
class FixedPointFormat:
    """Bit widths and rounding of the integer circuit (the experiment's ``[fixed_point]``
    table).  ``trace_max_spikes``: the trace value (in spikes, ``x`` of the spike form)
    that the trace's range is sized for."""

    weight_bits: int = 4     # the smallest format of the porting table (docs/results/porting.md) that still learns
    trace_bits: int = 7
    membrane_bits: int = 24
    decay_bits: int = 12
    coefficient_bits: int = 8
    rounding: str = "stochastic"
    trace_max_spikes: float = 64.0
    membrane_headroom_bits: int = 2
    membrane_rounding: str = "truncate"
    #: "custom": the widths above; "loihi2": Lava's fixed-point process models, whose
    #: widths are fixed (snn_rat.backends.loihi2; leave the other keys at their defaults)
    preset: str = "custom"

    def validate(self, check) -> None:
        check.that(self.preset in PRESETS, "preset", f"must be one of {PRESETS} (got {self.preset!r})")
        if self.preset == "loihi2":
            for key in ("weight_bits", "trace_bits", "membrane_bits", "decay_bits", "coefficient_bits", "rounding",
                        "trace_max_spikes", "membrane_headroom_bits", "membrane_rounding"):
                default = getattr(FixedPointFormat, key)
                check.that(getattr(self, key) == default, key,
                           f"is not used with preset 'loihi2', whose widths are Lava's (8-bit weights, 7-bit "
                           f"traces, 24-bit membrane, 12-bit decays, stochastic rounding): remove the key "
                           f"(got {getattr(self, key)!r})")
        for key, lo, hi in (("weight_bits", 2, 16), ("trace_bits", 2, 16), ("membrane_bits", 12, 32),
                            ("decay_bits", 4, 24), ("coefficient_bits", 2, 16)):
            value = getattr(self, key)
            check.that(isinstance(value, int) and not isinstance(value, bool) and lo <= value <= hi, key,
                       f"must be a whole number from {lo} to {hi} (got {value!r})")
        check.that(self.rounding in ROUNDINGS, "rounding", f"must be one of {ROUNDINGS} (got {self.rounding!r})")
        check.that(self.membrane_rounding in MEMBRANE_ROUNDINGS, "membrane_rounding",
                   f"must be one of {MEMBRANE_ROUNDINGS} (got {self.membrane_rounding!r})")
        check.positive(self, "trace_max_spikes")
        if isinstance(self.trace_bits, int) and 2 <= self.trace_bits <= 16:
            check.that(self.trace_max_spikes <= (1 << self.trace_bits) - 1, "trace_max_spikes",
                       f"must be at most 2^trace_bits - 1 = {(1 << self.trace_bits) - 1} (one unit per spike; "
                       f"got {self.trace_max_spikes})")
        check.that(isinstance(self.membrane_headroom_bits, int) and
                   1 <= self.membrane_headroom_bits <= self.membrane_bits - 8, "membrane_headroom_bits",
                   f"must be a whole number from 1 to membrane_bits - 8 (got {self.membrane_headroom_bits!r})")

    def label(self) -> str:
        if self.preset == "loihi2":
            return "loihi2 (Lava's fixed-point models: w8/x7/v24, stochastic)"
        return (f"w{self.weight_bits}/x{self.trace_bits}/v{self.membrane_bits} {self.rounding}")


#: the format that follows Brian2's float arithmetic closely (the reference for the
#: others): 16-bit weights and traces, a 24-bit membrane, 20-bit decays and coefficients
WIDE = FixedPointFormat(weight_bits=16, trace_bits=16, membrane_bits=24, decay_bits=20, coefficient_bits=16)


def decay_steps(tau_s: float, dt_s: float, bits: int, what: str, floor: bool = False) -> int:
    """``dv = round(2^bits (1 - exp(-dt / tau)))`` (``floor``: rounded down, so that the
    integer decay is never faster than the float one); refuses a time constant the decay
    cannot represent within :data:`MAX_TAU_ERROR`."""
    one = 1 << bits
    exact = one * (1.0 - math.exp(-dt_s / tau_s))
    d = int(math.floor(exact) if floor else round(exact))
    d = min(max(d, 0), one)
    tau_q = math.inf if d == 0 else (math.inf if d == one else -dt_s / math.log(1.0 - d / one))
    if not abs(tau_q - tau_s) <= MAX_TAU_ERROR * tau_s and d < one:
        raise ValueError(f"{what}: tau = {tau_s:g} s is {tau_s / dt_s:g} steps of dt = {dt_s:g} s; a "
                         f"{bits}-bit decay makes it {tau_q:g} s; raise fixed_point.decay_bits")
    return d


def coefficient(value: float, bits: int) -> tuple[int, int]:
    """``value`` as ``mantissa * 2^shift`` with a ``bits``-bit mantissa (``value > 0``)."""
    if value <= 0:
        return 0, 0
    shift = math.floor(math.log2(value)) - (bits - 1)
    mant = int(round(value / 2.0 ** shift))
    if mant >= 1 << bits:
        mant >>= 1
        shift += 1
    return mant, shift


def shift_round(num: int, k: int, rounding: str, rng) -> int:
    """``num / 2^k`` to an integer: to nearest (half up), or stochastically."""
    if k <= 0:
        return num << -k
    r = (1 << (k - 1)) if rounding == "nearest" else int(rng.integers(0, 1 << k))
    return (num + r) >> k
