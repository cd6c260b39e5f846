"""Place-cell frames (eq. 4-5): a new environment's frame ``C2`` against the global ``C1``.

Eq. 4: ``P1 = R_12 P2 + w`` maps a position in the current frame ``C2`` to the initial
(global) frame ``C1``; ``w`` (m) is the translation between the frames.  Eq. 5 writes
``R_12`` as the *transpose* of the rotation by ``phi``::

    R_12 = [[cos phi, -sin phi], [sin phi, cos phi]]^T

so ``phi`` is the angle by which ``C2``'s axes are turned *clockwise* from ``C1``'s (the
frame rotates by ``phi`` one way, coordinates by ``phi`` the other).  ``to_local`` is the
exact inverse, ``P2 = R_12^T (P1 - w)``.
"""

from __future__ import annotations

import math

import numpy as np

from ..core.linalg import matmul
from .grid import GridCell, grid_rate


def rotation(phi: float) -> np.ndarray:
    """``R_12`` of eq. 5: the transpose of the counter-clockwise rotation by ``phi`` (rad)."""
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -s], [s, c]]).T


def to_global(p_local, phi: float, offset) -> np.ndarray:
    """Eq. 4: positions in ``C2`` (shape ``(..., 2)``, m) to ``C1``: ``R_12 p + w``."""
    return matmul(np.asarray(p_local, dtype=float), rotation(phi).T) + np.asarray(offset, dtype=float)


def to_local(p_global, phi: float, offset) -> np.ndarray:
    """Inverse of eq. 4: positions in ``C1`` to ``C2``: ``R_12^T (p - w)``."""
    return matmul(np.asarray(p_global, dtype=float) - np.asarray(offset, dtype=float), rotation(phi))


def remapped_rate(p_global, cell: GridCell, phi: float, offset) -> np.ndarray:
    """Rate of a grid cell defined in frame ``C2``, at positions given in the global frame."""
    return grid_rate(to_local(p_global, phi, offset), cell)
