"""Behavioural measures of a closed-loop run (numpy only): contact onsets, zone entries,
distance to a coloured wall arc."""

from __future__ import annotations

import math

import numpy as np

from ..core.angles import wrap_angle


def onsets(flag: np.ndarray) -> np.ndarray:
    """Indices where a boolean series turns on."""
    f = np.asarray(flag, dtype=bool)
    return np.flatnonzero(f & ~np.r_[False, f[:-1]])


def zone_entries(in_zone: np.ndarray, t: np.ndarray, min_gap_s: float = 1.0) -> int:
    """Entries into the zone; re-entries within ``min_gap_s`` of leaving count as one."""
    idx = onsets(in_zone)
    if idx.size == 0:
        return 0
    f = np.asarray(in_zone, dtype=bool)
    leaves = np.flatnonzero(~f & np.r_[False, f[:-1]])
    count, last_leave = 0, -math.inf
    for i in idx:
        if t[i] - last_leave >= min_gap_s or count == 0:
            count += 1
        later = leaves[leaves > i]
        last_leave = t[later[0]] if later.size else math.inf
    return count


def distance_to_arc(x: np.ndarray, y: np.ndarray, arena, color: str = "red") -> np.ndarray:
    """Distance (m) from each point to the nearest point of the wall arcs of ``color``."""
    best = np.full(np.shape(x), np.inf)
    R = arena.radius_m
    for arc in arena.arcs:
        if arc.color != color:
            continue
        c, h = math.radians(arc.center_deg), math.radians(arc.width_deg) / 2
        phi = np.arctan2(y, x)
        d = np.abs(wrap_angle(phi - c))
        r = np.hypot(x, y)
        inside = d <= h
        ends = [(R * math.cos(c + s * h), R * math.sin(c + s * h)) for s in (-1, 1)]
        to_end = np.minimum(*[np.hypot(x - ex, y - ey) for ex, ey in ends])
        best = np.minimum(best, np.where(inside, R - r, to_end))
    return best


def first_scored_onset_s(t0: float, period_s: float) -> float:
    """The time of the first avoidance onset a phase scored from ``t0`` counts: an onset at
    tick ``k`` comes from the spikes of ``[t_{k-1}, t_k)``, so the first one driven by what
    the sensors read from ``t0`` on is at ``t0 + T`` (0 when the whole phase counts)."""
    return t0 + period_s if t0 > 0 else 0.0
