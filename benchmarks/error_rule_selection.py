"""How the error rule's constants were chosen: recorded acquisition and extinction phases
replayed through the circuit with other ``eta``, ``gain`` and ``decay``.

Run: ``python benchmarks/error_rule_selection.py RUN [RUN ...] [--try "ETA,GAIN,DECAY;..."]
[--extinction 240] [--out FILE.md]``, on runs of ``experiments/conditioning_extinction.toml``
with ``circuit=conditioning_error`` on seeds outside the battery's (20-22).

Each run's recorded drives (:func:`snn_rat.backends.replay.recorded_drives`) are fed to
Brian2 open loop with the error rule's constants replaced on every error-rule synapse:

* ``acquisition`` (Pavlovian: ``avoid`` unbound, so the robot's path does not depend on the
  weights and the replay is the run the constants would have made, to the float32 rounding
  of the recorded rates): the red weight onto ``avoid`` at its end and its lowest value in
  the phase's last third (the end weight is what the test phase freezes; a rule whose
  weight dips far between bumps leaves the test to chance);
* ``extinction``'s first ``--extinction`` s, from the weights the replayed acquisition
  ended with: the red weight at its end, and the ticks in which ``avoid`` fired in the
  first and last third (``avoid`` acts in extinction, so the path here is the recorded one,
  made under the run's own constants: a robot that avoided less would see red more often
  and unlearn faster, so this is a lower bound on the fade).

A measurement that guided a choice, not a test; the battery's own runs are the result.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from report import Tee, check_new, sweeps_of, write_markdown  # noqa: E402


def with_constants(spec, eta: float, gain: float, decay: float):
    """``spec`` with every error-rule synapse's ``eta``, ``gain`` and ``decay`` replaced."""
    plastic = tuple(dataclasses.replace(p, eta=eta, gain=gain, decay=decay) if p.rule == "error" else p
                    for p in spec.plastic)
    return dataclasses.replace(spec, plastic=plastic)


def replay_pair(run, spec, extinction_s: float) -> dict:
    """The replayed acquisition and the start of extinction (see the module's docstring)."""
    from snn_rat.backends import make_backend
    from snn_rat.backends.replay import recorded_drives, replay

    dt = run.config.get("experiment", {}).get("dt_s") or spec.dt_s
    period = float(run.config["robot"]["physics"]["control_period_s"])
    acq = make_backend("brian2", spec, dt_s=dt, tick_period_s=period)
    _, w_acq = replay(acq, recorded_drives(run, "acquisition", spec, dt), period, True)
    n_ext = int(round(extinction_s / period))
    drives = recorded_drives(run, "extinction", spec, dt)
    if len(drives) < n_ext:
        raise SystemExit(f"{run.path}: its extinction phase has {len(drives)} ticks, fewer than "
                         f"{extinction_s:g} s ({n_ext})")
    ext = make_backend("brian2", spec, dt_s=dt, tick_period_s=period)
    spikes, w_ext = replay(ext, drives[:n_ext], period, True, acq.weights().copy())
    ticks = np.unique(np.floor(spikes.t[spikes.i == spec.index("avoid")] / period + 1e-9).astype(int))
    red = [p.pre for p in spec.plastic].index("color_red")
    return {"acq_end": float(acq.plastic_weights()[red]),
            "acq_low": float(w_acq[len(w_acq) * 2 // 3:, red].min()),
            "ext_end": float(ext.plastic_weights()[red]),
            "first": int(np.sum(ticks < n_ext / 3)), "last": int(np.sum(ticks >= 2 * n_ext / 3))}


def main(argv=None) -> int:
    from snn_rat.core.config import build
    from snn_rat.model.circuit import CircuitSpec
    from snn_rat.results.store import load_run

    ap = argparse.ArgumentParser(prog="python benchmarks/error_rule_selection.py",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--try", dest="tries", default="1e-4,6,0;1e-4,16,16;1e-4,20,20;1e-4,24,24;2e-4,16,16",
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
    say(f"acquisition replayed (Pavlovian: exact); extinction's first {args.extinction:g} s replayed open loop "
        f"from the replayed acquisition's end")
    say(f"{'eta':>7s} {'gain':>5s} {'decay':>5s}  {'run':<8s} {'red->avoid: acq end':>19s} {'low, last third':>15s} "
        f"{'ext end':>8s} {'avoid ticks first/last third':>29s}")
    for eta, gain, decay in tries:
        fades = []
        for path in args.runs:
            run = load_run(path)
            spec = build(CircuitSpec, run.config["circuit"], str(run.path / "config.json"), "circuit")
            r = replay_pair(run, with_constants(spec, eta, gain, decay), args.extinction)
            fades.append(r["last"] / r["first"] if r["first"] else float("nan"))
            say(f"{eta:>7g} {gain:>5g} {decay:>5g}  {Path(path).name:<8s} {r['acq_end']:>19.3f} {r['acq_low']:>15.3f} "
                f"{r['ext_end']:>8.3f} {r['first']:>22d}/{r['last']:<6d}")
        say(f"{'':>20s}  fade (last / first third), median over the runs: {np.nanmedian(fades):.2f}")
    if args.out is not None:
        write_markdown(args.out, "The error rule's constants, tried on recorded phases", say.lines, speed=False)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
