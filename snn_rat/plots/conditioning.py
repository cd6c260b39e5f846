"""A conditioning design over its phases, per learning rule: the learned weights of the
cues (red and blue onto the conditioned neuron) along the run, and the avoidance rate of
each phase, each the median over the seeds with the band between the 25th and 75th
percentiles.  One figure per design (an experiment of ``experiments/conditioning_*.toml``,
and the instrumental variant of acquisition apart), a column per learning rule, from the
runs of the sweep folders given (read as the table reads them,
:func:`snn_rat.results.conditioning.collect`)::

    python -m snn_rat.plots.conditioning SWEEP_DIR [SWEEP_DIR ...] -o FOLDER

writes ``FOLDER/<design>.png`` (``<design>_instrumental.png`` for the variant).  The phases
are laid end to end in their order (robot time), each labelled; a grey span is a phase
with the bumpers in.  A phase's rate is its avoidance onsets per minute of scored time.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .common import save_figure  # noqa: E402

CUES = {"color_red": ("red", "tab:red"), "color_blue": ("blue", "tab:blue")}
GRID_S = 1.0   # the weights resampled every second of robot time


def _weights(run, label: str) -> tuple[np.ndarray, np.ndarray]:
    """One plastic weight along the whole run, phases end to end, every GRID_S."""
    ts, ws, t0 = [], [], 0.0
    for name in run.phases:
        ph = run.phase(name)
        grid = np.arange(0.0, run.summary["phases"][name]["duration_s"], GRID_S)
        idx = np.clip(np.searchsorted(ph.t, grid, side="right") - 1, 0, len(ph.t) - 1)
        ts.append(grid + t0)
        ws.append(ph.column("plastic_weights", label)[idx])
        t0 += run.summary["phases"][name]["duration_s"]
    return np.concatenate(ts), np.concatenate(ws)


def _band(ax, x, rows: np.ndarray, color: str, label: str) -> None:
    lo, med, hi = np.percentile(rows, [25, 50, 75], axis=0)
    ax.fill_between(x, lo, hi, color=color, alpha=0.25, lw=0)
    ax.plot(x, med, color=color, lw=1.4, label=label)


def _phase_spans(ax, run) -> list[tuple[str, float, float]]:
    spans, t0 = [], 0.0
    for name in run.phases:
        d = run.summary["phases"][name]["duration_s"]
        if run.phase_config(name).get("bumpers"):
            ax.axvspan(t0, t0 + d, color="0.9", lw=0)
        ax.axvline(t0, color="0.6", lw=0.5)
        spans.append((name, t0, t0 + d))
        t0 += d
    return spans


def draw(name: str, by_rule: dict[str, list], out: Path) -> Path:
    """The figure of one design: a column per rule (``{rule: [runs]}``), weights above,
    avoidance rates below; written to ``out/<name>.png``."""
    from ..results.conditioning import RULES, per_minute

    rules = [r for r in RULES if by_rule.get(r)]
    fig, axes = plt.subplots(2, len(rules), figsize=(6.2 * len(rules), 6.0), squeeze=False, sharex="col")
    for col, rule in enumerate(rules):
        rs = by_rule[rule]
        top, bottom = axes[0, col], axes[1, col]
        spans = _phase_spans(top, rs[0])
        _phase_spans(bottom, rs[0])
        labels = [str(x) for x in rs[0].phase(rs[0].phases[0])["plastic_labels"]]
        for neuron, (cue, color) in CUES.items():
            label = next((lab for lab in labels if lab.startswith(neuron + "->")), None)
            if label:
                x = _weights(rs[0], label)[0]
                _band(top, x, np.array([_weights(r, label)[1] for r in rs]), color, f"{cue} -> {label.split('->')[1]}")
        rates = np.array([[per_minute(r, n, "all") for n, _, _ in spans] for r in rs])
        mids = [(a + b) / 2 for _, a, b in spans]
        lo, med, hi = np.percentile(rates, [25, 50, 75], axis=0)
        bottom.errorbar(mids, med, yerr=[med - lo, hi - med], fmt="o", color="k", ms=4, capsize=3)
        for phase, a, b in spans:
            bottom.text((a + b) / 2, 1.0, phase, transform=bottom.get_xaxis_transform(), rotation=30,
                        ha="left", va="bottom", fontsize=7)
        top.set_title(f"{RULES[rule]} rule, circuit {rs[0].config['circuit']['name']} ({len(rs)} seeds)", fontsize=9)
        top.set_ylabel("weight onto the conditioned neuron")
        bottom.set_ylabel("avoidances / min (median, IQR)")
        bottom.set_xlabel("robot time (s), phases end to end")
        top.legend(fontsize=7, loc="upper right")
    fig.suptitle(f"{name}\ncue weights (median, IQR band) and avoidance rate per phase; grey: bumpers in",
                 fontsize=10)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    return save_figure(fig, out / f"{name}.png")


def main(argv=None) -> int:
    from ..results.store import RunError
    from ..results.conditioning import collect

    prog = "python -m snn_rat.plots.conditioning"
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    ap.add_argument("sweeps", nargs="+")
    ap.add_argument("-o", "--out", required=True, help="folder for the figures")
    args = ap.parse_args(argv)
    try:
        found = collect(args.sweeps)
        if not found:
            raise ValueError(f"{', '.join(args.sweeps)}: no complete run under runs/")
        designs: dict[str, dict] = {}
        for (experiment, instrumental, rule), runs in found.items():
            name = experiment + ("_instrumental" if instrumental else "")
            designs.setdefault(name, {})[rule] = [runs[s] for s in sorted(runs)]
        for name, by_rule in sorted(designs.items()):
            print(draw(name, by_rule, Path(args.out)))
    except (RunError, ValueError, KeyError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
