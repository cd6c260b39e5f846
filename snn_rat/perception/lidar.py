"""The LiDAR wall reflex: how near the wall is ahead, and which side has more room."""

from __future__ import annotations

import math

import numpy as np


def wall_steer(angles: np.ndarray, ranges: np.ndarray, sector_deg: float,
               no_return_m: float = 8.0) -> tuple[float, float]:
    """Nearest return within ``sector_deg`` of straight ahead (m) and the side with more
    room (+1 left, -1 right), comparing the mean range over each side's quarter.  Rays
    with no return count as ``no_return_m``."""
    front = np.abs(angles) <= math.radians(sector_deg)
    r = np.where(np.isfinite(ranges), ranges, no_return_m)
    nearest = float(r[front].min()) if front.any() else math.inf
    left = r[(angles > 0) & (angles < math.pi / 2)]
    right = r[(angles < 0) & (angles > -math.pi / 2)]
    side = 1.0 if (left.mean() if left.size else 0) >= (right.mean() if right.size else 0) else -1.0
    return nearest, side
