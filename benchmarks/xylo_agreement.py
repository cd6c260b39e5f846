"""The frozen trained circuit on SynSense Xylo's simulator (``XyloSim``, Rockpool 3.1)
against Brian2, on the recorded sensor spikes of a test phase.

Run: ``python benchmarks/xylo_agreement.py RUN [RUN ...] [--phase test] [--out FILE.md]``
(the Xylo side environment first: ``python -m snn_rat.backends.xylo_env``).

For every run folder: the circuit of the phase (its frozen plastic weights,
:func:`snn_rat.export.nir.write_phase_circuit`) read back from its NIR file and mapped to
Xylo's integer specification (:func:`snn_rat.backends.xylo.map_circuit`, whose list of
changes is printed); the input neurons' recorded spikes of the whole phase played in, from
rest, through ``XyloSim.from_specification`` (:mod:`snn_rat.backends.xylo_bridge`, in the
side environment).  Printed per driven neuron: Brian2's and Xylo's spike counts, their
ratio, the share of Brian2's spikes that Xylo has within 0 / 1 / 2 ms; and that the readout
neuron relays ``motion`` one step later.  Acceptance (issue 34): motor spike counts within
5 % of Brian2's and >= 90 % of them within 2 ms.  A measurement, not a test.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np


def replay_phase(run_dir: str | Path, phase: str = "test") -> dict:
    """Map the phase's frozen circuit, replay its input spikes on XyloSim, compare."""
    import nir

    from snn_rat.backends.fixed_point import parse_nir
    from snn_rat.backends.replay import matched_share
    from snn_rat.backends.xylo import input_raster, map_circuit
    from snn_rat.backends.xylo_env import run_bridge
    from snn_rat.export.nir import write_phase_circuit
    from snn_rat.results.store import load_run

    run = load_run(run_dir)
    p = run.phase(phase)
    with tempfile.TemporaryDirectory() as tmp:
        path = write_phase_circuit(run, phase, Path(tmp) / "c.nir")
        circuit = parse_nir(nir.read(str(path)))
    xmap = map_circuit(circuit)
    names = [str(n) for n in p["neuron_names"]]
    if tuple(names) != xmap.names:
        raise ValueError(f"{run_dir}: the run's neurons {names} are not the circuit's {list(xmap.names)}")
    i, t = np.asarray(p["spike_i"]), np.asarray(p["spike_t"])
    ticks = np.asarray(p.t)
    n_steps = int(round((float(ticks[-1]) + float(ticks[1] - ticks[0])) / xmap.dt_s))
    raster = input_raster(xmap, i, t, n_steps)
    res = run_bridge(xmap.spec, raster)
    dt = xmap.dt_s
    out = {"run": str(run_dir), "phase": phase, "seconds": n_steps * dt, "wall_s": res["wall_s"],
           "rockpool_version": res["rockpool_version"], "changes": list(xmap.changes), "neurons": {}}
    for c, name in enumerate(xmap.hidden):
        ref = t[i == names.index(name)]
        mine = np.flatnonzero(res["hidden"][:, c]) * dt
        out["neurons"][name] = {"brian2": int(ref.size), "xylo": int(mine.size),
                                "ratio": float(mine.size / ref.size) if ref.size else float("nan"),
                                **{f"within_{ms}ms": matched_share(ref, mine, ms * 1e-3) for ms in (0, 1, 2)}}
    for j, name in enumerate(xmap.outputs):
        hid = np.flatnonzero(res["hidden"][:, xmap.hidden.index(name)])
        ro = np.flatnonzero(res["out"][:, j])
        out.setdefault("readout", {})[name] = bool(np.array_equal(ro, hid[hid + 1 < n_steps] + 1))
    return out


def commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python benchmarks/xylo_agreement.py")
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--phase", default="test")
    ap.add_argument("--out", help="also write the tables as Markdown here")
    args = ap.parse_args(argv)
    lines = [f"Made by `python benchmarks/xylo_agreement.py {' '.join(args.runs)} --phase {args.phase}` "
             f"at commit `{commit()}`.", ""]
    results = [replay_phase(r, args.phase) for r in args.runs]
    lines += ["## What the mapping changes (the first run's circuit)", ""] + [f"- {c}" for c in results[0]["changes"]]
    lines += ["", "## Spikes, Brian2 against XyloSim, from rest over the whole phase", "",
              "| run | neuron | Brian2 | XyloSim | ratio | within 0 ms | within 1 ms | within 2 ms |",
              "|---|---|---|---|---|---|---|---|"]
    for r in results:
        for name, m in r["neurons"].items():
            lines.append(f"| {Path(r['run']).name} | {name} | {m['brian2']} | {m['xylo']} | {m['ratio']:.3f} | "
                         f"{m['within_0ms']:.3f} | {m['within_1ms']:.3f} | {m['within_2ms']:.3f} |")
    lines += ["", "| run | robot s | XyloSim wall s | readout relays motion one step later |", "|---|---|---|---|"]
    for r in results:
        lines.append(f"| {Path(r['run']).name} | {r['seconds']:g} | {r['wall_s']:.2f} | "
                     f"{', '.join(f'{k}: {v}' for k, v in r['readout'].items())} |")
    ok = all(abs(r["neurons"]["motion"]["ratio"] - 1) <= 0.05 and r["neurons"]["motion"]["within_2ms"] >= 0.9
             for r in results if "motion" in r["neurons"])
    lines += ["", f"Acceptance (motion counts within 5 %, >= 90 % within 2 ms, every run): {'met' if ok else 'NOT met'}."]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out:
        Path(args.out).write_text(text)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    raise SystemExit(main())
