"""The wall as a landmark: a circle of the arena's known radius fitted to a LiDAR scan.

The fit (:func:`fit_wall`) gives the wall's centre in the robot frame, which the
localiser (:mod:`snn_rat.perception.localisation`) takes as a measurement of the
distance to the centre and its bearing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.linalg import dot


@dataclass(frozen=True)
class WallFix:
    """The wall circle's centre in the robot frame (m), its covariance and inlier count."""

    centre: np.ndarray
    cov: np.ndarray
    inliers: int
    rms_m: float


def fit_wall(angles: np.ndarray, ranges: np.ndarray, radius_m: float, inlier_m: float = 0.04,
             min_points: int = 60, guess: np.ndarray | None = None, floor_m: float = 0.01,
             directions=None) -> WallFix | None:
    """Fit a circle of radius ``radius_m`` to a scan (robot frame); ``None`` if too few
    returns lie on one.  ``guess``: the expected centre (the estimate's), else an algebraic
    (Kasa) fit of all returns starts the iteration.

    Gauss-Newton on the residuals ``r_i = |q_i - z| - R``: with ``u_i = (q_i - z) / |q_i - z|``
    the step solves ``(sum u u^T) dz = sum r_i u_i`` over the inliers (``|r_i| < inlier_m``,
    four times that in the first iteration), a 2 x 2 system solved in closed form; the
    covariance is ``rms^2 (sum u u^T)^-1 + floor^2 I``.  ``directions``: a
    :class:`RayDirections` that keeps the rays' cos and sin between scans."""
    ok = np.isfinite(ranges)
    if np.count_nonzero(ok) < min_points:
        return None
    cos_a, sin_a = (directions or RayDirections())(angles)
    rr = ranges[ok]
    qx, qy = rr * cos_a[ok], rr * sin_a[ok]
    if guess is None:
        A = np.column_stack([2 * qx, 2 * qy, np.ones(len(qx))])
        sol, *_ = np.linalg.lstsq(A, qx * qx + qy * qy, rcond=None)
        zx, zy = float(sol[0]), float(sol[1])
    else:
        zx, zy = float(guess[0]), float(guess[1])
    for it in range(8):
        dx, dy = qx - zx, qy - zy
        dist = np.sqrt(dx * dx + dy * dy)
        res = dist - radius_m
        w = (np.abs(res) < (inlier_m * (4.0 if it == 0 else 1.0))).astype(float)
        if w.sum() < min_points:
            return None
        ux, uy = dx / dist, dy / dist
        wx, wy = w * ux, w * uy
        a11, a12, a22 = dot(wx, ux), dot(wx, uy), dot(wy, uy)
        b1, b2 = dot(wx, res), dot(wy, res)
        det = a11 * a22 - a12 * a12
        if det <= 1e-12:
            return None
        sx, sy = (a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det
        zx, zy = zx + sx, zy + sy
        if it > 0 and sx * sx + sy * sy < 1e-10:
            break
    dx, dy = qx - zx, qy - zy
    dist = np.sqrt(dx * dx + dy * dy)
    res = dist - radius_m
    keep = np.abs(res) < inlier_m
    n = int(np.count_nonzero(keep))
    if n < min_points:
        return None
    rk = res[keep]
    rms = math.sqrt(dot(rk, rk) / n)
    ux, uy = dx[keep] / dist[keep], dy[keep] / dist[keep]
    a11, a12, a22 = dot(ux, ux), dot(ux, uy), dot(uy, uy)
    det = a11 * a22 - a12 * a12
    var = max(rms, 1e-3) ** 2
    cov = np.array([[a22, -a12], [-a12, a11]]) * (var / det) + np.eye(2) * floor_m ** 2
    return WallFix(centre=np.array([zx, zy]), cov=cov, inliers=n, rms_m=rms)


class RayDirections:
    """cos and sin of a scanner's ray angles, computed once (the angles never change)."""

    def __init__(self):
        self._angles = self._cs = None

    def __call__(self, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._angles is None or len(self._angles) != len(angles) or not np.array_equal(self._angles, angles):
            self._angles = np.array(angles, dtype=float)
            self._cs = (np.cos(self._angles), np.sin(self._angles))
        return self._cs
