"""Rate maps, as the field computes them.

A rate map divides the spikes (or the rate-weighted time) in each spatial bin by the time
spent there (occupancy).  Smoothing, when asked for, is applied to the spike and the
occupancy maps separately with the same Gaussian kernel before dividing (the usual
"smoothed spikes over smoothed occupancy"), and bins never visited stay masked (NaN).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class RateMap:
    """``rate`` (Hz; NaN where unvisited) on bins ``edges_x`` x ``edges_y`` (m);
    ``occupancy`` in seconds.  ``rate[i, j]`` is the bin at ``x`` index ``i``, ``y`` index ``j``."""

    rate: np.ndarray
    occupancy: np.ndarray
    edges_x: np.ndarray
    edges_y: np.ndarray

    @property
    def bin_m(self) -> float:
        return float(self.edges_x[1] - self.edges_x[0])

    @property
    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        return (self.edges_x[:-1] + self.edges_x[1:]) / 2, (self.edges_y[:-1] + self.edges_y[1:]) / 2

    @property
    def extent(self) -> tuple[float, float, float, float]:
        return (self.edges_x[0], self.edges_x[-1], self.edges_y[0], self.edges_y[-1])


def square_edges(half_width_m: float, bin_m: float, centre=(0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """Bin edges covering the square of half-width ``half_width_m`` around ``centre``."""
    n = int(math.ceil(2 * half_width_m / bin_m - 1e-9))
    half = n * bin_m / 2
    ex = centre[0] - half + bin_m * np.arange(n + 1)
    ey = centre[1] - half + bin_m * np.arange(n + 1)
    return ex, ey


def gaussian_kernel(sigma_bins: float) -> np.ndarray:
    radius = max(1, int(math.ceil(3 * sigma_bins)))
    x = np.arange(-radius, radius + 1)
    k = np.exp(-0.5 * (x / sigma_bins) ** 2)
    return k / k.sum()


def smooth(a: np.ndarray, sigma_bins: float) -> np.ndarray:
    """Separable Gaussian filter with zero padding (``sigma_bins`` in bins); same shape as ``a``."""
    if sigma_bins <= 0:
        return a.astype(float)
    k = gaussian_kernel(sigma_bins)
    h = len(k) // 2

    def conv(v):
        return np.convolve(v, k, mode="full")[h:h + len(v)]

    out = np.apply_along_axis(conv, 0, a.astype(float))
    return np.apply_along_axis(conv, 1, out)


def rate_map(xy, dt_s: float, edges, *, rate=None, spikes_xy=None, sigma_bins: float = 0.0,
             min_occupancy_s: float = 0.0) -> RateMap:
    """Occupancy-normalised rate map.

    ``xy``: positions sampled every ``dt_s`` seconds, shape ``(n, 2)``.  Give either
    ``rate`` (Hz at each sample: the map is the time-weighted mean rate) or ``spikes_xy``
    (the position of each spike: the map is spike count over time).  Bins with occupancy
    at or below ``min_occupancy_s`` (after smoothing) are NaN.
    """
    xy = np.asarray(xy, dtype=float)
    ex, ey = edges
    occ, _, _ = np.histogram2d(xy[:, 0], xy[:, 1], bins=(ex, ey))
    occ *= dt_s
    if (rate is None) == (spikes_xy is None):
        raise ValueError("give exactly one of rate= or spikes_xy=")
    if rate is not None:
        rate = np.asarray(rate, dtype=float)
        if rate.shape != (len(xy),):
            raise ValueError(f"rate must have one value per position (got {rate.shape} for {len(xy)})")
        num, _, _ = np.histogram2d(xy[:, 0], xy[:, 1], bins=(ex, ey), weights=rate * dt_s)
    else:
        s = np.asarray(spikes_xy, dtype=float).reshape(-1, 2)
        num, _, _ = np.histogram2d(s[:, 0], s[:, 1], bins=(ex, ey))
    visited = occ > 0
    if sigma_bins > 0:
        num, occ_s = smooth(num, sigma_bins), smooth(occ, sigma_bins)
    else:
        occ_s = occ
    valid = visited & (occ_s > min_occupancy_s)
    out = np.full(occ.shape, np.nan)
    out[valid] = num[valid] / occ_s[valid]
    return RateMap(out, occ, ex, ey)


def ideal_rate_map(fn, edges, mask_radius_m: float | None = None, centre=(0.0, 0.0)) -> RateMap:
    """The map of a rate function ``fn(positions) -> Hz`` evaluated at every bin centre
    (uniform occupancy); bins outside ``mask_radius_m`` of ``centre`` are NaN."""
    ex, ey = edges
    cx, cy = (ex[:-1] + ex[1:]) / 2, (ey[:-1] + ey[1:]) / 2
    X, Y = np.meshgrid(cx, cy, indexing="ij")
    rate = np.asarray(fn(np.stack([X, Y], axis=-1)), dtype=float)
    occ = np.ones_like(rate)
    if mask_radius_m is not None:
        outside = np.hypot(X - centre[0], Y - centre[1]) > mask_radius_m
        rate = np.where(outside, np.nan, rate)
        occ = np.where(outside, 0.0, occ)
    return RateMap(rate, occ, ex, ey)


def field_fraction(rm: RateMap, level: float = 0.5) -> float:
    """Fraction of the valid bins whose rate is above ``level`` times the peak."""
    r = rm.rate[np.isfinite(rm.rate)]
    if r.size == 0 or r.max() <= 0:
        return 0.0
    return float((r > level * r.max()).mean())


def peak_to_mean(rm: RateMap) -> float:
    r = rm.rate[np.isfinite(rm.rate)]
    m = r.mean() if r.size else 0.0
    return float(r.max() / m) if m > 0 else math.inf
