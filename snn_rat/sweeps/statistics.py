"""The sweep's statistics: ``DIR/sweep.json``.

Per grid point and outcome (every numeric scalar of the complete runs' summaries, the
task's headline outcomes first): n, median, mean and a bootstrap 95% CI of the median
(10,000 resamples, seeded); per paired phases (test vs control of one seed) the median
difference, its CI and the Wilcoxon signed-rank p (:mod:`snn_rat.analysis.stats`).
Each outcome's bootstrap draws from its own stream (seed, point, outcome), so adding an
outcome or a point leaves the others' intervals as they were.

``sweep.json`` keeps a digest of what it was made from (every run's folder, config hash,
status and summary file, and the sweep's own settings): a ``sweep.json`` made from
exactly these runs is reused, not computed again.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np

from ..results import store
from .plan import Point, RunSpec
from .table import Row

BOOTSTRAP_SEED = 0
SWEEP_FILE = "sweep.json"


def outcome_keys(done: list[Row], headline: list[str]) -> list[str]:
    """Every key of the runs' summaries, in order of appearance, the headline ones first."""
    keys: list[str] = []
    for r in done:
        keys += [k for k in r.values if k not in keys]
    return [k for k in headline if k in keys] + [k for k in keys if k not in headline]


def point_statistics(p: Point, rows: list[Row], pairs: list[tuple[str, str]], headline: list[str],
                     *, resamples: int, seed: int) -> dict:
    """One grid point's entry of ``sweep.json``: its complete runs' outcomes and pairs."""
    from ..analysis.stats import describe, paired
    from ..core.seeding import rng as stream

    done = sorted((r for r in rows if r.spec.point == p.index and r.status == "complete"),
                  key=lambda r: r.spec.seed)
    keys = outcome_keys(done, headline)

    def col(k):
        return np.array([float(r.values.get(k, math.nan)) for r in done])

    outcomes = {k: describe(col(k), stream(seed, f"sweep/{p.label}/{k}"), resamples=resamples).as_dict()
                for k in keys}
    paired_out = {}
    for a, b in pairs:
        pa, pb = f"phases.{a}.", f"phases.{b}."
        sub = {}
        for k in keys:
            if k.startswith(pa) and (pb + k[len(pa):]) in keys:
                name = k[len(pa):]
                sub[name] = paired(col(k), col(pb + name),
                                   stream(seed, f"sweep/{p.label}/{a}-{b}/{name}"), resamples=resamples).as_dict()
        paired_out[f"{a}-{b}"] = sub
    return {"index": p.index, "label": p.label, "values": p.values,
            "seeds": [r.spec.seed for r in done], "runs_complete": len(done),
            "outcomes": outcomes, "paired": paired_out}


def statistics(points: list[Point], rows: list[Row], pairs: list[tuple[str, str]], headline: list[str],
               *, resamples: int = 10_000, seed: int = BOOTSTRAP_SEED) -> list[dict]:
    """Per grid point: every numeric outcome over its complete runs (``describe``) and
    every paired outcome ``phases.A.X - phases.B.X`` for the phase pairs (``paired``)."""
    return [point_statistics(p, rows, pairs, headline, resamples=resamples, seed=seed) for p in points]


def inputs_digest(specs: list[RunSpec], rows: list[Row], vary, pairs, headline, resamples: int) -> str:
    """What the statistics and figures are made of: every run's folder, config hash,
    status and summary file (size and time), and the sweep's own settings."""
    parts = []
    for spec, row in zip(specs, rows):
        f = Path(spec.folder) / "summary.json"
        st = f.stat() if f.exists() else None
        parts.append([spec.folder, spec.config_hash, row.status, st.st_size if st else 0, st.st_mtime_ns if st else 0])
    text = json.dumps([parts, vary, [list(p) for p in pairs], headline, resamples, BOOTSTRAP_SEED], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def update_sweep_json(out: Path, points: list[Point], specs: list[RunSpec], rows: list[Row], vary, pairs,
                      headline, *, resamples: int) -> tuple[list[dict], bool]:
    """Write ``sweep.json`` unless the one there was made from exactly these runs (then
    its statistics are reused).  Returns (the per-point statistics, reused)."""
    digest = inputs_digest(specs, rows, vary, pairs, headline, resamples)
    try:
        old = store.read_json(out / SWEEP_FILE)
        if old.get("inputs_digest") == digest:
            return old["points"], True
    except (store.RunError, KeyError, AttributeError):
        pass
    st = statistics(points, rows, pairs, headline, resamples=resamples)
    store.write_json(out / SWEEP_FILE, {
        "experiment": str(specs[0].experiment), "seeds": sorted({s.seed for s in specs}),
        "vary": vary, "set": list(specs[0].overrides[:len(specs[0].overrides) - len(vary)]),
        "runs": len(specs), "runs_complete": sum(r.status == "complete" for r in rows),
        "bootstrap": {"resamples": resamples, "level": 0.95, "seed": BOOTSTRAP_SEED, "statistic": "median"},
        "headline": headline, "pairs": [f"{a}-{b}" for a, b in pairs], "inputs_digest": digest, "points": st})
    return st, False
