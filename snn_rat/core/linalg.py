"""Small linear algebra that gives the same bits whatever BLAS or CPU runs it.

numpy's ``@`` hands a 1-D dot product to BLAS ``ddot``, a matrix-vector product to
``dgemv`` and a matrix product to ``dgemm``.  OpenBLAS picks its kernels by CPU (or by
``OPENBLAS_CORETYPE``), and its Haswell and SkylakeX kernels add the same products in
different orders, so the last bits of ``x @ y`` depend on the machine.  The functions
here multiply element by element (each product is one correctly rounded IEEE
multiplication) and add with numpy's own reduction, whose order is fixed by the array's
shape and memory layout: pairwise summation with eight accumulators along a contiguous
axis, a sequential sum along any other (so a C-ordered and a Fortran-ordered copy of the
same matrix may differ in the last bit; the loop's arrays are C-ordered).  numpy's SIMD dispatch (SSE, AVX2, AVX-512) does not
change that order, so the results are the same bits on every x86-64 CPU and BLAS for one
numpy version (checked with ``OPENBLAS_CORETYPE`` Haswell and SkylakeX, and with
``NPY_DISABLE_CPU_FEATURES`` turning off numpy's AVX-512 and AVX2 loops).

They are meant for the small products of the closed loop (2x2 and 3x3 filters, sums over a few
hundred points); for large matrices BLAS is faster and these are not.
"""

from __future__ import annotations

import numpy as np


def dot(a, b) -> float:
    """``sum_i a_i b_i`` of two 1-D arrays of equal length, as a Python float."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.ndim != 1 or a.shape != b.shape:
        raise ValueError(f"dot: shapes {a.shape} and {b.shape} are not two vectors of one length")
    return float(np.sum(a * b))


def matmul(a, b) -> np.ndarray:
    """``a @ b`` for ``a`` of shape ``(..., m, n)`` and ``b`` of shape ``(n,)`` (a vector:
    the result has shape ``(..., m)``) or ``(n, p)`` (the result has shape ``(..., m, p)``);
    a 1-D ``a`` of shape ``(n,)`` gives shape ``(p,)``."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if b.ndim == 1:
        if a.shape[-1] != b.shape[0]:
            raise ValueError(f"matmul: shapes {a.shape} and {b.shape} do not fit")
        return np.sum(a * b, axis=-1)
    if b.ndim != 2 or a.shape[-1] != b.shape[0]:
        raise ValueError(f"matmul: shapes {a.shape} and {b.shape} do not fit")
    return np.sum(a[..., :, None] * b, axis=-2)


def inv2(a) -> np.ndarray:
    """The inverse of a 2x2 matrix in closed form: ``[[d, -b], [-c, a]] / (ad - bc)``.
    Raises ``ValueError`` for a singular matrix."""
    (p, q), (r, s) = np.asarray(a, dtype=float)
    det = p * s - q * r
    if det == 0.0:
        raise ValueError("inv2: singular 2x2 matrix")
    return np.array([[s / det, -q / det], [-r / det, p / det]])


def solve2(a, b) -> np.ndarray:
    """``x`` with ``a x = b`` for a 2x2 ``a`` and a length-2 ``b`` (Cramer's rule)."""
    (p, q), (r, s) = np.asarray(a, dtype=float)
    b0, b1 = (float(v) for v in np.asarray(b, dtype=float))
    det = p * s - q * r
    if det == 0.0:
        raise ValueError("solve2: singular 2x2 matrix")
    return np.array([(s * b0 - q * b1) / det, (p * b1 - r * b0) / det])
