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


def spike_ticks(spike_t: np.ndarray, period_s: float, n_ticks: int) -> np.ndarray:
    """The tick each spike falls in (``floor(t / period)``, clipped to the last tick)."""
    return np.minimum((np.asarray(spike_t, float) / period_s).astype(int), max(n_ticks - 1, 0))


def map_correlation(a: RateMap, b: RateMap) -> float:
    """Pearson correlation of two rate maps over the bins visited in both."""
    ok = np.isfinite(a.rate) & np.isfinite(b.rate)
    if ok.sum() < 3:
        return math.nan
    x, y = a.rate[ok] - a.rate[ok].mean(), b.rate[ok] - b.rate[ok].mean()
    den = math.sqrt(float((x * x).sum() * (y * y).sum()))
    return float((x * y).sum() / den) if den > 0 else math.nan


@dataclass
class PlaceCellStats:
    """What makes a place cell one: its fields, where its spikes fall, and how much a spike
    says about position, against time-shift shuffles."""

    spikes: int
    fields: list[Field]
    in_field_fraction: float      # spikes in the largest field's bins / all spikes
    information_bits: float       # Skaggs, bits per spike
    shuffle_p95_bits: float       # 95th percentile of the shuffled information
    rate_map: RateMap

    @property
    def n_fields(self) -> int:
        return len(self.fields)


def place_cell_stats(xy: np.ndarray, period_s: float, ticks: np.ndarray, edges, *, level: float = 0.2,
                     min_bins: int = 4, sigma_bins: float = 0.0, shuffles: int = 100,
                     min_shift_s: float = 20.0, rng: np.random.Generator | None = None) -> PlaceCellStats:
    """A neuron's place-cell measures from positions ``xy`` (one per tick, ``(n, 2)`` m),
    the tick of each of its spikes (``ticks``) and the rate map's ``edges``.

    Fields: :func:`place_fields` at ``level`` of the peak with ``min_bins`` bins.  The
    shuffles shift the spike train circularly by a uniform offset of at least
    ``min_shift_s`` against the path (``rng``, seeded by the caller), keeping its rate and
    its bursts and breaking only its relation to position.
    """
    from .ratemap import rate_map

    xy = np.asarray(xy, float)
    n = len(xy)
    ticks = np.asarray(ticks, int)
    rm = rate_map(xy, period_s, edges, spikes_xy=xy[ticks], sigma_bins=sigma_bins)
    fields = place_fields(rm, level, min_bins)
    inside = 0.0
    if fields and len(ticks):
        labels, _ = _label(np.isfinite(rm.rate) & (np.nan_to_num(rm.rate) > level * np.nanmax(rm.rate)))
        ix = np.clip(np.searchsorted(edges[0], xy[ticks, 0]) - 1, 0, rm.rate.shape[0] - 1)
        iy = np.clip(np.searchsorted(edges[1], xy[ticks, 1]) - 1, 0, rm.rate.shape[1] - 1)
        lab = labels[ix, iy]
        sizes = np.bincount(labels.ravel())
        sizes[0] = 0
        inside = float(np.mean(lab == int(np.argmax(sizes))))
    info = skaggs_information(rm)
    rng = rng if rng is not None else np.random.default_rng(0)
    shift_min = int(round(min_shift_s / period_s))
    null = []
    if len(ticks) and n > 2 * shift_min:
        for _ in range(shuffles):
            k = (ticks + int(rng.integers(shift_min, n - shift_min))) % n
            null.append(skaggs_information(rate_map(xy, period_s, edges, spikes_xy=xy[k], sigma_bins=sigma_bins)))
    p95 = float(np.percentile(null, 95)) if null else math.nan
    return PlaceCellStats(int(len(ticks)), fields, inside, info, p95, rm)


def best_rotation(maps_a: list[RateMap], maps_b: list[RateMap], step_deg: float = 5.0) -> tuple[float, np.ndarray]:
    """The rotation (deg, counter-clockwise, about the maps' centre, in ``step_deg`` steps
    in (-180, 180]) that best maps the rate maps ``maps_a`` onto ``maps_b``: the one that
    maximises the mean correlation over the maps.  Returns it and the correlation curve."""
    from .grid import rotate

    angles = np.arange(-180.0 + step_deg, 180.0 + 1e-9, step_deg)
    curve = np.full(len(angles), np.nan)
    for i, a in enumerate(angles):
        cs = [map_correlation(RateMap(rotate(ma.rate, math.radians(a)), ma.occupancy, ma.edges_x, ma.edges_y), mb)
              for ma, mb in zip(maps_a, maps_b)]
        cs = [c for c in cs if np.isfinite(c)]
        curve[i] = float(np.mean(cs)) if cs else np.nan
    if not np.isfinite(curve).any():
        return math.nan, curve
    return float(angles[int(np.nanargmax(curve))]), curve
