"""One seed, many named generators.

``numpy.random.SeedSequence(seed)`` is split into one child per *name*.  The child's
spawn key is derived from the name itself (CRC-32), so adding a new sensor or noise
source never changes the stream of an existing one, and the order in which generators
are requested does not matter.  No global random state is used anywhere in the package.
"""

from __future__ import annotations

import zlib

import numpy as np


def child_seed(seed: int, name: str) -> np.random.SeedSequence:
    """The :class:`~numpy.random.SeedSequence` for stream ``name`` under ``seed``."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer (got {seed!r})")
    return np.random.SeedSequence(int(seed), spawn_key=(zlib.crc32(name.encode("utf-8")),))


def rng(seed: int, name: str) -> np.random.Generator:
    """A PCG64 generator for stream ``name`` under ``seed``."""
    return np.random.Generator(np.random.PCG64(child_seed(seed, name)))


def int_seed(seed: int, name: str) -> int:
    """A 31-bit integer seed for libraries that take one (e.g. ``brian2.seed``)."""
    return int(child_seed(seed, name).generate_state(1, dtype=np.uint32)[0] >> 1)
