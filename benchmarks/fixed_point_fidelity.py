"""How closely the fixed_point backend follows Brian2 on recorded closed-loop inputs.

Run: ``python benchmarks/fixed_point_fidelity.py RUN [RUN ...] [--phases training,test]
[--set fixed_point.KEY=V ...] [--out FILE.md]``.

For every run folder and phase, the recorded drives (:mod:`snn_rat.backends.replay`) go
open loop through Brian2 and through the fixed_point backend (the wide format,
:data:`~snn_rat.backends.fixed_point.WIDE`, unless ``--set`` says otherwise), with
plasticity as the phase had it and the weights it started from; it prints, per phase and
pooled over the runs, the motion neuron's spike counts, the share of Brian2's motion spikes
that the integer circuit has within 1 ms and at the same step, and the plastic weight at
the end.  ``--out`` also writes these numbers as a Markdown table, headed by the command
and the commit it was made at.  A measurement, not a test.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from snn_rat.backends import make_backend
from snn_rat.backends.fixed_point import WIDE
from snn_rat.backends.replay import agreement, recorded_drives, replay
from snn_rat.core.config import apply_overrides, build, to_dict
from snn_rat.export.nir import roundtrip, run_snapshot
from snn_rat.model.circuit import CircuitSpec
from snn_rat.results.store import load_run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="closed-loop run folders (Brian2 runs)")
    ap.add_argument("--phases", default="training,test")
    ap.add_argument("--set", action="append", default=[], metavar="fixed_point.KEY=VALUE")
    ap.add_argument("--out", help="also write the table to this Markdown file, headed by the command and commit")
    args = ap.parse_args()
    from snn_rat.backends.fixed_point import FixedPointFormat

    data = apply_overrides(to_dict(WIDE), tuple(args.set), "fixed_point", "the wide format")
    fmt = build(FixedPointFormat, data, "--set", "fixed_point")
    print(f"fixed_point format: {fmt}")
    pooled: dict[str, list] = {}
    rows: list[str] = []
    for path in args.runs:
        run = load_run(path)
        spec = build(CircuitSpec, run.config["circuit"], str(run.path / "config.json"), "circuit")
        motion = spec.index("motion")
        for phase in args.phases.split(","):
            cfg = run.phase_config(phase)
            weights = None
            if cfg.get("weight") == "learned":  # the plastic weights the phase started from
                weights = run_snapshot(run, "start")[1]
                weights[spec.plastic_indices()] = run.phase(phase).stream("plastic_weights")[0]
            dt = run.config.get("experiment", {}).get("dt_s") or spec.dt_s
            period = float(run.config["robot"]["physics"]["control_period_s"])
            drives = recorded_drives(run, phase, spec, dt)
            learning = bool(cfg.get("plasticity"))
            ref, w_ref = replay(make_backend("brian2", spec, dt_s=dt, tick_period_s=period), drives, period,
                                learning, weights)
            chip = make_backend("fixed_point", spec, graph=roundtrip(spec), fmt=fmt, seed=0, dt_s=dt,
                                tick_period_s=period)
            out, w_out = replay(chip, drives, period, learning, weights)
            a = agreement(ref, out, motion, "motion", dt, 1e-3)
            pooled.setdefault(phase, []).append(a)
            w_txt = f"  weight {w_ref[-1, 0]:.4f} vs {w_out[-1, 0]:.4f}" if len(w_ref) and w_ref.shape[1] else ""
            print(f"{path}  {phase:<9s} motion {a.n_reference:4d} vs {a.n_other:4d} ({a.count_error:+.1%}), "
                  f"within 1 ms {a.within:.1%}, same step {a.identical:.1%}{w_txt}")
            w_md = (f"{w_ref[-1, 0]:.4f} / {w_out[-1, 0]:.4f}" if learning else "(frozen)") \
                if len(w_ref) and w_ref.shape[1] else "-"
            rows.append(f"| `{path}` | {phase} | {a.n_reference} / {a.n_other} ({a.count_error:+.1%}) | "
                        f"{a.within:.1%} | {a.identical:.1%} | {w_md} |")
    for phase, agreements in pooled.items():
        n_ref = sum(r.n_reference for r in agreements)
        n_out = sum(r.n_other for r in agreements)
        within = sum(r.within * r.n_reference for r in agreements) / max(n_ref, 1)
        same = sum(r.identical * r.n_reference for r in agreements) / max(n_ref, 1)
        low = min(r.within for r in agreements)
        print(f"pooled {phase:<9s} motion {n_ref} vs {n_out} ({(n_out - n_ref) / max(n_ref, 1):+.1%}), "
              f"within 1 ms {within:.1%}, same step {same:.1%} (min over runs {low:.1%})")
        shares = (f"{within:.1%} (lowest run {low:.1%}) | {same:.1%}" if n_ref else "- | -")   # none to match
        rows.append(f"| pooled over {len(agreements)} runs | {phase} | {n_ref} / {n_out} "
                    f"({(n_out - n_ref) / max(n_ref, 1):+.1%}) | {shares} | |")
    if args.out:
        write_markdown(Path(args.out), fmt, rows)


def write_markdown(out: Path, fmt, rows: list[str]) -> None:
    """The table of every run, phase and pooled phase, headed by the command line and the
    commit it was made at."""
    root = Path(__file__).resolve().parent.parent
    commit = subprocess.run(["git", "-C", str(root), "describe", "--always", "--dirty"], capture_output=True,
                            text=True).stdout.strip() or "unknown"
    command = "python benchmarks/fixed_point_fidelity.py " + " ".join(sys.argv[1:])
    out.write_text(
        "# The fixed_point backend against Brian2 on recorded closed-loop inputs\n\n"
        f"Written by `{command}` at commit `{commit}` (regenerate it with the same command, from the same run "
        "folders). Each phase's recorded drives replayed open loop through Brian2 and through the integer "
        "circuit, plasticity as the phase had it, from the weights it started from: the motion neuron's spikes "
        "(Brian2 / integer, the count's error), the share of Brian2's motion spikes the integer circuit has "
        "within 1 ms and at the same step, and the plastic weight at the end (Brian2 / integer).\n\n"
        f"Format: `{fmt}`\n\n"
        "| run | phase | motion spikes Brian2 / integer | within 1 ms | same step | learned weight |\n"
        "|---|---|---|---|---|---|\n" + "\n".join(rows) + "\n", encoding="utf-8")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
