"""Sensor values to neuron drives: pure functions.

Rate coding through the LIF's own transfer function.  A LIF neuron (``v_rest = 0``)
held at a constant drive ``I > v_th`` fires regularly at

    r(I) = 1 / (t_ref + tau_m ln((I - v_reset) / (I - v_th)))

so the drive that makes it fire at rate ``r`` is the inverse,

    I(r) = (v_th e^q - v_reset) / (e^q - 1),    q = (1/r - t_ref) / tau_m

(:func:`drive_for_rate`).  On a time grid of step ``dt`` a neuron fires at the first step
after its membrane crosses the threshold, so the period it keeps is a whole number of
steps: with the continuous drive, ``ceil(P / dt)`` for a period ``P = 1/r`` (always rounded
up, up to a step slow) and, for a period of whole steps, whichever side the last bit of
the arithmetic falls on (the crossing lands exactly on a step).  With ``dt_s`` given,
the drive aims the crossing half a step later,

    q = (1/r - t_ref + dt/2) / tau_m,

and the neuron keeps the period rounded to the nearest whole step, ``round(P / dt)``,
with half a step of margin either way, which arithmetic errors smaller than that margin
cannot move: float (Brian2) and a chip's integers with wide enough decay constants
(:mod:`snn_rat.backends.fixed_point`) then keep the same periods.  The encoder passes
the circuit's ``dt``.  An encoder (:mod:`snn_rat.interface.encoder`) turns each bound
sensor value into a target rate and then into that drive; a rate of 0 gives a drive of 0
(silent).  Vibration and colour fractions use :func:`ramp_rate`, silent up to a threshold
and then rising linearly; grid neurons use the grid-cell model (eq. 1-3, bounded).
"""

from __future__ import annotations

import numpy as np

from ..model.circuit import LifParams


def lif_rate(drive, p: LifParams) -> np.ndarray:
    """Firing rate (Hz) of a LIF neuron held at a constant ``drive`` (continuous time)."""
    i = np.asarray(drive, dtype=float) + p.v_rest
    out = np.zeros_like(i)
    on = i > p.v_threshold
    out[on] = 1.0 / (p.refractory_s + p.tau_m_s * np.log((i[on] - p.v_reset) / (i[on] - p.v_threshold)))
    return out


def drive_for_rate(rate_hz, p: LifParams, dt_s: float | None = None) -> np.ndarray:
    """The constant drive that makes a LIF neuron fire at ``rate_hz`` (0 -> drive 0); with
    ``dt_s``, the drive for a neuron stepped at ``dt_s`` (the crossing half a step late).

    Below about ``1 / (t_ref + 36 tau_m)`` (1.4 Hz at the defaults) the drive differs from
    the threshold by less than float64 resolves, and the neuron stays silent.
    """
    return drive(rate_hz, p.refractory_s, p.tau_m_s, p.v_threshold, p.v_reset, p.v_rest, dt_s)


def drive(rate_hz, refractory_s, tau_m_s, v_threshold, v_reset, v_rest, dt_s: float | None = None) -> np.ndarray:
    """:func:`drive_for_rate` with the LIF's parameters given one by one, each a number or
    an array as long as ``rate_hz`` (every neuron its own, as the encoder codes them all at
    once): the one drive rule of the package."""
    r = np.asarray(rate_hz, dtype=float)
    out = np.zeros_like(r)
    on = r > 0
    pick = [np.broadcast_to(np.asarray(v, dtype=float), r.shape)[on]
            for v in (refractory_s, tau_m_s, v_threshold, v_reset, v_rest)]
    t_ref, tau, v_th, v_re, v_0 = pick
    period = 1.0 / np.minimum(r[on], 0.999 / np.maximum(t_ref, 1e-12))
    q = (period - t_ref + (0.5 * dt_s if dt_s else 0.0)) / tau
    eq = np.exp(np.minimum(q, 700.0))
    out[on] = (v_th * eq - v_re) / (eq - 1.0) - v_0
    return out


def ramp_rate(value: float, lo: float, hi: float, rate_min_hz: float, rate_max_hz: float) -> float:
    """Target rate (Hz) for a sensor value: silent up to ``lo``, then from ``rate_min_hz``
    rising linearly to ``rate_max_hz`` at ``hi`` and holding there."""
    if not value > lo:
        return 0.0
    f = min(1.0, (value - lo) / (hi - lo))
    return rate_min_hz + f * (rate_max_hz - rate_min_hz)
