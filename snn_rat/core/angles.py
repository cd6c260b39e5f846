"""Angles: the one wrap of the package.

Every angle the package wraps (poses, bearings, headings, their differences) goes to
``(-pi, pi]`` the same way: ``wrap(a) = a - 2 pi n``, ``n`` the integer nearest
``a / 2 pi`` (:func:`math.remainder`, the IEEE remainder).  That remainder is exact (the
result is the one float nearest the true value, with no rounding of its own), so it gives
the same bits on every CPU and for a number or an array alike; ``-pi`` itself goes to
``pi``.
"""

from __future__ import annotations

import math

import numpy as np

TWO_PI = 2 * math.pi


def wrap_angle(a):
    """``a`` (rad) wrapped to ``(-pi, pi]``: a float for a number, a float array of the same
    shape for an array.

    ``fmod(a, 2 pi)`` is exact and lies in ``(-2 pi, 2 pi)``; adding or taking ``2 pi`` once
    more is exact as well (Sterbenz: both numbers are within a factor of two of each
    other), so the result is ``math.remainder(a, 2 pi)`` bit for bit, ``-pi`` aside."""
    if isinstance(a, (float, int)) or np.ndim(a) == 0:  # numpy's float64 is a float
        w = math.fmod(float(a), TWO_PI)
        if w > math.pi:
            return w - TWO_PI
        return w + TWO_PI if w <= -math.pi else w
    w = np.fmod(np.asarray(a, dtype=float), TWO_PI)
    w[w > math.pi] -= TWO_PI
    w[w <= -math.pi] += TWO_PI
    return w
