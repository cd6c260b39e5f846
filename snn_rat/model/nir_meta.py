"""Reading the metadata of an exported NIR graph (:mod:`snn_rat.export.nir`).

NIR's HDF5 writer stores strings, numbers and arrays only, so the exporter writes
structured entries (populations, channels, plasticity rules) as JSON strings, and a file
read back gives strings as bytes or 0-d arrays.  :func:`decode_metadata` undoes both, for
the exporter's own tests and for backends built from a NIR file
(:mod:`snn_rat.backends.fixed_point`).
"""

from __future__ import annotations

import json

import numpy as np


def decode_metadata(meta: dict) -> dict:
    """Metadata as written: JSON strings parsed, bytes decoded."""
    out = {}
    for k, v in meta.items():
        if isinstance(v, bytes):
            v = v.decode("utf-8")
        if isinstance(v, np.ndarray) and v.dtype.kind in "SO" and v.shape == ():
            v = v.item().decode("utf-8") if isinstance(v.item(), bytes) else v.item()
        if isinstance(v, str) and v[:1] in "[{":
            try:
                v = json.loads(v)
            except json.JSONDecodeError:
                pass
        out[k] = v
    return out
