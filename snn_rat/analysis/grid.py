"""Spatial autocorrelogram, gridness, grid spacing and orientation.

Autocorrelogram (Sargolini et al. 2006): for every lag, the Pearson correlation of the rate
map with itself shifted by that lag, over the bins valid in both (at least
``min_overlap`` of them), computed with FFTs.

Gridness: the autocorrelogram is rotated by 30, 60, 90, 120 and 150 deg and correlated with
itself inside an annulus that excludes the central peak and contains the six nearest
peaks; ``gridness = min(r60, r120) - max(r30, r90, r150)``.  A hexagonal map scores well
above 0 (up to ~1.5 for an ideal one); a single field or a square pattern scores near or
below 0.

Spacing and orientation come from the six peaks nearest the centre: spacing is their
median distance (m), orientation the circular mean of their angles folded into
[0, 60) deg (six-fold symmetry: mean of ``exp(6 i phi)``, divided by 6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .ratemap import RateMap


def _xcorr(a: np.ndarray, b: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """``c[lag] = sum_i a[i] b[i + lag]`` for every lag, zero-padded, lag 0 in the middle."""
    fa = np.fft.rfft2(a, shape)
    fb = np.fft.rfft2(b, shape)
    c = np.fft.irfft2(np.conj(fa) * fb, shape)
    return np.fft.fftshift(c)


def autocorrelogram(rate: np.ndarray, min_overlap: int = 20) -> np.ndarray:
    """Pearson autocorrelogram of a rate map (NaN = unvisited), shape ``(2n-1, 2m-1)``,
    lag ``(0, 0)`` at index ``(n-1, m-1)``; NaN where fewer than ``min_overlap`` bins overlap."""
    rate = np.asarray(rate, dtype=float)
    n0, n1 = rate.shape
    shape = (2 * n0, 2 * n1)
    m = np.isfinite(rate).astype(float)
    x = np.where(m > 0, rate, 0.0)
    n = np.rint(_xcorr(m, m, shape))
    sx, sy = _xcorr(x, m, shape), _xcorr(m, x, shape)
    sxy = _xcorr(x, x, shape)
    sxx, syy = _xcorr(x * x, m, shape), _xcorr(m, x * x, shape)
    with np.errstate(invalid="ignore", divide="ignore"):
        num = n * sxy - sx * sy
        den = np.sqrt(np.maximum(n * sxx - sx * sx, 0.0) * np.maximum(n * syy - sy * sy, 0.0))
        r = num / den
    r[(n < min_overlap) | (den <= 1e-12 * np.maximum(n, 1) ** 2)] = np.nan
    # fftshift of a 2n grid puts lag 0 at index n; keep lags -(n-1)..(n-1)
    return r[1:, 1:]


def rotate(a: np.ndarray, angle: float) -> np.ndarray:
    """``a`` rotated counter-clockwise by ``angle`` (rad) about its centre, bilinear; NaN
    where the source falls outside or touches NaN."""
    n0, n1 = a.shape
    c0, c1 = (n0 - 1) / 2, (n1 - 1) / 2
    i, j = np.meshgrid(np.arange(n0) - c0, np.arange(n1) - c1, indexing="ij")
    ca, sa = math.cos(angle), math.sin(angle)
    si = ca * i + sa * j + c0  # inverse rotation of the output coordinates
    sj = -sa * i + ca * j + c1
    i0, j0 = np.floor(si).astype(int), np.floor(sj).astype(int)
    fi, fj = si - i0, sj - j0
    ok = (i0 >= 0) & (j0 >= 0) & (i0 + 1 < n0) & (j0 + 1 < n1)
    i0c, j0c = np.clip(i0, 0, n0 - 2), np.clip(j0, 0, n1 - 2)
    v = ((1 - fi) * (1 - fj) * a[i0c, j0c] + fi * (1 - fj) * a[i0c + 1, j0c]
         + (1 - fi) * fj * a[i0c, j0c + 1] + fi * fj * a[i0c + 1, j0c + 1])
    return np.where(ok, v, np.nan)


def _pearson(a: np.ndarray, b: np.ndarray) -> float:
    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 3:
        return math.nan
    x, y = a[ok] - a[ok].mean(), b[ok] - b[ok].mean()
    den = math.sqrt(float((x * x).sum() * (y * y).sum()))
    return float((x * y).sum() / den) if den > 0 else math.nan


def local_peaks(ac: np.ndarray, threshold: float = 0.2) -> np.ndarray:
    """Indices ``(k, 2)`` of strict-ish local maxima (>= all 8 neighbours) above ``threshold``,
    each refined to sub-bin precision by the centroid of its 3x3 neighbourhood."""
    a = np.where(np.isfinite(ac), ac, -np.inf)
    pad = np.pad(a, 1, constant_values=-np.inf)
    core = pad[1:-1, 1:-1]
    is_max = core > threshold
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di or dj:
                is_max &= core >= pad[1 + di:pad.shape[0] - 1 + di, 1 + dj:pad.shape[1] - 1 + dj]
    idx = np.argwhere(is_max)
    out = []
    seen = set()
    for i, j in idx:
        key = (i // 2, j // 2)  # drop plateau duplicates
        if key in seen:
            continue
        seen.add(key)
        win = a[max(i - 1, 0):i + 2, max(j - 1, 0):j + 2]
        w = np.where(np.isfinite(win), np.maximum(win - np.nanmin(np.where(np.isfinite(win), win, np.nan)), 0), 0)
        ii, jj = np.meshgrid(np.arange(max(i - 1, 0), min(i + 2, a.shape[0])),
                             np.arange(max(j - 1, 0), min(j + 2, a.shape[1])), indexing="ij")
        tot = w.sum()
        out.append((float((w * ii).sum() / tot), float((w * jj).sum() / tot)) if tot > 0 else (float(i), float(j)))
    return np.array(out).reshape(-1, 2)


@dataclass
class GridStats:
    """Gridness (dimensionless), spacing (m), orientation (rad in [0, pi/3)), the six peaks
    (m, relative to the centre) and the annulus used (m)."""

    gridness: float
    spacing_m: float
    orientation_rad: float
    peaks_m: np.ndarray
    annulus_m: tuple[float, float]
    correlations: dict


def _central_radius(ac: np.ndarray, r: np.ndarray, level: float = 0.2) -> float:
    """Radius (bins) of the central peak: where the radially averaged autocorrelogram first
    falls below ``level``."""
    rb = np.rint(r).astype(int)
    ok = np.isfinite(ac)
    prof = np.bincount(rb[ok], weights=ac[ok]) / np.maximum(np.bincount(rb[ok]), 1)
    below = np.flatnonzero(prof < level)
    return float(below[0]) if below.size else float(rb.max())


def grid_stats(rm: RateMap | np.ndarray, bin_m: float | None = None, min_overlap: int = 20) -> GridStats:
    """Gridness, spacing and orientation of a rate map (see the module docstring)."""
    rate = rm.rate if isinstance(rm, RateMap) else np.asarray(rm, dtype=float)
    b = rm.bin_m if isinstance(rm, RateMap) else (bin_m or 1.0)
    ac = autocorrelogram(rate, min_overlap)
    c0, c1 = (ac.shape[0] - 1) / 2, (ac.shape[1] - 1) / 2
    i, j = np.meshgrid(np.arange(ac.shape[0]) - c0, np.arange(ac.shape[1]) - c1, indexing="ij")
    r = np.hypot(i, j)
    inner = _central_radius(ac, r)
    peaks = local_peaks(ac)
    rel = peaks - (c0, c1)
    dist = np.hypot(rel[:, 0], rel[:, 1])
    keep = dist > inner
    rel, dist = rel[keep], dist[keep]
    order = np.argsort(dist)[:6]
    six, six_d = rel[order], dist[order]
    if len(six) >= 3:
        spacing = float(np.median(six_d)) * b
        ang = np.arctan2(six[:, 1], six[:, 0])
        z = np.exp(6j * ang).mean()
        orientation = (math.atan2(z.imag, z.real) / 6) % (math.pi / 3)
        outer = float(six_d.max()) + inner
    else:
        spacing, orientation = math.nan, math.nan
        outer = 2.5 * inner
    outer = min(outer, min(c0, c1))
    ring = (r >= inner) & (r <= outer)
    base = np.where(ring, ac, np.nan)
    corr = {deg: _pearson(base, np.where(ring, rotate(ac, math.radians(deg)), np.nan))
            for deg in (30, 60, 90, 120, 150)}
    gridness = min(corr[60], corr[120]) - max(corr[30], corr[90], corr[150])
    return GridStats(gridness=float(gridness), spacing_m=spacing, orientation_rad=orientation,
                     peaks_m=six * b, annulus_m=(inner * b, outer * b), correlations=corr)
