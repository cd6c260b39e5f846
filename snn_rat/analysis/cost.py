"""What the circuit costs on a chip, phase by phase of a saved run, in NeuroBench's terms.

``python -m snn_rat.analysis.cost RUN [--backend brian2|fixed_point|loihi2] [--out FILE.md [--force]]``

The circuit is seen as NeuroBench sees a model (``neurobench`` 2.3.0, the
``neurobench/metrics`` files named below; docs/PORTING.md has the comparison): the
circuit's input populations (no synapse drives them: ``grid``, ``vibration``, ``color``)
are its inputs, carrying their recorded spikes; every other population is one spiking
layer; every (pre population, post population) pair with synapses is one connection layer
``W_l`` of shape ``(n_post, n_pre)``, zeros where no synapse is, plastic synapses among its
entries (as a ``LearningDense`` of the Loihi 2 mapping holds them; the ``populations``
layout of :mod:`snn_rat.export.nir` gives each plastic synapse a matrix of its own
instead, which adds zeros but no effective operation).  Time runs
in steps of the circuit's ``dt`` (s); a phase of ``D`` s of robot time has
``T = round(D / dt)`` steps; ``s_j(t) in {0, 1}`` is whether neuron ``j`` spiked in step ``t``.

- Footprint (bytes; ``static/footprint.py``): every stored value of the model at the
  width of the backend's format, ``sum_l numel(W_l) b_w + N_lif sum_k b_k + P sum_k b_k^p``
  over bits, / 8: weight matrices with their zeros, the LIF layers' parameters and state,
  the plastic synapses' traces and constants (:mod:`snn_rat.analysis.chips`).
- Connection sparsity (1; ``static/connection_sparsity.py``):
  ``sum_l #{W_l = 0} / sum_l numel(W_l)``.
- Activation sparsity (1; ``workload/activation_sparsity.py``): over the spiking layers'
  ``N`` neurons, ``1 - sum_t sum_j s_j(t) / (N T)``; with ``inputs`` also over the input
  neurons (not NeuroBench's: its inputs are not neuron layers).
- Synaptic operations (``workload/synaptic_operations.py``, ``utils/layers/macs.py``):
  dense ``T sum_l numel(W_l)`` (every weight times every input, each step); effective
  ``sum_t sum_l 1[W_l != 0] s_l(t)`` = over every presynaptic spike, the number of
  nonzero weights in its column (its fan-out) at that step (a plastic weight at the
  value recorded at the control tick the spike falls in).  An input of 0 or +-1 makes
  them accumulates (ACs), any other value multiply-accumulates (MACs): every layer input
  here is a spike train, so effective MACs are 0.  Reported per second of robot time
  (``/ D``, operations/s) instead of NeuroBench's per sample.
- Spikes per population: ``sum_t sum_{j in pop} s_j(t)`` and that over ``|pop| D`` (Hz).
- Energy per chip (J/s = W): ``E = ACs/s e_syn + N_lif/dt e_neuron`` with ``e_syn``,
  ``e_neuron`` from :data:`snn_rat.analysis.chips.ENERGY` (a term whose figure is not
  given is left out and said so); it leaves out I/O, spike routing, static power and
  the host.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.config import build
from ..model.circuit import CircuitSpec
from .chips import BACKENDS, ENERGY, neuron_bits, plastic_bits, synapse_bits


class CostError(ValueError):
    """A run folder that cannot be costed, naming the file and key."""


@dataclass(frozen=True)
class Layer:
    """One connection layer: ``weights[r, c]`` (the jump weight of the synapse from
    ``pre_idx[c]`` onto ``post_idx[r]``, 0 where none), ``plastic`` the ``(r, c, j)`` of
    each plastic synapse in it (``j`` its column of the plastic-weight stream)."""

    name: str
    pre_idx: tuple[int, ...]
    post_idx: tuple[int, ...]
    weights: np.ndarray
    plastic: tuple[tuple[int, int, int], ...] = ()


def input_populations(spec: CircuitSpec) -> list[str]:
    """Populations no synapse drives (the model's inputs)."""
    driven = {spec.neurons[spec.index(n)].group for n in spec.driven()}
    return [k for k in spec.populations() if k not in driven]


def lif_neurons(spec: CircuitSpec) -> list[int]:
    """Indices of the neurons of the spiking layers (populations some synapse drives)."""
    inputs = set(input_populations(spec))
    return [i for k, idx in spec.populations().items() if k not in inputs for i in idx]


def layers(spec: CircuitSpec, weights=None) -> list[Layer]:
    """The connection layers of ``spec`` with ``weights`` (spec synapse order; the file's
    by default): one per (pre population, post population) pair with synapses."""
    w = np.array(spec.initial_weights() if weights is None else weights, dtype=float)
    pops, group = spec.populations(), {n.name: n.group for n in spec.neurons}
    plastic = {k: j for j, k in enumerate(spec.plastic_indices())}
    shapes: dict[str, tuple[str, str]] = {}
    entries: dict[str, list[tuple[int, int, int]]] = {}
    for k, s in enumerate(spec.synapses):
        name = f"{group[s.pre]}_to_{group[s.post]}"
        shapes[name] = (group[s.pre], group[s.post])
        entries.setdefault(name, []).append((k, spec.index(s.pre), spec.index(s.post)))
    out = []
    for name, (a, b) in shapes.items():
        m = np.zeros((len(pops[b]), len(pops[a])))
        marks = []
        for k, i_pre, i_post in entries[name]:
            r, c = pops[b].index(i_post), pops[a].index(i_pre)
            m[r, c] += w[k]
            if k in plastic:
                marks.append((r, c, plastic[k]))
        out.append(Layer(name, tuple(pops[a]), tuple(pops[b]), m, tuple(marks)))
    return out


def connection_sparsity(ls: list[Layer]) -> float:
    """``sum_l #{W_l = 0} / sum_l numel(W_l)`` (1: no connections; NeuroBench rounds to 4
    places, this does not)."""
    total = sum(lay.weights.size for lay in ls)
    return float(sum(int(np.sum(lay.weights == 0)) for lay in ls) / total) if total else 0.0


def footprint(spec: CircuitSpec, ls: list[Layer], backend: str, fixed_point: dict | None = None,
              bits_override: int | None = None) -> dict[str, float]:
    """Bytes of the model's stored values in ``backend``'s format, by part (``weights``,
    ``neurons``, ``plastic``) and ``total``; ``bits_override`` puts every value at that
    width instead (32: what a float32 torch model of the same values holds)."""
    wb = synapse_bits(backend, fixed_point)
    nb = neuron_bits(backend, fixed_point)
    pb = plastic_bits(backend, fixed_point)
    n_weights = sum(lay.weights.size for lay in ls)
    n_lif, n_plastic = len(lif_neurons(spec)), len(spec.plastic)
    if bits_override is not None:
        wb, nb, pb = bits_override, {k: bits_override for k in nb}, {k: bits_override for k in pb}
    out = {"weights": n_weights * wb / 8, "neurons": n_lif * sum(nb.values()) / 8,
           "plastic": n_plastic * sum(pb.values()) / 8}
    out["total"] = sum(out.values())
    return out


def spike_steps(spike_i, spike_t, dt_s: float, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """The binary raster as ``(neuron, step)`` pairs, each at most once (NeuroBench counts a
    step's activation as zero or not), steps ``0 .. n_steps - 1``."""
    i = np.asarray(spike_i, dtype=np.int64)
    s = np.floor(np.asarray(spike_t, dtype=float) / dt_s + 1e-6).astype(np.int64)
    keep = (s >= 0) & (s < n_steps)
    pairs = np.unique(np.stack([i[keep], s[keep]]), axis=1) if keep.any() else np.zeros((2, 0), np.int64)
    return pairs[0], pairs[1]


def activation_sparsity(neurons: list[int], idx: np.ndarray, n_steps: int) -> float:
    """``1 - (active (neuron, step) pairs of ``neurons``) / (len(neurons) n_steps)``."""
    total = len(neurons) * n_steps
    return 1.0 - float(np.isin(idx, neurons).sum()) / total if total else 0.0


def synaptic_operations(ls: list[Layer], idx: np.ndarray, steps: np.ndarray, n_steps: int, dt_s: float,
                        tick_t=None, plastic_w=None) -> dict[str, int]:
    """Dense, effective AC and effective MAC counts over the phase (see the module).
    ``tick_t`` (s) and ``plastic_w`` (ticks x plastic synapses) give the plastic weights in
    time; without them the layers' own weights hold throughout."""
    dense = n_steps * sum(lay.weights.size for lay in ls)
    acs = int(acs_per_activation(ls, idx, steps, dt_s, tick_t, plastic_w).sum())
    return {"dense": int(dense), "effective_acs": acs, "effective_macs": 0}


def acs_per_activation(ls: list[Layer], idx: np.ndarray, steps: np.ndarray, dt_s: float,
                       tick_t=None, plastic_w=None) -> np.ndarray:
    """The effective ACs of each active ``(idx[k], steps[k])`` pair (:func:`spike_steps`):
    its neuron's fan-out at that step, the nonzero weights of its columns over every layer
    (a plastic weight at its value at the control tick, ``tick_t`` in s, the step falls
    in); an integer array the length of ``idx``, summing to the effective AC count."""
    per = np.zeros(len(idx), dtype=np.int64)
    for lay in ls:
        fixed = lay.weights != 0
        for r, c, _ in lay.plastic:
            fixed[r, c] = False
        fan = fixed.sum(axis=0)
        for c, pre in enumerate(lay.pre_idx):
            mine = idx == pre
            per[mine] += int(fan[c])
            for r, col, j in lay.plastic:
                if col != c or not mine.any():
                    continue
                if plastic_w is None:
                    per[mine] += int(lay.weights[r, col] != 0)
                    continue
                k = np.clip(np.searchsorted(np.asarray(tick_t), steps[mine] * dt_s + 1e-9, side="right") - 1, 0, None)
                per[mine] += (np.asarray(plastic_w)[k, j] != 0).astype(np.int64)
    return per


def population_spikes(spec: CircuitSpec, idx: np.ndarray) -> dict[str, int]:
    """Active (neuron, step) pairs of each population (its spike count)."""
    return {k: int(np.isin(idx, members).sum()) for k, members in spec.populations().items()}


def energy(acs_per_s: float, neuron_updates_per_s: float) -> dict[str, dict]:
    """Per chip of :data:`~snn_rat.analysis.chips.ENERGY`: ``synaptic_W`` = ACs/s x energy per
    synaptic event, ``neuron_W`` = updates/s x energy per neuron update (``None`` where the
    paper gives no figure), ``total_W`` their sum over the given terms."""
    out = {}
    for chip, e in ENERGY.items():
        syn = acs_per_s * e["synaptic_event_J"] if e["synaptic_event_J"] is not None else None
        neu = neuron_updates_per_s * e["neuron_update_J"] if e["neuron_update_J"] is not None else None
        out[chip] = {"synaptic_W": syn, "neuron_W": neu, "total_W": sum(x for x in (syn, neu) if x is not None)}
    return out


def phase_cost(spec: CircuitSpec, weights, spike_i, spike_t, duration_s: float, backend: str = "brian2",
               fixed_point: dict | None = None, tick_t=None, plastic_w=None) -> dict:
    """Every metric of one phase (see the module): counts over the phase and rates per
    second of robot time."""
    if duration_s <= 0:
        raise CostError(f"the phase has no duration (got {duration_s} s)")
    dt = spec.dt_s
    n_steps = int(round(duration_s / dt))
    ls = layers(spec, weights)
    idx, steps = spike_steps(spike_i, spike_t, dt, n_steps)
    ops = synaptic_operations(ls, idx, steps, n_steps, dt, tick_t, plastic_w)
    lif = lif_neurons(spec)
    spikes = population_spikes(spec, idx)
    pops = spec.populations()
    acs_s = ops["effective_acs"] / duration_s
    return {
        "duration_s": duration_s, "steps": n_steps, "backend": backend,
        "footprint_bytes": footprint(spec, ls, backend, fixed_point),
        "footprint_float32_bytes": footprint(spec, ls, "brian2", bits_override=32)["total"],
        "connection_sparsity": connection_sparsity(ls),
        "activation_sparsity": activation_sparsity(lif, idx, n_steps),
        "activation_sparsity_with_inputs": activation_sparsity(list(range(len(spec.neurons))), idx, n_steps),
        "synops": ops,
        "dense_per_s": ops["dense"] / duration_s, "effective_acs_per_s": acs_s,
        "effective_macs_per_s": ops["effective_macs"] / duration_s,
        "spikes": spikes, "rate_hz": {k: spikes[k] / (len(pops[k]) * duration_s) for k in pops},
        "energy": energy(acs_s, len(lif) / dt),
    }


# ---------------------------------------------------------------- a saved run


def _json(path: Path):
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise CostError(f"{path}: missing (not a run folder?)") from None
    except (OSError, ValueError) as exc:
        raise CostError(f"{path}: unreadable ({exc})") from None


def _phase_arrays(path: Path) -> dict:
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in ("spike_i", "spike_t", "tick_t") if k in data.files}
            if "tick_plastic_weights" in data.files:
                arrays["plastic_w"] = data["tick_plastic_weights"]
    except FileNotFoundError:
        raise CostError(f"{path}: missing (the config names the phase, the folder has no array file)") from None
    except Exception as exc:
        raise CostError(f"{path}: corrupt array file ({type(exc).__name__}: {exc})") from None
    for key in ("spike_i", "spike_t", "tick_t"):
        if key not in arrays:
            raise CostError(f"{path}: no array {key!r}")
    return arrays


def phase_inputs(folder: Path, spec: CircuitSpec, phase: str) -> dict:
    """The keyword arguments of :func:`phase_cost` for one phase of a saved run folder:
    ``weights`` (the circuit's, the plastic ones at the phase's first tick), ``spike_i``,
    ``spike_t`` (s), ``duration_s`` (the ticks' span, s), ``tick_t`` (s) and ``plastic_w``."""
    a = _phase_arrays(Path(folder) / f"phase_{phase}.npz")
    t = a["tick_t"]
    if len(t) < 2:
        raise CostError(f"{Path(folder) / f'phase_{phase}.npz'}: tick_t has {len(t)} ticks; no duration")
    w = np.array(spec.initial_weights(), dtype=float)
    if a.get("plastic_w") is not None and len(a["plastic_w"]) and spec.plastic:
        w[spec.plastic_indices()] = a["plastic_w"][0]  # the phase's weights at its first tick
    return {"weights": w, "spike_i": a["spike_i"], "spike_t": a["spike_t"], "duration_s": float(t[-1] + (t[1] - t[0])),
            "tick_t": t, "plastic_w": a.get("plastic_w")}


def run_cost(folder: str | Path, backend: str | None = None, phases: list[str] | None = None) -> dict:
    """The metrics of every phase of a saved run (or of ``phases``), in ``backend``'s format
    (the run's own ``experiment.circuit_backend`` by default)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise CostError(f"{folder}: not a folder")
    config = _json(folder / "config.json")
    exp = config.get("experiment") if isinstance(config, dict) else None
    if not isinstance(exp, dict) or not isinstance(exp.get("phases"), dict):
        raise CostError(f"{folder / 'config.json'}: no 'experiment.phases' (not a closed-loop run)")
    if not isinstance(config.get("circuit"), dict):
        raise CostError(f"{folder / 'config.json'}: no resolved 'circuit' (not a closed-loop run)")
    spec = build(CircuitSpec, config["circuit"], str(folder / "config.json"), "circuit")
    fp = exp.get("fixed_point") if isinstance(exp.get("fixed_point"), dict) else {}
    if backend is None:
        backend = "loihi2" if fp.get("preset") == "loihi2" else str(exp.get("circuit_backend", "brian2"))
    if backend not in BACKENDS:
        raise CostError(f"{folder / 'config.json'}: experiment.circuit_backend {backend!r} has no format here "
                        f"(one of {', '.join(BACKENDS)}); pass --backend")
    named = list(exp["phases"])
    for ph in phases or []:
        if ph not in named:
            raise CostError(f"{folder / 'config.json'}: experiment.phases has no phase {ph!r} (has {named})")
    out = {ph: phase_cost(spec, **phase_inputs(folder, spec, ph), backend=backend, fixed_point=fp)
           for ph in phases or named}
    return {"run": str(folder), "circuit": spec.name, "backend": backend, "phases": out}


def _fmt(x) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, float) and abs(x) >= 1000:
        return f"{x:.0f}"
    if isinstance(x, float) and not x.is_integer():
        return f"{x:.4g}"
    return f"{int(x)}" if isinstance(x, (int, float)) else str(x)


def table(cost: dict) -> list[str]:
    """A Markdown table of :func:`run_cost`'s result, one row per phase, then the energy."""
    phases = cost["phases"]
    if not phases:
        return ["(no phases)"]
    first = next(iter(phases.values()))
    pops = list(first["spikes"])
    head = (["phase", "robot s", f"footprint B ({cost['backend']})", "float32 B", "conn. sparsity",
             "act. sparsity", "act. sparsity (with inputs)", "dense SynOps/s", "eff. ACs/s", "eff. MACs/s"]
            + [f"{p} spikes" for p in pops])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for ph, c in phases.items():
        row = [ph, c["duration_s"], c["footprint_bytes"]["total"], c["footprint_float32_bytes"],
               round(c["connection_sparsity"], 4), round(c["activation_sparsity"], 6),
               round(c["activation_sparsity_with_inputs"], 6), c["dense_per_s"], c["effective_acs_per_s"],
               c["effective_macs_per_s"]] + [c["spikes"][p] for p in pops]
        lines.append("| " + " | ".join(_fmt(x) for x in row) + " |")
    chips = list(first["energy"])
    lines += ["", "| phase | " + " | ".join(f"{ch} synaptic µW | {ch} neuron µW" for ch in chips) + " |",
              "|---|" + "---|---|" * len(chips)]
    for ph, c in phases.items():
        cells = []
        for ch in chips:
            e = c["energy"][ch]
            cells += [_fmt(None if e[k] is None else e[k] * 1e6) for k in ("synaptic_W", "neuron_W")]
        lines.append(f"| {ph} | " + " | ".join(cells) + " |")
    return lines


def main(argv=None) -> int:
    prog = "python -m snn_rat.analysis.cost"
    ap = argparse.ArgumentParser(prog=prog, description="NeuroBench's metrics of a saved run's circuit, per phase")
    ap.add_argument("run")
    ap.add_argument("--backend", choices=BACKENDS, help="the format of the footprint (default: the run's backend)")
    ap.add_argument("--out", help="write the table as Markdown to this file (refused if it exists, unless --force)")
    ap.add_argument("--force", action="store_true")
    args = ap.parse_args(argv)
    if args.out and Path(args.out).exists() and not args.force:
        print(f"{args.out}: exists; pass --force to replace it", file=sys.stderr)
        return 2
    try:
        cost = run_cost(args.run, args.backend)
    except (CostError, ValueError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    lines = table(cost)
    command = " ".join([prog, args.run] + (["--backend", args.backend] if args.backend else [])
                       + (["--out", args.out] if args.out else []))
    text = "\n".join([f"# Cost of `{cost['circuit']}` per phase", "", f"Made by `{command}`. "
                      "Definitions: `snn_rat/analysis/cost.py` (NeuroBench 2.3.0's); energy: counts times "
                      "`snn_rat/analysis/chips.py`'s cited figures, without I/O, routing, static power or the host; "
                      "n/a: the paper gives no figure.", ""] + lines) + "\n"
    print(text, end="")
    if args.out:
        Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
