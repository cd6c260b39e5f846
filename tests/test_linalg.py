"""The loop's small products without BLAS (snn_rat.core.linalg): the same values as
numpy's ``@`` and ``linalg``, and the same bits whichever BLAS kernel or numpy SIMD
dispatch computes them."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from snn_rat.core.linalg import dot, inv2, matmul, solve2


def test_the_products_agree_with_numpy_to_rounding():
    rng = np.random.default_rng(7)
    x, y = rng.standard_normal(271), rng.standard_normal(271)
    assert dot(x, y) == pytest.approx(float(x @ y), rel=1e-13)
    for a_shape, b_shape in [((3, 3), (3, 3)), ((3, 3), (3,)), ((2, 3), (3, 2)), ((271, 3), (3, 3)), ((3,), (3, 2))]:
        a, b = rng.standard_normal(a_shape), rng.standard_normal(b_shape)
        got = matmul(a, b)
        assert got.shape == (a @ b).shape
        np.testing.assert_allclose(got, a @ b, rtol=1e-13, atol=1e-14)
    m = rng.standard_normal((2, 2))
    np.testing.assert_allclose(inv2(m), np.linalg.inv(m), rtol=1e-12)
    np.testing.assert_allclose(solve2(m, [0.3, -1.2]), np.linalg.solve(m, [0.3, -1.2]), rtol=1e-12)


def test_bad_shapes_and_singular_matrices_are_refused():
    with pytest.raises(ValueError, match="not two vectors"):
        dot([1.0, 2.0, 3.0], [2.0])
    with pytest.raises(ValueError, match="do not fit"):
        matmul(np.ones((2, 3)), np.ones((2, 2)))
    with pytest.raises(ValueError, match="do not fit"):
        matmul(np.ones((2, 3)), np.ones(2))
    with pytest.raises(ValueError, match="singular"):
        inv2([[1.0, 2.0], [2.0, 4.0]])
    with pytest.raises(ValueError, match="singular"):
        solve2([[0.0, 0.0], [0.0, 1.0]], [1.0, 1.0])


PROBE = """
import json, sys
import numpy as np
from snn_rat.core.linalg import dot, matmul
rng = np.random.default_rng(3)
x, y = rng.standard_normal(100003), rng.standard_normal(100003)
a, b = rng.standard_normal((271, 3)), rng.standard_normal((3, 3))
c, v, d = rng.standard_normal((3, 271)), rng.standard_normal(271), rng.standard_normal((271, 3))
print(json.dumps({"dot": dot(x, y).hex(), "mm": matmul(a, b).tobytes().hex(),
                  "long": matmul(c, v).tobytes().hex() + matmul(c, d).tobytes().hex()}))
"""


def test_the_same_bits_under_another_numpy_simd_dispatch():
    """numpy's AVX-512 (or AVX2) loops turned off: the helpers' bits do not move."""
    from snn_rat.core.machine import other_simd_groups

    off = other_simd_groups()
    if not off:
        pytest.skip("numpy dispatches neither AVX-512 nor AVX2 loops on this CPU")
    out = []
    for disable in ("", " ".join(off)):
        env = dict(os.environ, NPY_DISABLE_CPU_FEATURES=disable)
        res = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True)
        out.append(json.loads(res.stdout.strip().splitlines()[-1]))
    assert out[0]["dot"] == out[1]["dot"]
    assert out[0]["mm"] == out[1]["mm"]
    assert out[0]["long"] == out[1]["long"]  # sums over 271 terms: pairwise, the same order
