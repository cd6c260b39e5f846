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
neuron relays ``motion`` one step later; and, per run, how near Brian2's own decisions on
``motion`` lie to its threshold (:func:`decision_margins`: Brian2's update re-run from the
recorded input spikes; a decision within a fraction ``x`` of ``v_th`` flips under a response
error of ``x``).  Acceptance (issue 34): motor spike counts within 5 % of Brian2's and
>= 90 % of them within 2 ms.  A measurement, not a test.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np


def replay_phase(run_dir: str | Path, phase: str = "test") -> dict:
    """Map the phase's frozen circuit, replay its input spikes on XyloSim, compare."""
    import nir

    from snn_rat.backends.fixed_point import parse_nir
    from snn_rat.backends.replay import matched_share
    from snn_rat.backends.xylo import input_raster, map_circuit, neuron_parameters, response_error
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
    out["margins"] = decision_margins(circuit, names, i, t, n_steps, "motion")
    p_motion = neuron_parameters(circuit, ("motion",))["motion"]
    out["margins"]["gap_30_130"] = response_error(p_motion, 30, 131)
    for dashes in ((4, 5), (3, 4, 5), (4, 5, 6)):
        out["margins"]["best_" + "".join(map(str, dashes))] = best_gap(p_motion["tau"], dt, dashes)
    for c, name in enumerate(xmap.neurons):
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


def decision_margins(circuit, names, spike_i, spike_t, n_steps: int, neuron: str) -> dict:
    """Brian2's update of ``neuron`` re-run from the recorded spikes of its presynaptic
    neurons (``v <- a v``; a spike when ``v > v_th``, then ``v = 0`` and ``r`` refractory
    steps dropping jumps; then the step's jumps; ``a = exp(-dt / tau_m)``).  Returns its
    spike count and, over the steps that follow a jump (its decisions), how many were made
    from rest (``v`` was 0 before the jump: Xylo's threshold rule makes these exactly) and
    how many of those that rest on the residue of earlier spikes lie within 0.1 %, 0.5 %
    and 1 % of threshold (``|a v - v_th| / v_th``)."""
    cn = list(circuit.names)
    j = cn.index(neuron)
    dt = float(circuit.dt_s)
    a = float(np.exp(-dt / float(circuit.tau_s[j])))
    vth = float(circuit.v_threshold[j])
    refr = int(round(float(circuit.refractory_s[j]) / dt))
    jumps = np.zeros(n_steps)
    steps = np.floor(np.asarray(spike_t) / dt + 1e-6).astype(np.int64)
    for k, (pre, post) in enumerate(zip(circuit.pre, circuit.post)):
        if int(post) == j:
            s = steps[np.asarray(spike_i) == names.index(cn[int(pre)])]
            np.add.at(jumps, s[s < n_steps], float(circuit.weights[k]))
    v, last, spikes, margins, from_rest, rest = 0.0, -10 ** 9, 0, [], 0, False
    for n in range(n_steps):
        if n - last >= refr:
            v *= a
            if n > 0 and jumps[n - 1] != 0:
                if rest:
                    from_rest += 1
                else:
                    margins.append(abs(v - vth) / vth)
            if v > vth:
                spikes += 1
                v, last = 0.0, n
        if n - last >= refr and jumps[n] != 0:
            rest = v == 0.0
            v += jumps[n]
    m = np.asarray(margins)
    return {"spikes": spikes, "decisions": int(m.size) + from_rest, "from_rest": from_rest,
            **{f"within_{x}": int(np.sum(m < float(x) / 100)) for x in ("0.1", "0.5", "1")}}


def best_gap(tau_s: float, dt_s: float, dashes, start: int = 30, stop: int = 131) -> float:
    """The largest gap over lags ``start <= k < stop`` (steps) between ``a^k`` and its
    least-squares fit by ``sum_j c_j b_j^(k+1)`` with free ``c_j`` (``b_j = 1 - 2^-d_j``):
    what any response made of those decays at best misses Brian2's by."""
    k = np.arange(start, stop)
    basis = np.stack([(1.0 - 2.0 ** -d) ** (k + 1) for d in dashes], 1)
    y = np.exp(-dt_s / tau_s) ** k
    c, *_ = np.linalg.lstsq(basis, y, rcond=None)
    return float(np.max(np.abs(basis @ c - y)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python benchmarks/xylo_agreement.py")
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--phase", default="test")
    ap.add_argument("--out", help="also write the tables as Markdown here")
    args = ap.parse_args(argv)
    from report import commit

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
    lines += ["", "## How near Brian2's decisions on motion lie to its threshold", "",
              "Brian2's motion update re-run from the recorded colour and vibration spikes (its spike count as "
              "recorded). Its decisions (the steps after a jump) made from rest Xylo makes exactly (the threshold "
              "rule); a decision that rests on the residue of earlier spikes depends on the response at lags of "
              "tens of ms, where Xylo's two currents miss Brian2's a^k by the gap shown (in units of the first "
              "value; as mapped, and the least-squares best any weights on those decays could do over 30-130 ms): "
              "such a decision nearer threshold than that gap can go either way on Xylo.", "",
              "| run | Brian2 motion spikes (re-run) | decisions | from rest | on a residue: within 0.1 % | "
              "within 0.5 % | within 1 % | gap as mapped | best, dashes 4 5 | best, 3 4 5 | best, 4 5 6 |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        m = r["margins"]
        lines.append(f"| {Path(r['run']).name} | {m['spikes']} | {m['decisions']} | {m['from_rest']} | "
                     f"{m['within_0.1']} | {m['within_0.5']} | {m['within_1']} | {m['gap_30_130']:.4f} | "
                     f"{m['best_45']:.4f} | {m['best_345']:.4f} | {m['best_456']:.4f} |")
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
