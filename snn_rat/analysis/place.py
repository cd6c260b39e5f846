"""Place-cell measures: Skaggs spatial information, and the number and size of fields."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .ratemap import RateMap


def skaggs_information(rm: RateMap) -> float:
    """Skaggs et al. (1993) spatial information, bits per spike::

        I = sum_i p_i (r_i / r) log2(r_i / r),   p_i = occupancy share, r = sum_i p_i r_i

    over visited bins; bins with ``r_i = 0`` contribute 0.
    """
    ok = np.isfinite(rm.rate) & (rm.occupancy > 0)
    p = rm.occupancy[ok] / rm.occupancy[ok].sum()
    r = rm.rate[ok]
    mean = float((p * r).sum())
    if mean <= 0:
        return 0.0
    ratio = r / mean
    nz = ratio > 0
    return float((p[nz] * ratio[nz] * np.log2(ratio[nz])).sum())


@dataclass
class Field:
    """A place field: its bins' count, area (m^2), peak rate and centroid (m)."""

    n_bins: int
    area_m2: float
    peak: float
    centroid_m: tuple[float, float]


def _label(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """4-connected components of a boolean map (labels 1..n, 0 = background)."""
    labels = np.zeros(mask.shape, dtype=int)
    n = 0
    for start in zip(*np.nonzero(mask)):
        if labels[start]:
            continue
        n += 1
        stack = [start]
        labels[start] = n
        while stack:
            i, j = stack.pop()
            for a, b in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
                if 0 <= a < mask.shape[0] and 0 <= b < mask.shape[1] and mask[a, b] and not labels[a, b]:
                    labels[a, b] = n
                    stack.append((a, b))
    return labels, n


def place_fields(rm: RateMap, level: float = 0.2, min_bins: int = 4) -> list[Field]:
    """Connected regions above ``level`` times the peak rate with at least ``min_bins``
    bins, largest first."""
    rate = rm.rate
    finite = np.isfinite(rate)
    if not finite.any() or np.nanmax(rate) <= 0:
        return []
    peak = float(np.nanmax(rate))
    labels, n = _label(finite & (np.where(finite, rate, 0) > level * peak))
    cx, cy = rm.centres
    X, Y = np.meshgrid(cx, cy, indexing="ij")
    out = []
    for k in range(1, n + 1):
        sel = labels == k
        nb = int(sel.sum())
        if nb < min_bins:
            continue
        w = rate[sel]
        out.append(Field(nb, nb * rm.bin_m ** 2, float(w.max()),
                         (float((X[sel] * w).sum() / w.sum()), float((Y[sel] * w).sum() / w.sum()))))
    return sorted(out, key=lambda f: -f.n_bins)


def gaussian_field_information(sigma_m: float, area_m2: float) -> float:
    """Analytic Skaggs information of a 2-D Gaussian field of width ``sigma_m`` lying well
    inside an arena of ``area_m2`` with uniform occupancy: ``log2(A / (2 pi sigma^2)) - 1/ln 2``."""
    return math.log2(area_m2 / (2 * math.pi * sigma_m ** 2)) - 1 / math.log(2)
