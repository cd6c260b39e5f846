"""Figures over a sweep's runs (closed-loop experiments): how learning is acquired, and
every headline outcome per grid point with its seeds, median and interval."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .common import save_figure  # noqa: E402

CONTACT_BIN_S = 60.0


def _learning_phase(run) -> str | None:
    for name, p in run.config.get("experiment", {}).get("phases", {}).items():
        if p.get("plasticity"):
            return name
    return None


def acquisition_traces(folders: list[Path]) -> dict:
    """From complete closed-loop runs: bumper contacts per minute in 1-min bins of the
    first phase that learns (``contacts``, seeds x bins), and its first plastic weight on
    the tick clock (``weights``, seeds x ticks; ``t`` s); runs of another length are
    cut to the shortest."""
    from ..analysis.behaviour import onsets
    from ..results.store import load_run

    contacts, weights, t, label, edges = [], [], None, "", None
    for folder in folders:
        run = load_run(folder)
        name = _learning_phase(run)
        if name is None or name not in run.phases:
            continue
        ph = run.phase(name)
        tt = ph.t
        period = float(tt[1] - tt[0]) if len(tt) > 1 else 0.05
        duration = len(tt) * period
        edges = np.arange(0.0, duration + 1e-9, CONTACT_BIN_S)
        if edges[-1] < duration - 1e-9:      # a last, shorter bin
            edges = np.append(edges, duration)
        k = onsets(ph.stream("bumper_contact"))
        n, _ = np.histogram(tt[k], bins=edges)
        contacts.append(n / (np.diff(edges) / 60.0))
        w = ph.stream("plastic_weights")
        if w.ndim == 2 and w.shape[1]:
            weights.append(w[:, 0])
            label = str(ph["plastic_labels"][0])
        t = tt if t is None or len(tt) < len(t) else t
    out = {"contacts": None, "weights": None, "t": t, "label": label, "edges_s": edges}
    if contacts:
        m = min(len(c) for c in contacts)
        out["contacts"] = np.array([c[:m] for c in contacts])
        out["edges_s"] = edges[:m + 1]
    if weights:
        m = min(len(w) for w in weights)
        out["weights"] = np.array([w[:m] for w in weights])
        out["t"] = t[:m]
    return out


def _colors(n: int):
    cmap = plt.get_cmap("viridis" if n > 3 else "tab10")
    return [cmap(i / max(1, n - 1)) if n > 3 else cmap(i) for i in range(n)]


def plot_acquisition(points, traces: dict) -> plt.Figure:
    """Left: bumper contacts per minute over training, median and 95% bootstrap CI across
    seeds; right: the plastic weight, median and interquartile band; one colour per point."""
    from ..analysis.stats import bootstrap_ci
    from ..core.seeding import rng as stream

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.2))
    for p, color in zip(points, _colors(len(points))):
        tr = traces.get(p.index)
        if not tr:
            continue
        c = tr["contacts"]
        if c is not None and c.size:
            e = tr["edges_s"] / 60.0
            x = (e[:-1] + e[1:]) / 2
            med = np.median(c, axis=0)
            ci = np.array([bootstrap_ci(c[:, j], stream(0, f"sweep/acquisition/{p.label}/{j}")) for j in range(c.shape[1])])
            a1.plot(x, med, "o-", color=color, label=f"{p.label} (n = {c.shape[0]})")
            a1.fill_between(x, ci[:, 0], ci[:, 1], color=color, alpha=0.2, lw=0)
        w = tr["weights"]
        if w is not None and w.size:
            t = tr["t"] / 60.0
            q1, med, q3 = np.percentile(w, [25, 50, 75], axis=0)
            a2.plot(t, med, color=color, label=p.label)
            a2.fill_between(t, q1, q3, color=color, alpha=0.2, lw=0)
            a2.set_ylabel(f"weight {tr['label']}")
    a1.set_xlabel("training time (min)")
    a1.set_ylabel("bumper contacts per minute")
    a1.set_title("Acquisition: contacts per 1-min bin (median, 95% CI)")
    a1.set_ylim(bottom=0)
    a1.legend(fontsize=8)
    a2.set_xlabel("training time (min)")
    a2.set_title("Plastic weight (median, interquartile range)")
    a2.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_outcomes(points, rows, stats, keys: list[str]) -> plt.Figure:
    """One panel per outcome: each seed a dot, the median a bar with its 95% CI."""
    keys = [k for k in keys if any(k in st["outcomes"] for st in stats)]
    n = max(1, len(keys))
    cols = min(4, n)
    nrows = math.ceil(n / cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(3.6 * cols, 3.2 * nrows), squeeze=False)
    colors = _colors(len(points))
    for ax, k in zip(axes.ravel(), keys):
        for p, st, color in zip(points, stats, colors):
            vals = np.array([float(r.values[k]) for r in rows
                             if r.spec.point == p.index and r.status == "complete" and k in r.values])
            vals = vals[np.isfinite(vals)]
            if vals.size:
                off = np.linspace(-0.18, 0.18, vals.size) if vals.size > 1 else np.zeros(1)
                ax.plot(p.index + off, vals, ".", color=color, alpha=0.6, ms=6)
            o = st["outcomes"].get(k)
            if o and o["n"]:
                ax.errorbar([p.index + 0.3], [o["median"]], yerr=[[o["median"] - o["ci_low"]], [o["ci_high"] - o["median"]]],
                            fmt="s", color="k", ms=5, capsize=3)
        ax.set_xticks([p.index for p in points])
        ax.set_xticklabels([p.label for p in points], rotation=20 if len(points) > 1 else 0, fontsize=8)
        ax.set_title(k.replace("phases.", ""), fontsize=9)
    for ax in axes.ravel()[len(keys):]:
        ax.axis("off")
    fig.suptitle("Outcomes per grid point: seeds (dots), median and 95% bootstrap CI (black)")
    fig.tight_layout()
    return fig


def save_sweep_figures(out: Path, points, rows, stats, headline: list[str]) -> list[Path]:
    """``out/figures/acquisition.png`` and ``out/figures/outcomes.png``."""
    folder = Path(out) / "figures"
    folder.mkdir(exist_ok=True)
    traces = {}
    for p in points:
        done = [Path(r.spec.folder) for r in sorted(rows, key=lambda r: r.spec.seed)
                if r.spec.point == p.index and r.status == "complete"]
        traces[p.index] = acquisition_traces(done)
    return [save_figure(plot_acquisition(points, traces), folder / "acquisition.png"),
            save_figure(plot_outcomes(points, rows, stats, headline), folder / "outcomes.png")]
