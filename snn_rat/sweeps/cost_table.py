"""The cost report's table in a sweep's result file (:mod:`.markdown`): per phase, the
median of each metric of ``phases.<name>.cost`` (:mod:`snn_rat.analysis.cost`) over a
point's complete runs and their range."""

from __future__ import annotations


def number(v) -> str:
    """4 significant digits, ``-`` for none or NaN (as :func:`.markdown.number`)."""
    import math

    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{v:.4g}"


#: the cost report's metrics a result file shows (``phases.<name>.cost.<metric>``), with
#: their units; the spikes of every population and the energy of every chip follow
COST_METRICS = (("footprint_bytes.total", "footprint (B, the run's format)"),
                ("footprint_float32_bytes", "footprint at float32 (B)"),
                ("connection_sparsity", "connection sparsity"),
                ("activation_sparsity", "activation sparsity"),
                ("activation_sparsity_with_inputs", "activation sparsity with the inputs"),
                ("dense_per_s", "dense SynOps/s"),
                ("effective_acs_per_s", "effective ACs/s"),
                ("effective_macs_per_s", "effective MACs/s"),
                ("synops.effective_acs", "effective ACs (phase)"))


def cost_lines(result_rows: list[dict], point: dict) -> list[str]:
    """A point's table of the cost report per phase: median [smallest, largest] over its
    complete runs (``point`` from ``sweep.json``, ``result_rows`` the rows of
    ``results.csv``); nothing when its summaries hold no cost report."""
    keys = [k for k in point["outcomes"] if ".cost." in k]
    if not keys:
        return []
    phases = list(dict.fromkeys(k.split(".")[1] for k in keys))
    rows = [r for r in result_rows if r.get("label") == point["label"] and r.get("status") == "complete"]
    metrics = list(COST_METRICS)
    tails = sorted({k.split(".cost.", 1)[1] for k in keys})
    metrics += [(t, f"{t.split('.')[1]} spikes") for t in tails if t.startswith("spikes.")]
    metrics += [(t, f"{t.split('.')[1]} synaptic energy (µW)") for t in tails
                if t.startswith("energy.") and t.endswith(".synaptic_W")]

    def cell(phase, metric):
        key = f"phases.{phase}.cost.{metric}"
        o = point["outcomes"].get(key)
        vals = []
        for r in rows:
            try:
                vals.append(float(r[key]))
            except (KeyError, TypeError, ValueError):
                continue
        if o is None or not vals:
            return "-"
        scale = 1e6 if metric.endswith("_W") else 1.0
        return f"{number(o['median'] * scale)} [{number(min(vals) * scale)}, {number(max(vals) * scale)}]"

    lines = ["### Cost per phase (NeuroBench's metrics, `snn_rat.analysis.cost`)", "",
             "Median [smallest, largest] over the complete runs; per second of robot time; energy: effective ACs "
             "times the chip's energy per synaptic event (`snn_rat/analysis/chips.py`), without I/O, routing, "
             "static power or the host.", "",
             "| metric | " + " | ".join(phases) + " |", "|---|" + "---|" * len(phases)]
    for metric, label in metrics:
        lines.append(f"| {label} | " + " | ".join(cell(ph, metric) for ph in phases) + " |")
    return lines + [""]
