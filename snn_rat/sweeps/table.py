"""The results table: one row per run, ``DIR/results.csv``.

A row holds the run's grid point, the varied keys' values, its seed, its status (from
its ``run.json``), its folder relative to the sweep folder, and every scalar of its
``summary.json`` under a dotted key (:func:`flatten`: lists by index, bools as 0/1).
Rows are written in grid then seed order, atomically
(:func:`snn_rat.results.atomic_write`), after every finished run.
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from ..results import atomic_write, store
from .plan import RunSpec


def flatten(d: dict, prefix: str = "") -> dict:
    """Every scalar of a nested summary under a dotted key (lists by index, bools as 0/1,
    ``None`` left out)."""
    out: dict = {}
    items = d.items() if isinstance(d, dict) else enumerate(d)
    for k, v in items:
        key = f"{prefix}{k}"
        if isinstance(v, (dict, list, tuple)):
            out.update(flatten(v, key + "."))
        elif isinstance(v, bool):
            out[key] = int(v)
        elif isinstance(v, (int, float)):
            out[key] = v
    return out


@dataclass
class Row:
    """A run's row: its spec, its status, and its summary's scalars (when complete)."""

    spec: RunSpec
    status: str
    values: dict = field(default_factory=dict)


def read_row(spec: RunSpec) -> Row:
    """The results row of a run from its folder (its status, and its summary when complete)."""
    folder = Path(spec.folder)
    try:
        info = store.read_json(folder / store.RUN_FILE)
        status = info.get("status", "unknown") if isinstance(info, dict) else "corrupt"
    except store.RunError:
        return Row(spec, "missing")
    values = {}
    if status == "complete":
        values = flatten(store.read_json(folder / "summary.json"))
    return Row(spec, status, values)


def write_results_csv(path: Path, rows: list[Row], vary_keys: list[str], out: Path) -> None:
    """``results.csv``: one row per run, in grid then seed order; written atomically."""
    cols: list[str] = []
    seen = set()
    for r in rows:
        for k in r.values:
            if k not in seen:
                seen.add(k)
                cols.append(k)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["point", "label", *vary_keys, "seed", "status", "run", *cols])
    for r in sorted(rows, key=lambda r: (r.spec.point, r.spec.seed)):
        values = dict(zip(vary_keys, point_values(r.spec, vary_keys)))
        w.writerow([r.spec.point, r.spec.label, *values.values(), r.spec.seed, r.status,
                    os.path.relpath(r.spec.folder, Path(out).resolve()), *[cell(r.values.get(c)) for c in cols]])
    text = buf.getvalue()
    atomic_write(path, lambda fh: fh.write(text.encode("utf-8")))


def point_values(spec: RunSpec, keys: list[str]) -> list[str]:
    """The run's value of each varied key, as written (``""`` for a key it does not set)."""
    own = dict(o.split("=", 1) for o in spec.overrides)
    return [own.get(k, "") for k in keys]


def cell(v) -> str:
    """A value as a CSV cell: floats by ``repr`` (every bit), ``nan`` / ``inf`` / ``-inf``
    spelled out, ``None`` empty."""
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("nan" if math.isnan(v) else ("inf" if v > 0 else "-inf"))
    return str(v)
