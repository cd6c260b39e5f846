"""NeuroBench's own metric code as a check of the cost report (:mod:`snn_rat.analysis.cost`).

Run: ``python benchmarks/neurobench_check.py RUN [--phase test] [--seconds S] [--out FILE.md]``
(the NeuroBench side environment first: ``python -m snn_rat.analysis.neurobench_env``).

The circuit of the run at the end of training (the test phase's frozen weights) is exported
to NIR (:func:`snn_rat.export.nir.to_nir`, the sensor neurons ``Input`` nodes) and read
back; in the side environment the snnTorch import of that file
(:mod:`snn_rat.backends.snntorch_replay`'s modules, stepped as NeuroBench's
``SNNTorchModel`` steps a network, :mod:`snn_rat.backends.neurobench_bridge`) is run on the
phase's recorded sensor spikes under NeuroBench 2.3.0's ``Benchmark`` with its
``Footprint``, ``ConnectionSparsity``, ``ActivationSparsity`` and ``SynapticOperations``.
The same replay's spikes (the recorded inputs and the replay's LIF spikes) are counted by
:func:`snn_rat.analysis.cost.phase_cost`: effective ACs and activation sparsity must be
equal exactly; footprint, connection sparsity and dense SynOps are printed side by side
(their definitions differ: see ``docs/PORTING.md``).  The cost of the recorded Brian2 phase
is printed beside them.  Exit 1 where the exact checks fail.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np


def check(run_dir: str | Path, phase: str = "test", seconds: float | None = None) -> dict:
    from snn_rat.analysis.cost import phase_cost, run_cost
    from snn_rat.analysis.neurobench_env import run_bridge
    from snn_rat.export.nir import read, run_snapshot, to_nir, write
    from snn_rat.results.store import load_run
    import tempfile

    run = load_run(run_dir)
    spec, w, source = run_snapshot(run, "end")
    p = run.phase(phase)
    with tempfile.TemporaryDirectory() as tmp:
        path = write(Path(tmp) / "trained.nir", to_nir(spec, w, source=source))
        graph = read(path)
        meta = graph.metadata
        import json as _json

        chans = meta.get("channels", meta.get("populations"))
        chans = _json.loads(chans.decode() if isinstance(chans, bytes) else chans)
        dt = float(meta["dt_s"])
        ticks = np.asarray(p.t)
        n_steps = int(round((float(ticks[-1]) + float(ticks[1] - ticks[0])) / dt))
        if seconds is not None:
            n_steps = min(n_steps, int(round(seconds / dt)))
        trains = p.spike_trains()
        inputs = {}
        for k, members in chans.items():
            if k in graph.nodes and type(graph.nodes[k]).__name__ == "Input":
                r = np.zeros((n_steps, len(members)), np.int8)
                for col, nm in enumerate(members):
                    s = np.rint(np.asarray(trains[nm]) / dt).astype(int)
                    r[s[s < n_steps], col] = 1
                inputs[k] = r
        nb = run_bridge(path, inputs, n_steps)
    names = list(spec.names)
    si, st = [], []
    for k, r in inputs.items():                                   # the recorded inputs, as replayed
        for col, nm in enumerate(chans[k]):
            steps = np.flatnonzero(r[:, col])
            si.append(np.full(steps.size, names.index(nm))), st.append(steps * dt)
    for k, r in nb["spikes"].items():                             # the replay's own LIF spikes
        for col, nm in enumerate(chans[k]):
            steps = np.flatnonzero(r[:, col])
            si.append(np.full(steps.size, names.index(nm))), st.append(steps * dt)
    si, st = np.concatenate(si), np.concatenate(st)
    mine = phase_cost(spec, w, si, st, n_steps * dt)
    brian = run_cost(run_dir, phases=[phase])["phases"][phase] if seconds is None else None
    res = nb["results"]
    out = {"run": str(run_dir), "phase": phase, "steps": n_steps, "seconds": n_steps * dt,
           "versions": nb["versions"], "neurobench": res, "project": mine, "brian2": brian,
           "parameters": nb["parameters"], "buffers": nb["buffers"],
           "replay_spikes": {nm: int(np.sum(si == names.index(nm))) for nm in names}}
    out["equal"] = {
        "effective_acs": int(round(res["SynapticOperations"]["Effective_ACs"])) == mine["synops"]["effective_acs"]
        and float(res["SynapticOperations"]["Effective_ACs"]).is_integer(),
        "effective_macs": float(res["SynapticOperations"]["Effective_MACs"]) == mine["synops"]["effective_macs"],
        "activation_sparsity": float(res["ActivationSparsity"]) == mine["activation_sparsity"],
    }
    return out


def commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def report(r: dict, command: str) -> str:
    nb, me, br = r["neurobench"], r["project"], r["brian2"]
    so = nb["SynapticOperations"]
    v = r["versions"]
    rows = [
        ("effective ACs", f"{so['Effective_ACs']:.0f}", me["synops"]["effective_acs"],
         br["synops"]["effective_acs"] if br else "", "equal" if r["equal"]["effective_acs"] else "DIFFER"),
        ("effective MACs", f"{so['Effective_MACs']:.0f}", me["synops"]["effective_macs"],
         br["synops"]["effective_macs"] if br else "", "equal" if r["equal"]["effective_macs"] else "DIFFER"),
        ("activation sparsity", repr(float(nb["ActivationSparsity"])), repr(me["activation_sparsity"]),
         repr(br["activation_sparsity"]) if br else "", "equal" if r["equal"]["activation_sparsity"] else "DIFFER"),
        ("dense SynOps", f"{so['Dense']:.0f}", me["synops"]["dense"], br["synops"]["dense"] if br else "",
         "by definition: NeuroBench's layers are the NIR file's Linear nodes"),
        ("connection sparsity", nb["ConnectionSparsity"], round(me["connection_sparsity"], 4),
         round(br["connection_sparsity"], 4) if br else "", "by definition (as dense)"),
        ("footprint (B)", nb["Footprint"], f"{me['footprint_bytes']['total']:g} (brian2 format); "
         f"{me['footprint_float32_bytes']:g} (float32)", "", "by definition: NeuroBench counts the torch "
         "model's parameters and buffers"),
    ]
    lines = [f"Made by `{command}` at commit `{commit()}`; neurobench {v['neurobench']}, torch {v['torch']}, "
             f"snntorch {v['snntorch']}, nir {v['nir']}.", "",
             f"Run `{Path(r['run']).name}`, phase `{r['phase']}`: {r['steps']} steps of {r['seconds']:g} s of robot "
             "time, the recorded sensor spikes replayed through the snnTorch import of the trained circuit's NIR "
             "file; NeuroBench's `Benchmark` (one sample) beside `snn_rat.analysis.cost.phase_cost` on the same "
             "replay's spikes, and the cost report of the recorded Brian2 phase.", "",
             "| metric | NeuroBench 2.3.0 | cost.py on the replay | cost.py on Brian2's recording | |",
             "|---|---|---|---|---|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    lines += ["", "Spikes of the replay: " + ", ".join(f"{k} {n}" for k, n in r["replay_spikes"].items()
                                                        if not k.startswith("grid")) + "; of Brian2: "
              + (", ".join(f"{k} {n}" for k, n in br["spikes"].items() if k != "grid") if br else "n/a") + ".", "",
              "What NeuroBench's footprint counts (the torch model's float32 parameters and buffers):", ""]
    lines += [f"- {k}: {s} {d}" for k, (s, d) in {**r["parameters"], **r["buffers"]}.items()]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python benchmarks/neurobench_check.py")
    ap.add_argument("run")
    ap.add_argument("--phase", default="test")
    ap.add_argument("--seconds", type=float, default=None, help="only the phase's first S s")
    ap.add_argument("--out", help="also write the report as Markdown here")
    args = ap.parse_args(argv)
    r = check(args.run, args.phase, args.seconds)
    command = " ".join(["python benchmarks/neurobench_check.py", args.run, "--phase", args.phase]
                       + (["--seconds", f"{args.seconds:g}"] if args.seconds else []))
    text = report(r, command)
    print(text, end="")
    if args.out:
        Path(args.out).write_text(text)
    return 0 if all(r["equal"].values()) else 1


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    raise SystemExit(main())
