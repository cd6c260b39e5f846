"""Sensors to neuron drives, and motion spikes to wheel commands: pure functions.

Rate coding through the LIF's own transfer function.  A LIF neuron (``v_rest = 0``)
held at a constant drive ``I > v_th`` fires regularly at

    r(I) = 1 / (t_ref + tau_m ln((I - v_reset) / (I - v_th)))

so the drive that makes it fire at rate ``r`` is the inverse,

    I(r) = (v_th e^q - v_reset) / (e^q - 1),    q = (1/r - t_ref) / tau_m

(:func:`drive_for_rate`).  Each encoder below turns a sensor reading into a target rate
and then into that drive; a rate of 0 gives a drive of 0 (silent).

- grid neurons: the grid-cell model (eq. 1-3, bounded) at the *odometry* pose;
- vibration: silent up to the paper's threshold (5 m/s^2), then from
  ``vibration_rate_min_hz`` rising linearly to ``vibration_rate_max_hz`` at saturation;
- colour: silent below ``color_fraction_min`` of the frame, then rising linearly to
  ``color_rate_max_hz`` at ``color_fraction_max``;
- place neurons have no sensor drive: the grid neurons drive them through synapses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .circuit.spec import CircuitSpec, CodingSpec, LifParams
from .spatial import GridCell, grid_rate


def lif_rate(drive, p: LifParams) -> np.ndarray:
    """Firing rate (Hz) of a LIF neuron held at a constant ``drive`` (continuous time)."""
    i = np.asarray(drive, dtype=float) + p.v_rest
    out = np.zeros_like(i)
    on = i > p.v_threshold
    out[on] = 1.0 / (p.refractory_s + p.tau_m_s * np.log((i[on] - p.v_reset) / (i[on] - p.v_threshold)))
    return out


def drive_for_rate(rate_hz, p: LifParams) -> np.ndarray:
    """The constant drive that makes a LIF neuron fire at ``rate_hz`` (0 -> drive 0).

    Below about ``1 / (t_ref + 36 tau_m)`` (1.4 Hz at the defaults) the drive differs from
    the threshold by less than float64 resolves, and the neuron stays silent.
    """
    r = np.asarray(rate_hz, dtype=float)
    out = np.zeros_like(r)
    on = r > 0
    period = 1.0 / np.minimum(r[on], 0.999 / max(p.refractory_s, 1e-12))
    q = (period - p.refractory_s) / p.tau_m_s
    eq = np.exp(np.minimum(q, 700.0))
    out[on] = (p.v_threshold * eq - p.v_reset) / (eq - 1.0) - p.v_rest
    return out


def vibration_rate(peak_m_s2: float, c: CodingSpec) -> float:
    """Target rate (Hz) of the vibration neuron for a tick's peak vibration (m/s^2)."""
    if not peak_m_s2 > c.vibration_threshold_m_s2:
        return 0.0
    f = min(1.0, (peak_m_s2 - c.vibration_threshold_m_s2)
            / (c.vibration_saturation_m_s2 - c.vibration_threshold_m_s2))
    return c.vibration_rate_min_hz + f * (c.vibration_rate_max_hz - c.vibration_rate_min_hz)


def color_rate(fraction: float, c: CodingSpec) -> float:
    """Target rate (Hz) of the colour neuron for the fraction of the frame in the colour."""
    if not fraction > c.color_fraction_min:
        return 0.0
    f = min(1.0, (fraction - c.color_fraction_min) / (c.color_fraction_max - c.color_fraction_min))
    return c.color_rate_min_hz + f * (c.color_rate_max_hz - c.color_rate_min_hz)


@dataclass(frozen=True)
class Encoder:
    """Everything the encoders need from a circuit spec, precomputed once."""

    n: int
    grid_idx: np.ndarray
    grid_cells: tuple[GridCell, ...]
    vibration_idx: int
    color_idx: int
    lif: tuple[LifParams, ...]
    coding: CodingSpec

    @classmethod
    def from_spec(cls, spec: CircuitSpec) -> "Encoder":
        c = spec.coding
        grids = spec.of_kind("grid")
        cells = tuple(GridCell(g.grid[0], math.radians(g.grid[1]), (g.grid[2], g.grid[3]),
                               kappa=c.grid_kappa, zeta=c.grid_zeta, r_max=c.grid_rate_max_hz)
                      for g in grids)
        return cls(n=len(spec.neurons), grid_idx=np.array([spec.index(g.name) for g in grids], dtype=int),
                   grid_cells=cells, vibration_idx=spec.index("vibration"), color_idx=spec.index("color"),
                   lif=tuple(nrn.lif(spec.lif) for nrn in spec.neurons), coding=c)

    def rates(self, odom_xy, vibration_peak: float, color_fraction: float,
              vibration_on: bool = True) -> np.ndarray:
        """Target rate (Hz) of every neuron, spec order; place/motion neurons get 0."""
        r = np.zeros(self.n)
        xy = np.asarray(odom_xy, dtype=float)
        for k, cell in zip(self.grid_idx, self.grid_cells):
            r[k] = float(grid_rate(xy, cell))
        if vibration_on:
            r[self.vibration_idx] = vibration_rate(vibration_peak, self.coding)
        r[self.color_idx] = color_rate(color_fraction, self.coding)
        return r

    def drives(self, rates: np.ndarray) -> np.ndarray:
        """Drive ``I`` of every neuron for the target rates."""
        out = np.zeros(self.n)
        for k in np.flatnonzero(rates > 0):
            out[k] = float(drive_for_rate(rates[k], self.lif[k]))
        return out
