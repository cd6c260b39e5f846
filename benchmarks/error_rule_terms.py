"""The error rule's three terms where it learns: at each pre spike of an error-rule synapse,
the target ``gain r``, the shared prediction ``y`` and the synapse's own ``decay w``.

Run: ``python benchmarks/error_rule_terms.py RUN [RUN ...] [--phases P,Q] [--pre color_red,color_blue]
[--out FILE.md]``, on runs of a circuit whose plastic synapses learn by the error rule
(``circuit=conditioning_error``).

The rule (:mod:`snn_rat.model.error_rule`) moves a weight at each pre spike by
``eta (gain r - y - decay w)``, with ``r`` the teacher's trace (``dr/dt = -r / tau_teacher``,
``r += 1`` per teacher spike) and ``y`` the post neuron's (``tau_post``, ``y += 1`` per post
spike).  From a run's recorded spikes this rebuilds both traces at every pre spike of the
phase as the numpy reference of the rule does (:func:`snn_rat.model.error_rule.error_traces`:
the teacher's spike in the same step counted first, the post's after, as the backends do)
and prints, per run, phase and synapse: the pre spikes, the means of ``gain r`` and
``y`` over them (the weight's net change over the phase is ``eta`` times the pre spikes
times the mean of ``gain r - y - decay w``, before clipping), and ``decay w`` at the phase's
start and end (``w`` from the recorded weights).  Then, per sweep, phase and synapse, the medians over the runs.

What it tells: ``y`` is the only part of the prediction one cue's learning leaves for
another (blocking needs it to meet the target), ``decay w`` the part each synapse keeps
to itself (extinction below the post's threshold needs it).  A measurement that explains a
result, not a test.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from report import Tee, check_new, run_name, sweeps_of, write_markdown  # noqa: E402


def terms(run, phase: str, spikes: dict, syn: dict) -> dict | None:
    """One error-rule synapse's terms over one phase's pre spikes (``spikes``: the phase's
    spike trains by neuron), or None if it has none; the traces as the reference rule
    reads them (:func:`snn_rat.model.error_rule.error_traces`)."""
    from snn_rat.model.error_rule import error_traces

    label = f"{syn['pre']}->{syn['post']}"
    w = run.phase(phase).column("plastic_weights", label)
    pre = spikes.get(syn["pre"], [])
    if len(pre) == 0 or len(w) == 0:
        return None
    _, r, y = error_traces(pre, spikes.get(syn["teacher"], []), spikes.get(syn["post"], []),
                           syn["tau_teacher_s"], syn["tau_post_s"])
    return {"pre": int(len(pre)), "target": float(np.mean(syn["gain"] * r)), "y": float(np.mean(y)),
            "own0": float(syn["decay"] * w[0]), "own1": float(syn["decay"] * w[-1])}


def main(argv=None) -> int:
    from snn_rat.results.store import load_run

    ap = argparse.ArgumentParser(prog="python benchmarks/error_rule_terms.py", description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--phases", help="phases to read, comma-separated (default: every phase of each run)")
    ap.add_argument("--pre", default="color_red,color_blue", help="the error synapses' pre neurons to read")
    ap.add_argument("--out", type=Path, help="also write what is printed to this Markdown file (must not exist)")
    ap.add_argument("--title", default="The error rule's terms at its pre spikes")
    args = ap.parse_args(argv)
    check_new(args.out)
    wanted = set(args.pre.split(","))
    say = Tee()
    for line in sweeps_of(args.runs):
        say(line)
    head = f"{'run':<40s} {'phase':<20s} {'synapse':<18s} {'pre':>5s} {'gain r':>8s} {'y':>7s} {'decay w':>15s}"
    say("means over each phase's pre spikes; decay w at the phase's start -> end\n" + head)
    pooled = defaultdict(list)
    for path in args.runs:
        run = load_run(path)
        syns = [p for p in run.config["circuit"].get("plastic", []) if p.get("rule") == "error" and p["pre"] in wanted]
        if not syns:
            sys.exit(f"{path}: no error-rule synapse from {sorted(wanted)} in its circuit (circuit=conditioning_error?)")
        for phase in args.phases.split(",") if args.phases else run.phases:
            spikes = run.spikes(phase)
            for syn in syns:
                t = terms(run, phase, spikes, syn)
                if t is None:
                    continue
                label = f"{syn['pre']}->{syn['post']}"
                pooled[(Path(path).parents[2].name, phase, label)].append(t)
                say(f"{run_name(path):<40s} {phase:<20s} {label:<18s} {t['pre']:>5d} {t['target']:>8.1f} "
                    f"{t['y']:>7.1f} {t['own0']:>6.1f} -> {t['own1']:<6.1f}")
    say("\nmedians over the runs\n" + head.replace("run", "sweep", 1))
    for (sweep, phase, label), ts in pooled.items():
        m = {k: float(np.median([t[k] for t in ts])) for k in ts[0]}
        say(f"{sweep:<40s} {phase:<20s} {label:<18s} {m['pre']:>5.0f} {m['target']:>8.1f} {m['y']:>7.1f} "
            f"{m['own0']:>6.1f} -> {m['own1']:<6.1f}")
    if args.out is not None:
        write_markdown(args.out, args.title, say.lines, speed=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
