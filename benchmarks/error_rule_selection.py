"""How the error rule's constants were chosen: recorded acquisition and extinction phases
replayed through the circuit with other ``eta``, ``gain`` and ``decay``.

Run: ``python benchmarks/error_rule_selection.py RUN [RUN ...] [--try "ETA,GAIN,DECAY;..."]
[--extinction 240] [--out FILE.md]``, on runs of ``experiments/conditioning_extinction.toml``
and of ``experiments/conditioning_acquisition.toml`` (its ``training`` phase) with
``circuit=conditioning_error`` on seeds outside the battery's (20 and up).

Each run's recorded drives (:func:`snn_rat.backends.replay.recorded_drives`) are fed to
Brian2 open loop with the error rule's constants replaced on every error-rule synapse:

* ``acquisition`` (or ``training``; Pavlovian: ``avoid`` unbound, so the robot's path does not depend on the
  weights and the replay is the run the constants would have made, to the float32 rounding
  of the recorded rates): the red weight onto ``avoid`` at its end and its lowest value in
  the phase's last third (the end weight is what the test phase freezes; a rule whose
  weight dips far between bumps leaves the test to chance);
* ``extinction``'s first ``--extinction`` s, from the weights the replayed acquisition
  ended with: the red weight at its end, and the ticks in which ``avoid`` fired in the
  first and last third (``avoid`` acts in extinction, so the path here is the recorded one,
  made under the run's own constants, so it is only an estimate: a robot whose avoidance
  holds sees red less than the recorded one and unlearns more slowly, one that avoids less
  sees it more).

Prints, per constant set, the lowest weight in a last third over every run and the median
fade (last / first third) over the extinction runs, and the best set: of those whose
median fade is at most 1/2, the one whose lowest weight is the highest.  The open-loop fade
can be far too hopeful (a robot that still avoids sees the cue little): the extinction
design's own runs, closed loop, decide (``benchmarks/extinction_length.py --lengths 240``).  A measurement that
guided a choice, not a test; the battery's own runs are the result.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from report import Tee, check_new, run_name, sweeps_of, write_markdown  # noqa: E402


def with_constants(spec, eta: float, gain: float, decay: float):
    """``spec`` with every error-rule synapse's ``eta``, ``gain`` and ``decay`` replaced."""
    plastic = tuple(dataclasses.replace(p, eta=eta, gain=gain, decay=decay) if p.rule == "error" else p
                    for p in spec.plastic)
    return dataclasses.replace(spec, plastic=plastic)


def replay_run(run, spec, extinction_s: float) -> dict:
    """The replayed Pavlovian phase (``acquisition`` or ``training``) and, in a run that has
    one, the start of ``extinction`` (see the module's docstring)."""
    from snn_rat.backends import make_backend
    from snn_rat.backends.replay import recorded_drives, replay

    phases = run.summary.get("phases", {})
    first = "acquisition" if "acquisition" in phases else "training"
    if first not in phases:
        raise SystemExit(f"{run.path}: no phase 'acquisition' or 'training' in its summary.json")
    dt = run.config.get("experiment", {}).get("dt_s") or spec.dt_s
    period = float(run.config["robot"]["physics"]["control_period_s"])
    red = [p.pre for p in spec.plastic].index("color_red")
    acq = make_backend("brian2", spec, dt_s=dt, tick_period_s=period)
    _, w_acq = replay(acq, recorded_drives(run, first, spec, dt), period, True)
    out = {"phase": first, "acq_end": float(acq.plastic_weights()[red]),
           "acq_low": float(w_acq[len(w_acq) * 2 // 3:, red].min())}
    if "extinction" not in phases:
        return out
    n_ext = int(round(extinction_s / period))
    drives = recorded_drives(run, "extinction", spec, dt)
    if len(drives) < n_ext:
        raise SystemExit(f"{run.path}: its extinction phase has {len(drives)} ticks, fewer than "
                         f"{extinction_s:g} s ({n_ext})")
    ext = make_backend("brian2", spec, dt_s=dt, tick_period_s=period)
    spikes, _ = replay(ext, drives[:n_ext], period, True, acq.weights().copy())
    ticks = np.unique(np.floor(spikes.t[spikes.i == spec.index("avoid")] / period + 1e-9).astype(int))
    out.update(ext_end=float(ext.plastic_weights()[red]), first=int(np.sum(ticks < n_ext / 3)),
               last=int(np.sum(ticks >= 2 * n_ext / 3)))
    return out


def main(argv=None) -> int:
    from snn_rat.core.config import build
    from snn_rat.model.circuit import CircuitSpec
    from snn_rat.results.store import load_run

    ap = argparse.ArgumentParser(prog="python benchmarks/error_rule_selection.py",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--try", dest="tries", default="1e-4,6,0;1e-4,24,16;1e-4,24,24;1e-4,32,16;1e-4,48,32;1e-4,64,32;1e-4,64,48",
                    help="constant sets ETA,GAIN,DECAY separated by ';'")
    ap.add_argument("--extinction", type=float, default=240.0, help="s of extinction replayed (default 240)")
    ap.add_argument("--out", type=Path, help="also write what is printed to this Markdown file (must not exist)")
    args = ap.parse_args(argv)
    check_new(args.out)
    try:
        tries = [tuple(float(x) for x in t.split(",")) for t in args.tries.split(";")]
        assert all(len(t) == 3 for t in tries)
    except (ValueError, AssertionError):
        raise SystemExit(f"--try: expected ETA,GAIN,DECAY;ETA,GAIN,DECAY... (got {args.tries!r})")
    say = Tee()
    for line in sweeps_of(args.runs):
        say(line)
    say(f"the Pavlovian phase replayed (exact); extinction's first {args.extinction:g} s replayed open loop from "
        f"the replayed acquisition's end")
    say(f"{'eta':>7s} {'gain':>5s} {'decay':>5s}  {'run':<28s} {'red->avoid: end':>15s} {'low, last third':>15s} "
        f"{'ext end':>8s} {'avoid ticks first/last third':>29s}")
    runs = []
    for path in args.runs:
        run = load_run(path)
        runs.append((run_name(path), run, build(CircuitSpec, run.config["circuit"], str(run.path / "config.json"),
                                                "circuit")))
    scores = []
    for eta, gain, decay in tries:
        fades, lows = [], []
        for name, run, spec in runs:
            r = replay_run(run, with_constants(spec, eta, gain, decay), args.extinction)
            lows.append(r["acq_low"])
            ext = ""
            if "first" in r:
                fades.append(r["last"] / r["first"] if r["first"] else float("nan"))
                ext = f"{r['ext_end']:>8.3f} {r['first']:>22d}/{r['last']:<6d}"
            say(f"{eta:>7g} {gain:>5g} {decay:>5g}  {name:<28s} {r['acq_end']:>15.3f} {r['acq_low']:>15.3f} {ext}")
        fade = float(np.nanmedian(fades)) if fades else float("nan")
        scores.append((min(lows), fade, (eta, gain, decay)))
        say(f"{'':>20s}  lowest weight in a last third: {min(lows):.3f}; fade (last / first third), median: {fade:.2f}")
    ok = [sc for sc in scores if sc[1] <= 0.5]
    if ok:
        low, fade, (eta, gain, decay) = max(ok)
        say(f"\nof the sets whose median fade (open loop) is at most 1/2, the one whose weight stays highest through "
            f"the last third of the Pavlovian phase in every run: eta {eta:g}, gain {gain:g}, decay {decay:g} "
            f"(lowest {low:.3f}, fade {fade:.2f}); the open-loop fade is an estimate: check it in closed loop")
    else:
        say("\nno set tried has a median fade of at most 1/2")
    if args.out is not None:
        write_markdown(args.out, "The error rule's constants, tried on recorded phases", say.lines, speed=False)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
