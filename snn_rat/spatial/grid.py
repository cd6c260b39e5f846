"""Grid cells: the paper's eq. 1-3, read so that both of its parameter sets work.

A grid cell is ``G = [s, theta, phase_1, phase_2]`` (eq. 1).  Eq. 2 maps a position
``p`` (metres, place-cell frame) into the grid-cell frame::

    x_g = M^T p - phase,    M = s [[cos theta, cos(theta + pi/3)],
                                   [sin theta, sin(theta + pi/3)]]

taken literally: ``x_g`` is the projection of ``p`` on two unit vectors 60 deg apart,
scaled by ``s``.  Its unit is *cycles*: the cell's preferred locations (firing centres)
are the points where both components of ``x_g`` are whole numbers, so ``s`` is a spatial
frequency (cycles per metre along each projection direction) and the phases are
fractions of a cycle (the paper's ``phase_2 = 1.2`` is the same cell as 0.2).

The firing centres form a hexagonal lattice with

    spacing      L = 2 / (sqrt(3) s)            metres   (s = 1.0 -> 1.155 m, 8.8 -> 0.131 m)
    orientation  lattice vectors at theta - 30, theta + 30 and theta + 90 deg

because the lattice vectors are the columns of ``(M^T)^-1``.  Eq. 3's ``d / s`` is read
as the distance to the nearest firing centre in units of the spacing, ``u = d / L``,
which lies in ``[0, 1/sqrt(3)]`` (``1/sqrt(3)`` at the centres of the lattice
triangles).  As printed, ``arctan(kappa (u - zeta))`` grows with distance and goes
negative; this module uses the bounded form that keeps the paper's meanings (peak at the
centres, ``kappa`` sharpens the edge of a field, ``zeta`` widens it)::

    A(u) = -arctan(kappa (u - zeta))
    rate = r_max (A(u) - A(1/sqrt 3)) / (A(0) - A(1/sqrt 3))

which is ``r_max`` at every firing centre and 0 at every triangle centre.

The three-grating interference model the paper cites uses the same ``x_g``::

    g = cos(2 pi x_g1) + cos(2 pi x_g2) + cos(2 pi (x_g2 - x_g1))   in [-3/2, 3]
    rate = r_max (g + 3/2) / (9/2)

(the three gratings' wave vectors are ``2 pi s`` along ``theta``, ``theta + 60`` and
``theta + 120`` deg), with the same firing centres, spacing and orientation.

Every function takes positions as an array of shape ``(..., 2)`` and is vectorised.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.linalg import inv2, matmul, solve2

SQRT3 = math.sqrt(3.0)
U_CENTRE = 1.0 / SQRT3  # distance from a triangle centre to its vertices, in spacings


@dataclass(frozen=True)
class GridCell:
    """``G = [s, theta, phase_1, phase_2]`` (eq. 1), plus the shape of its rate (eq. 3).

    ``s``: spatial frequency, cycles per metre (spacing ``2 / (sqrt(3) s)`` m);
    ``theta``: orientation of the grid-cell frame, rad; ``phase``: cycles;
    ``kappa`` (dimensionless) sharpens each field's edge, ``zeta`` (in spacings) sets its
    radius; ``r_max`` is the rate at a firing centre (Hz).
    """

    s: float
    theta: float
    phase: tuple[float, float] = (0.0, 0.0)
    kappa: float = 5.0
    zeta: float = 0.3
    r_max: float = 1.0

    def __post_init__(self):
        if not (self.s > 0 and math.isfinite(self.s)):
            raise ValueError(f"grid cell s must be a positive number of cycles per metre (got {self.s!r})")
        if not self.kappa > 0:
            raise ValueError(f"grid cell kappa must be > 0 (got {self.kappa!r})")
        if not 0 <= self.zeta <= U_CENTRE:
            raise ValueError(f"grid cell zeta must be in [0, 1/sqrt(3)] spacings (got {self.zeta!r})")
        if not self.r_max > 0:
            raise ValueError(f"grid cell r_max must be > 0 (got {self.r_max!r})")

    @classmethod
    def from_vector(cls, g, **shape) -> "GridCell":
        """The paper's vector ``[s, theta, phase_1, phase_2]`` as a cell."""
        s, theta, p1, p2 = (float(v) for v in g)
        return cls(s, theta, (p1, p2), **shape)

    @property
    def spacing_m(self) -> float:
        return spacing_m(self.s)

    @property
    def orientation_rad(self) -> float:
        """Orientation of the lattice, folded into [0, 60) deg: ``theta + 30 deg mod 60 deg``."""
        return lattice_orientation(self.theta)

    def rate(self, p) -> np.ndarray:
        return grid_rate(p, self)

    def interference(self, p) -> np.ndarray:
        return interference_rate(p, self)


def spacing_m(s: float) -> float:
    """Lattice spacing in metres for spatial frequency ``s`` (cycles/m): ``2 / (sqrt(3) s)``."""
    return 2.0 / (SQRT3 * s)


def lattice_orientation(theta: float) -> float:
    """The firing lattice's orientation folded into [0, pi/3): ``(theta + pi/6) mod pi/3``."""
    return (theta + math.pi / 6) % (math.pi / 3)


def basis(s: float, theta: float) -> np.ndarray:
    """The matrix ``M`` of eq. 2 (columns: the two grid-frame directions, scaled by ``s``)."""
    return s * np.array([[math.cos(theta), math.cos(theta + math.pi / 3)],
                         [math.sin(theta), math.sin(theta + math.pi / 3)]])


def to_grid_frame(p, cell: GridCell) -> np.ndarray:
    """Eq. 2: ``x_g = M^T p - phase`` (cycles), for positions ``p`` of shape ``(..., 2)``."""
    p = np.asarray(p, dtype=float)
    c, sn = math.cos(cell.theta), math.sin(cell.theta)
    c60, s60 = math.cos(cell.theta + math.pi / 3), math.sin(cell.theta + math.pi / 3)
    x, y = p[..., 0], p[..., 1]
    g = np.empty(p.shape, dtype=float)
    g[..., 0] = cell.s * (c * x + sn * y) - cell.phase[0]
    g[..., 1] = cell.s * (c60 * x + s60 * y) - cell.phase[1]
    return g


def firing_centres(cell: GridCell, radius: float, centre=(0.0, 0.0)) -> np.ndarray:
    """All firing centres within ``radius`` metres of ``centre``, shape ``(n, 2)``."""
    a = inv2(basis(cell.s, cell.theta).T)  # columns: lattice vectors (m)
    n_max = int(math.ceil(radius / cell.spacing_m)) + 2
    c0 = to_grid_frame(np.asarray(centre, dtype=float), cell)
    i, j = np.meshgrid(np.arange(-n_max, n_max + 1), np.arange(-n_max, n_max + 1), indexing="ij")
    n = np.stack([i.ravel() + math.floor(c0[0]), j.ravel() + math.floor(c0[1])], axis=1)
    pts = matmul(n + np.asarray(cell.phase), a.T)
    keep = np.linalg.norm(pts - np.asarray(centre), axis=1) <= radius
    return pts[keep]


def nearest_centre_distance(p, cell: GridCell) -> np.ndarray:
    """Distance ``d`` (m) from each position to the cell's nearest firing centre.

    In grid-frame coordinates the centres are the integer points; a position's nearest
    centre is a corner of its unit cell, and with the lattice's Gram matrix
    ``L^2 [[1, -1/2], [-1/2, 1]]`` the squared distance to a corner offset ``v`` is
    ``L^2 (v1^2 + v2^2 - v1 v2)``.
    """
    g = to_grid_frame(p, cell)
    f = g - np.floor(g)
    return cell.spacing_m * np.sqrt(_nearest_corner_q(f[..., 0], f[..., 1]))


def _nearest_corner_q(f1, f2) -> np.ndarray:
    """``min over corners v of v1^2 + v2^2 - v1 v2`` for fractional grid-frame
    coordinates ``(f1, f2)`` (the squared distance to the nearest centre in spacings^2),
    floored at 0."""
    best = None
    for k1 in (0.0, 1.0):
        for k2 in (0.0, 1.0):
            v1, v2 = f1 - k1, f2 - k2
            q = v1 * v1 + v2 * v2 - v1 * v2
            best = q if best is None else np.minimum(best, q)
    return np.maximum(best, 0.0)


def rate_profile(u, kappa: float, zeta: float, r_max: float = 1.0) -> np.ndarray:
    """The bounded eq. 3 as a function of ``u = d / L`` (spacings); the parameters may be
    arrays, one value per cell."""
    def a(x):
        return -np.arctan(kappa * (x - zeta))
    return r_max * (a(np.asarray(u, dtype=float)) - a(U_CENTRE)) / (a(0.0) - a(U_CENTRE))


def grid_rate(p, cell: GridCell) -> np.ndarray:
    """Firing rate (units of ``r_max``) of ``cell`` at positions ``p`` (eq. 2-3, bounded form)."""
    u = nearest_centre_distance(p, cell) / cell.spacing_m
    return np.clip(rate_profile(u, cell.kappa, cell.zeta, cell.r_max), 0.0, cell.r_max)


def interference_rate(p, cell: GridCell) -> np.ndarray:
    """Three-grating interference model with the same ``G`` (see the module docstring)."""
    g = 2 * math.pi * to_grid_frame(p, cell)
    total = np.cos(g[..., 0]) + np.cos(g[..., 1]) + np.cos(g[..., 1] - g[..., 0])
    return cell.r_max * (total + 1.5) / 4.5


def phase_for_centre(s: float, theta: float, centre) -> tuple[float, float]:
    """Phases (cycles, in [0, 1)) that put a firing centre of ``(s, theta)`` at ``centre``."""
    probe = GridCell(s, theta)
    g = to_grid_frame(np.asarray(centre, dtype=float), probe)
    ph = g - np.floor(g)
    return float(ph[0]), float(ph[1])


def phase_shift_vector(cell: GridCell, dphase) -> np.ndarray:
    """How far (m) the firing map moves when the phases grow by ``dphase`` cycles:
    ``(M^T)^-1 dphase``."""
    return solve2(basis(cell.s, cell.theta).T, dphase)


class GridPopulation:
    """Many grid cells evaluated at one position in one go: :func:`grid_rate` for each
    cell, the same arithmetic on arrays over the cells (the closed loop calls it every
    tick; one numpy pass instead of one per cell)."""

    def __init__(self, cells: tuple[GridCell, ...]):
        self.cells = tuple(cells)
        c = self.cells
        self._s = np.array([g.s for g in c])
        self._c = np.array([math.cos(g.theta) for g in c])
        self._sn = np.array([math.sin(g.theta) for g in c])
        self._c60 = np.array([math.cos(g.theta + math.pi / 3) for g in c])
        self._s60 = np.array([math.sin(g.theta + math.pi / 3) for g in c])
        self._ph = np.array([g.phase for g in c], dtype=float).reshape(len(c), 2)
        self._L = np.array([g.spacing_m for g in c])
        self._kappa = np.array([g.kappa for g in c])
        self._zeta = np.array([g.zeta for g in c])
        self._rmax = np.array([g.r_max for g in c])

    def rates(self, p) -> np.ndarray:
        """Rate of every cell (units of its ``r_max``) at the position ``p = (x, y)`` (m)."""
        x, y = float(p[0]), float(p[1])
        g1 = self._s * (self._c * x + self._sn * y) - self._ph[:, 0]
        g2 = self._s * (self._c60 * x + self._s60 * y) - self._ph[:, 1]
        u = (self._L * np.sqrt(_nearest_corner_q(g1 - np.floor(g1), g2 - np.floor(g2)))) / self._L
        return np.clip(rate_profile(u, self._kappa, self._zeta, self._rmax), 0.0, self._rmax)
