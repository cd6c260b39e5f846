"""The frozen trained circuit on SynSense Xylo's simulator driving the robot: a recorded
run's test phase run again in the closed loop with the ``xylo`` backend.

Run: ``python benchmarks/xylo_closed_loop.py RUN [RUN ...] [--phase test] [--out FILE.md]``
(the Xylo side environment first: ``python -m snn_rat.backends.xylo_env``).

For every run folder (a default-experiment run with Brian2): the experiment of the run
(its ``config.json``: experiment name and seed) with ``circuit_backend = "xylo"``
(:mod:`snn_rat.backends.xylo_loop`: the encoder's input neurons on the host, each control
period's spikes into a persistent ``XyloSim``, its motor spikes to the controller), the
phase started from the run's learned weights (the plastic weights of the phase's first
tick), and the same world and behaviour seeds as the recorded phase.  First, open loop,
the recorded drives of the phase through the same backend: the share of the recorded
sensor spikes its host-side input neurons reproduce (they must be Brian2's for the loop
to see the same encoder).  Printed: red-zone entries of the phase on Xylo, of the
recorded phase on Brian2, and of the recorded control phase (Brian2).  Acceptance
(issue 34): the phase's entries on Xylo at most 1/4 of control's.  A measurement, not a test.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np


def learned_weights(run, spec, phase: str) -> np.ndarray:
    """Every synapse's weight (spec order): the file's, the plastic ones at the phase's first tick."""
    w = np.array(spec.initial_weights(), dtype=float)
    ks = spec.plastic_indices()
    if ks:
        w[ks] = np.asarray(run.phase(phase).stream("plastic_weights"))[0]
    return w


def sensor_agreement(run, spec, phase: str, weights: np.ndarray, brian2: bool = False) -> tuple:
    """Open loop: the share of the recorded input-neuron spikes (neuron and step) that the
    ``xylo`` backend's host-side input neurons produce on the phase's recorded drives, the
    two counts, and (``brian2``) the share of the host's that Brian2's own replay of the
    same drives produces (the drives are rebuilt from float32 rates, so a crossing within
    that rounding of a step can move: a replay can differ from the recording, alike for both)."""
    from snn_rat.backends import make_backend
    from snn_rat.backends.replay import recorded_drives, replay
    from snn_rat.export.nir import roundtrip

    p = run.phase(phase)
    tick_s = float(np.asarray(p.t)[1] - np.asarray(p.t)[0])
    backend = make_backend("xylo", spec, tick_period_s=tick_s, graph=roundtrip(spec))
    spikes, _ = replay(backend, recorded_drives(run, phase, spec, backend.dt_s), tick_s, False, weights)
    inputs = set(int(k) for k in backend._inputs)
    dt = backend.dt_s

    def keyed(i, t):
        return {(int(a), int(round(b / dt))) for a, b in zip(i, t) if int(a) in inputs}

    ref = keyed(np.asarray(p["spike_i"]), np.asarray(p["spike_t"]))
    mine = keyed(spikes.i, spikes.t)
    out = (len(ref & mine) / max(len(ref), 1), len(ref), len(mine))
    if brian2:
        b2, _ = replay(make_backend("brian2", spec), recorded_drives(run, phase, spec, backend.dt_s), tick_s, False,
                       weights)
        out += (len(keyed(b2.i, b2.t) & mine) / max(len(mine), 1),)
    return out


def closed_loop(run_dir: str | Path, phase: str = "test") -> dict:
    from snn_rat.experiment import load_experiment
    from snn_rat.results.store import load_run
    from snn_rat.tasks.closed_loop.assemble import make_loop
    from snn_rat.tasks.closed_loop.metrics import phase_summary
    from snn_rat.tasks.closed_loop.phases import run_phase

    run = load_run(run_dir)
    cfg = run.config["experiment"]
    exp, _, _ = load_experiment(cfg["name"], ("circuit_backend=xylo",))
    seed = int(cfg["seed"])
    loop, files = make_loop(exp, seed)
    spec = files.circuit
    weights = learned_weights(run, spec, phase)
    share, n_ref, n_mine, b2_share = sensor_agreement(run, spec, phase, weights, brian2=True)
    ph = exp.phases[phase]
    t0 = time.perf_counter()
    try:
        rec = run_phase(loop, files, phase, ph, seed, learned=weights)
    finally:
        loop.close()
    wall = time.perf_counter() - t0
    mine = phase_summary(rec, files.arena, ph)
    summary = run.summary["phases"]
    names = list(spec.names)
    motor = int(np.sum(np.asarray(rec.spike_i) == names.index("motion")))
    return {"run": str(run_dir), "seed": seed, "phase": phase, "sensor_share": share, "sensor_ref": n_ref,
            "sensor_mine": n_mine, "sensor_brian2": b2_share, "xylo_entries": int(mine["red_zone_entries"]),
            "brian2_entries": int(summary[phase]["red_zone_entries"]),
            "control_entries": int(summary["control"]["red_zone_entries"]), "wall_s": wall,
            "robot_s": float(ph.duration_s), "motion_spikes": motor,
            "brian2_motion_spikes": int(np.sum(np.asarray(run.phase(phase)["spike_i"]) == names.index("motion")))}


def main(argv=None) -> int:
    from xylo_agreement import commit

    ap = argparse.ArgumentParser(prog="python benchmarks/xylo_closed_loop.py")
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--phase", default="test")
    ap.add_argument("--out", help="also write the table as Markdown here")
    args = ap.parse_args(argv)
    results = [closed_loop(r, args.phase) for r in args.runs]
    lines = [f"Made by `python benchmarks/xylo_closed_loop.py {' '.join(args.runs)} --phase {args.phase}` "
             f"at commit `{commit()}`.", "",
             f"| run | recorded sensor spikes reproduced (open loop; recorded / host) | host's spikes in Brian2's "
             f"replay of the same drives | {args.phase} entries, XyloSim in the loop | "
             f"{args.phase} entries, Brian2 (recorded) | control entries, Brian2 (recorded) | <= control / 4 | "
             "motion spikes, XyloSim / Brian2 | robot s | wall s |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {Path(r['run']).name} | {r['sensor_share']:.4f} ({r['sensor_ref']} / {r['sensor_mine']}) | "
                     f"{r['sensor_brian2']:.4f} | "
                     f"{r['xylo_entries']} | {r['brian2_entries']} | {r['control_entries']} | "
                     f"{'yes' if 4 * r['xylo_entries'] <= r['control_entries'] else 'no'} | "
                     f"{r['motion_spikes']} / {r['brian2_motion_spikes']} | {r['robot_s']:g} | "
                     f"{r['wall_s']:.0f} |")
    ok = all(4 * r["xylo_entries"] <= r["control_entries"] for r in results)
    lines += ["", f"Acceptance ({args.phase} red-zone entries on Xylo <= 1/4 of control's, every run): "
              f"{'met' if ok else 'NOT met'}."]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out:
        Path(args.out).write_text(text)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    raise SystemExit(main())
