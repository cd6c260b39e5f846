"""The three clocks (neural ``dt``, physics step, control tick) must divide each other into
whole numbers; these two helpers say whether they do and how many."""

from __future__ import annotations


def is_multiple(a: float, b: float, tol: float = 1e-9) -> bool:
    """True when ``a`` is a whole, non-zero number of ``b``."""
    if a <= 0 or b <= 0:
        return False
    n = round(a / b)
    return n >= 1 and abs(a - n * b) <= tol * max(a, b)


def ratio(a: float, b: float) -> int:
    """``a / b`` as the whole number it must be."""
    if not is_multiple(a, b):
        raise ValueError(f"{a} is not a whole multiple of {b}")
    return int(round(a / b))
