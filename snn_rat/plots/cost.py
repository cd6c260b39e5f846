"""What a closed-loop run's circuit costs on a chip, over robot time (``cost.png``)::

    python -m snn_rat.plots.cost RUN [-o FILE]

writes ``FILE`` (default ``RUN/figures/cost.png``); ``snn-rat run`` draws it with the run's
other figures.  Above: effective synaptic operations (accumulates, ACs, NeuroBench's
effective SynOps) per second of robot time in 1 s bins, by the population of the neuron
whose spike causes them, the phases laid end to end, each phase's mean over all
populations and the dense SynOps per second for scale.  Below: the energy estimate per
chip of each phase as bars, in watts (effective ACs/s times each chip's cited energy per
synaptic event, :data:`snn_rat.analysis.chips.ENERGY`; it leaves out I/O, spike routing,
static power and the host).  Every number is recomputed from the run folder's arrays by
:mod:`snn_rat.analysis.cost` and :mod:`snn_rat.analysis.cost_series`, so it equals the
``phases.<name>.cost`` of the run's ``summary.json``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..analysis.chips import ENERGY  # noqa: E402
from ..analysis.cost import CostError, phase_inputs, run_cost  # noqa: E402
from ..analysis.cost_series import acs_by_population  # noqa: E402
from ..core.config import build  # noqa: E402
from ..model.circuit import CircuitSpec  # noqa: E402
from ..results.store import Run  # noqa: E402
from .common import save_figure  # noqa: E402

BIN_S = 1.0
POP_COLORS = {"grid": "tab:green", "vibration": "darkorange", "color": "tab:red", "place": "tab:blue",
              "motion": "k"}
CHIP_COLORS = ("tab:purple", "tab:olive", "tab:cyan", "tab:brown")
#: (factor, prefix) for the power axis: the largest prefix below the largest bar
PREFIXES = ((1e-12, "p"), (1e-9, "n"), (1e-6, "µ"), (1e-3, "m"), (1.0, ""))


def has_cost(run: Run) -> bool:
    """Whether every phase of ``run`` (those it has arrays of) has a cost report in
    ``summary.json`` (a phase of fewer than two ticks has an empty one: no duration)."""
    phases = (run.summary or {}).get("phases", {})
    return bool(run.phases) and all(phases.get(p, {}).get("cost") for p in run.phases)


def power_unit(largest_w: float) -> tuple[float, str]:
    """``(factor, prefix)`` of :data:`PREFIXES` for an axis whose largest value is
    ``largest_w`` watts: the largest factor not above it (picowatts at the least)."""
    chosen = PREFIXES[0]
    for factor, prefix in PREFIXES:
        if largest_w >= factor:
            chosen = (factor, prefix)
    return chosen


def plot_synops(run: Run, cost: dict, ax) -> dict[str, tuple[float, float]]:
    """Effective ACs/s over robot time by presynaptic population on ``ax`` (log scale),
    phases end to end; returns each phase's ``(start, end)`` in s."""
    spec = build(CircuitSpec, run.config["circuit"], str(run.path / "config.json"), "circuit")
    spans, t0 = {}, 0.0
    for k, (ph, c) in enumerate(cost["phases"].items()):
        start, width, series = acs_by_population(spec, **phase_inputs(run.path, spec, ph), bin_s=BIN_S)
        edges = np.append(start, start[-1] + width[-1]) + t0
        # the population with the most operations first, so the rarer ones are drawn over it
        for pop, rate in sorted(series.items(), key=lambda kv: -float(np.sum(kv[1] * width))):
            ax.stairs(np.where(rate > 0, rate, np.nan), edges, color=POP_COLORS.get(pop), lw=1.0,
                      label=f"from {pop} spikes" if k == 0 else None)
        ax.hlines(c["effective_acs_per_s"], edges[0], edges[-1], colors="k", linestyles="--", lw=1.2,
                  label="phase mean, all populations" if k == 0 else None)
        ax.hlines(c["dense_per_s"], edges[0], edges[-1], colors="0.55", linestyles=":", lw=1.2,
                  label="dense SynOps/s (every weight, every step)" if k == 0 else None)
        spans[ph] = (t0, float(edges[-1]))
        t0 = float(edges[-1])
    silent = [p for p in spec.populations() if p not in series]
    ax.set_yscale("log")
    ax.set_ylim(0.5, None)
    for ph, (a, b) in spans.items():
        ax.axvline(a, color="0.5", lw=0.6)
        ax.text((a + b) / 2, 1.01, ph, transform=ax.get_xaxis_transform(), ha="center", va="bottom", fontsize=9)
    ax.set_xlim(0.0, t0)
    ax.set_xlabel("robot time (s), phases end to end")
    ax.set_ylabel(f"effective ACs per s ({BIN_S:g} s bins)")
    note = f"\n({', '.join(silent)}: no synapse leaves them)" if silent else ""
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0),
              title=f"by presynaptic population{note}\n(a bin without any: below the log axis)",
              title_fontsize=7, alignment="left")
    return spans


def plot_energy(cost: dict, ax) -> dict[tuple[str, str], float]:
    """Each phase's estimated power per chip as grouped bars on ``ax``; returns the watts
    of each ``(phase, chip)`` bar."""
    phases = list(cost["phases"])
    chips = list(next(iter(cost["phases"].values()))["energy"])
    values = {(ph, ch): cost["phases"][ph]["energy"][ch]["total_W"] for ph in phases for ch in chips}
    factor, prefix = power_unit(max(values.values(), default=0.0))
    width = 0.8 / max(1, len(chips))
    for j, ch in enumerate(chips):
        x = np.arange(len(phases)) + (j - (len(chips) - 1) / 2) * width
        h = [values[(ph, ch)] / factor for ph in phases]
        pj = ENERGY[ch]["synaptic_event_J"] * 1e12
        bars = ax.bar(x, h, width * 0.92, color=CHIP_COLORS[j % len(CHIP_COLORS)],
                      label=f"{ch}: {pj:g} pJ per synaptic event", gid=f"energy:{ch}")
        ax.bar_label(bars, fmt="%.3g", fontsize=7, padding=1)
    ax.set_xticks(np.arange(len(phases)), phases)
    ax.set_ylabel(f"estimated power ({prefix}W)")
    ax.set_xlabel("phase")
    ax.margins(y=0.15)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), title="chip (energy figure cited)",
              title_fontsize=7, alignment="left")
    ax.set_title("Estimated power per chip, phase mean: effective ACs/s × energy per synaptic event "
                 "(leaves out neuron updates, I/O, spike routing, static power and the host)", fontsize=8)
    return values


def plot_cost(run: Run, fig=None):
    """The two panels of ``cost.png`` for a saved closed-loop run; returns the figure."""
    cost = run_cost(run.path, phases=run.phases)
    fig = fig or plt.figure(figsize=(12.0, 7.5))
    top, bottom = fig.subplots(2, 1, gridspec_kw={"height_ratios": [1.6, 1.0]})
    plot_synops(run, cost, top)
    plot_energy(cost, bottom)
    exp = run.config.get("experiment", {})
    fig.suptitle(f"Cost on a chip of run {run.path.name} ({exp.get('name', run.kind)}, seed {run.info.get('seed')}, "
                 f"circuit {cost['circuit']}): effective synaptic operations over time and power per chip",
                 fontsize=10)
    fig.tight_layout()
    return fig


def draw(run_dir: str | Path, out: str | Path | None = None) -> Path:
    """Write ``cost.png`` of the run folder ``run_dir`` to ``out`` (default
    ``run_dir/figures/cost.png``); returns the path."""
    from ..results.store import load_run

    run = load_run(run_dir)
    out = Path(out) if out else run.path / "figures" / "cost.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    return save_figure(plot_cost(run), out)


def main(argv=None) -> int:
    prog = "python -m snn_rat.plots.cost"
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    ap.add_argument("run", help="a saved closed-loop run folder")
    ap.add_argument("-o", "--out", help="the PNG to write (default: RUN/figures/cost.png)")
    args = ap.parse_args(argv)
    try:
        print(draw(args.run, args.out))
    except (CostError, ValueError, KeyError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
