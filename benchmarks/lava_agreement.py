"""The ``loihi2`` preset against Lava's Loihi 2 fixed-point simulation, and both against
Brian2, on the recorded sensor spikes of closed-loop runs, learning included.

Run: ``python benchmarks/lava_agreement.py RUN [RUN ...] [--phase training] [--seconds S]``
(the Lava side environment first: ``python -m snn_rat.backends.lava_env``).

For every run folder: the circuit of its ``circuit.nir`` mapped to Lava processes
(:func:`snn_rat.backends.loihi2.map_circuit`); the sensor neurons' recorded spikes of the
phase played in, from rest, through Lava (:mod:`snn_rat.backends.lava_bridge`, in the side
environment) and through the preset (:func:`snn_rat.backends.loihi2.replay`). Printed:
per neuron the spike counts, the share of Lava's spikes the preset has at the same step,
and of Brian2's (the run's own spikes) that Lava has within 0 / 1 / 2 ms; the plastic
weight's integer trajectory (steps where preset and Lava differ, the largest difference
in weight steps) and, at every control tick, Lava's weight beside the run's. A measurement,
not a test.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def main() -> None:
    import nir

    from snn_rat.backends.fixed_point import parse_nir
    import tempfile

    from snn_rat.backends.lava_env import phase_inputs, run_bridge
    from snn_rat.export.nir import write_phase_circuit
    from snn_rat.backends.loihi2 import input_raster, map_circuit, replay
    from snn_rat.backends.replay import matched_share
    from snn_rat.results.store import load_run

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="closed-loop run folders (Brian2 runs)")
    ap.add_argument("--phase", default="training")
    ap.add_argument("--seconds", type=float, default=None, help="only the phase's first S seconds")
    ap.add_argument("--json", default=None, help="also write the numbers to this file")
    args = ap.parse_args()
    table = []
    tmpdir = tempfile.TemporaryDirectory(prefix="lava_agreement_")
    tmp = Path(tmpdir.name)
    for n_run, path in enumerate(args.runs):
        run = load_run(path)
        nir_path = write_phase_circuit(run, args.phase, tmp / f"circuit_{n_run}.nir")
        nir_circuit = parse_nir(nir.read(str(nir_path)))
        circuit = map_circuit(nir_circuit)
        plastic_ks = [p["k"] for p in nir_circuit.plastic]     # the order of the run's plastic_weights
        si, st, n_steps, brian = phase_inputs(run, args.phase, circuit, 0.0, args.seconds)
        t0 = time.perf_counter()
        mine = replay(circuit, input_raster(circuit, si, st, n_steps), rng_seed=int(run.info["seed"]))
        t_mine = time.perf_counter() - t0
        lava = run_bridge(nir_path, si, st, n_steps, seed=int(run.info["seed"]))
        dt = circuit.dt_s
        print(f"\n{path}: {args.phase}, {n_steps} steps ({n_steps * dt:g} s); Lava {lava['lava_version']} "
              f"{lava['wall_s']:.0f} s, preset {t_mine:.0f} s")
        row = {"run": str(path), "seed": int(run.info["seed"]), "steps": n_steps, "lava_wall_s": lava["wall_s"],
               "preset_wall_s": t_mine, "neurons": {}, "weights": {}}
        print(f"  {'neuron':10s} {'Lava':>6s} {'preset':>6s} {'same step':>9s} {'Brian2':>6s} "
              f"{'Lava vs Brian2 0/1/2 ms':>24s}")
        for nm in mine["spikes"]:
            a, b, ref = lava["spikes"][nm], mine["spikes"][nm], brian[nm]
            same = matched_share(a * dt, b * dt, 0.0)
            vs = [matched_share(ref * dt, a * dt, k * dt) for k in (0, 1, 2)]
            row["neurons"][nm] = {"lava": int(a.size), "preset": int(b.size), "same_step": same,
                                  "identical": bool(np.array_equal(a, b)), "brian2": int(ref.size),
                                  "lava_vs_brian2": vs}
            print(f"  {nm:10s} {a.size:6d} {b.size:6d} {100 * same:8.1f}% {ref.size:6d} "
                  f"{100 * vs[0]:7.1f} {100 * vs[1]:6.1f} {100 * vs[2]:6.1f} %")
        rec_w = np.asarray(run.phase(args.phase).stream("plastic_weights"))
        tick_t = np.asarray(run.phase(args.phase).t)
        for d in circuit.denses:
            if d.rule is None:
                continue
            wl, wm = lava["weights"][d.name][:, 0, 0], mine["weights"][d.name][:, 0, 0]
            diff = np.flatnonzero(wl != wm)
            label = plastic_ks.index(d.entries[0][2])
            # the recorded weight at tick k is the weight at the tick's start: Lava's after step k*per - 1
            per = int(round((tick_t[1] - tick_t[0]) / dt)) if tick_t.size > 1 else 50
            ks = np.arange(tick_t.size)
            ks = ks[ks * per - 1 < n_steps]
            lava_w = circuit.weight_value(d, 0, 0, np.where(ks > 0, wl[np.maximum(ks * per - 1, 0)], d.weights[0, 0]))
            b2 = rec_w[ks, label]
            row["weights"][d.name] = {"steps_differing": int(diff.size), "max_diff_steps": int(np.max(np.abs(wl - wm))),
                                      "lava_end": float(circuit.weight_value(d, 0, 0, wl[-1])),
                                      "preset_end": float(circuit.weight_value(d, 0, 0, wm[-1])),
                                      "brian2_end": float(b2[-1]) if b2.size else float("nan"),
                                      "max_abs_vs_brian2": float(np.max(np.abs(lava_w - b2))) if b2.size else None,
                                      "weight_step": float(circuit.weight_value(d, 0, 0, 1))}
            r = row["weights"][d.name]
            print(f"  {d.name}: integer weight Lava {wl[0]} -> {wl[-1]}, preset {wm[0]} -> {wm[-1]}; "
                  f"steps where they differ {diff.size} (largest difference {r['max_diff_steps']} steps); "
                  f"as w: Lava {r['lava_end']:.4f}, preset {r['preset_end']:.4f}, Brian2 {r['brian2_end']:.4f} "
                  f"(one step {r['weight_step']:.4f}; largest |Lava - Brian2| at a tick {r['max_abs_vs_brian2']:.4f})")
        table.append(row)
    tmpdir.cleanup()
    if args.json:
        Path(args.json).write_text(json.dumps(table, indent=1))


if __name__ == "__main__":
    main()
