"""The one angle wrap of the package (snn_rat.core.angles)."""

import math

import numpy as np

from snn_rat.core.angles import wrap_angle


def _remainder(a: float) -> float:
    w = math.remainder(a, 2 * math.pi)
    return math.pi if w == -math.pi else w


def test_the_wrap_is_the_ieee_remainder_bit_for_bit_for_numbers_and_arrays():
    rng = np.random.default_rng(7)
    a = np.concatenate([rng.normal(scale=s, size=5000) for s in (0.1, 3.0, 50.0, 1e7)]
                       + [np.array([0.0, -0.0, math.pi, -math.pi, 2 * math.pi, -2 * math.pi, 3 * math.pi,
                                    np.nextafter(math.pi, 4), np.nextafter(-math.pi, -4)])])
    want = np.array([_remainder(float(x)) for x in a])
    got = wrap_angle(a)
    assert got.dtype == float and got.shape == a.shape
    assert np.array_equal(got.view(np.int64), want.view(np.int64))  # the same bits, signed zeros too
    assert all(math.copysign(1, wrap_angle(float(x))) == math.copysign(1, w) and wrap_angle(float(x)) == w
               for x, w in zip(a[::7], want[::7]))


def test_the_wrap_lands_in_the_half_open_interval_and_keeps_shapes():
    assert wrap_angle(-math.pi) == math.pi and wrap_angle(math.pi) == math.pi
    assert wrap_angle(3 * math.pi / 2) == -math.pi / 2
    assert isinstance(wrap_angle(np.float64(7.0)), float) and isinstance(wrap_angle(3), float)
    grid = wrap_angle(np.linspace(-20, 20, 4001).reshape(4001, 1))
    assert grid.shape == (4001, 1) and np.all(grid > -math.pi) and np.all(grid <= math.pi)
    assert wrap_angle(np.zeros(0)).shape == (0,)
    # the old formula of the localiser, (a + pi) % 2 pi - pi, rounds: most small angles lose bits
    a = np.random.default_rng(0).normal(scale=0.1, size=1000)
    assert np.mean(((a + math.pi) % (2 * math.pi) - math.pi) != wrap_angle(a)) > 0.3
    assert np.array_equal(wrap_angle(a), a)
