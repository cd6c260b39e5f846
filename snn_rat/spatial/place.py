"""Place cells (eq. 7) from grid cells, and the landmark response (eq. 8).

Eq. 7: ``Pc = Theta(sum_i Gc_i)``, a step function of the summed grid-cell input.  The
step needs a threshold to select anything; here ``Theta(x) = 1`` when ``x >= threshold``,
the threshold given as a fraction of the largest possible sum (``sum_i r_max,i``).  A
place cell centred on ``c`` takes grid cells whose lattices share a firing centre at
``c`` (different spacings and orientations): only there do all of them peak together.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.angles import wrap_angle
from .grid import GridCell, grid_rate, phase_for_centre


@dataclass(frozen=True)
class PlaceCell:
    """A thresholded sum of grid cells (eq. 7).  ``threshold`` is a fraction of the
    maximal summed input; ``r_max`` (Hz) the rate inside the field."""

    grid_cells: tuple[GridCell, ...]
    threshold: float = 0.7
    r_max: float = 1.0

    def __post_init__(self):
        if not self.grid_cells:
            raise ValueError("a place cell needs at least one grid cell")
        if not 0 < self.threshold <= 1:
            raise ValueError(f"place cell threshold must be in (0, 1] (got {self.threshold!r})")

    def drive(self, p) -> np.ndarray:
        """Summed grid input normalised to [0, 1] (1 where every grid cell peaks)."""
        total = sum(grid_rate(p, g) for g in self.grid_cells)
        return total / sum(g.r_max for g in self.grid_cells)

    def rate(self, p) -> np.ndarray:
        """``r_max * Theta(drive - threshold)``."""
        return self.r_max * (self.drive(p) >= self.threshold).astype(float)


def place_cell_at(centre, s_values, theta_values, threshold: float = 0.7, kappa: float = 5.0,
                  zeta: float = 0.3, r_max: float = 1.0) -> PlaceCell:
    """A place cell centred on ``centre`` (m) from grid cells of the given frequencies
    ``s_values`` (cycles/m) and orientations ``theta_values`` (rad), each phased so that
    one of its firing centres lies on ``centre``."""
    if len(s_values) != len(theta_values):
        raise ValueError("s_values and theta_values must have the same length")
    cells = tuple(GridCell(s, th, phase_for_centre(s, th, centre), kappa=kappa, zeta=zeta)
                  for s, th in zip(s_values, theta_values))
    return PlaceCell(cells, threshold=threshold, r_max=r_max)


def observe_landmarks(p, heading, landmarks):
    """Distance (m) and bearing (rad, relative to ``heading``, wrapped to (-pi, pi]) of each
    landmark seen from each pose.  ``p``: ``(..., 2)``, ``heading``: ``(...)``,
    ``landmarks``: ``(k, 2)``; returns two arrays of shape ``(..., k)``."""
    p = np.asarray(p, dtype=float)[..., None, :]
    lm = np.asarray(landmarks, dtype=float)
    diff = lm - p
    dist = np.hypot(diff[..., 0], diff[..., 1])
    bearing = wrap_angle(np.arctan2(diff[..., 1], diff[..., 0]) - np.asarray(heading, dtype=float)[..., None])
    return dist, bearing


def landmark_response(d, theta, d_ref, theta_ref, sigma_d: float, sigma_theta: float) -> np.ndarray:
    """Eq. 8: ``LP = sum_k exp(-(d_k - d_k^ref)^2 / sd^2 - wrap(theta_k - theta_k^ref)^2 / st^2)``.

    ``d``, ``theta``: seen distances (m) and bearings (rad), shape ``(..., k)``;
    ``d_ref``, ``theta_ref``: the remembered ones, shape ``(k,)``.  The bearing
    difference is wrapped to (-pi, pi], so 179 deg and -179 deg are 2 deg apart.
    """
    if sigma_d <= 0 or sigma_theta <= 0:
        raise ValueError("sigma_d and sigma_theta must be > 0")
    dd = np.asarray(d, dtype=float) - np.asarray(d_ref, dtype=float)
    dth = wrap_angle(np.asarray(theta, dtype=float) - np.asarray(theta_ref, dtype=float))
    return np.exp(-dd ** 2 / sigma_d ** 2 - dth ** 2 / sigma_theta ** 2).sum(axis=-1)
