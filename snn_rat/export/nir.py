"""The circuit as a NIR graph (the Neuromorphic Intermediate Representation), from a spec
and a weight snapshot.  numpy and nir only; no brian2.

Two layouts of the same circuit:

``layout="single"`` (the default): one ``Input`` node ``sensors`` carrying every input
neuron's spikes (channel order in ``metadata["channels"]["sensors"]``), one ``Linear``
``sensors_to_neurons`` of shape ``(n_neurons, n_sensors)`` holding every synapse from a
sensor (zeros elsewhere; a plastic synapse is one entry, located by ``row`` and ``col`` in
its ``metadata["plasticity"]`` entry), one ``LIF`` node ``neurons`` with every other
neuron (per-neuron parameters), and one ``Output`` ``neurons_output``.  Synapses between
those neurons, if any, form the loop ``neurons -> neurons_to_neurons -> neurons_hop
(identity) -> neurons`` (three nodes: snnTorch 1.0.0 rewrites two-node loops wrongly).
The edge into the ``Output`` comes last (Norse's executor returns the last node it
visits).  Chip toolchains and the torch importers (snnTorch's ``import_from_nir``,
Norse's ``from_nir``) take one input and one output node; ``docs/PORTING.md`` has what
each importer does with this graph.

``layout="populations"``: the input neurons' spike trains (neurons no
synapse drives: ``grid``, ``vibration``, ``color``) enter as ``Input`` nodes, one per
population; the other populations are ``LIF`` nodes (``place``, ``motion``); each
population pair with synapses is one ``Linear`` node ``<pre>_to_<post>`` of shape
``(n_post, n_pre)``, each plastic synapse its own; populations that project nowhere
(``motion``, ``place``) end in ``Output`` nodes.  With ``inputs="drives"`` the sensor neurons are
``LIF`` nodes too, fed by ``Input`` nodes ``<population>_drive`` that carry the drive
``I`` of each sensor neuron.

Conventions (also written into the graph's metadata):

- time constants in seconds; ``r = 1``; ``v_leak`` = the circuit's ``v_rest`` (0);
  ``v_threshold``, ``v_reset`` dimensionless, as in the circuit file;
- NIR's LIF is continuous, ``tau dv/dt = (v_leak - v) + r I``; a spike is a Dirac delta of
  unit area, so a ``Linear`` weight ``W`` makes the target jump by ``r W / tau``.  The
  circuit's jump ``w`` is exported as ``W = w tau_post / r`` (seconds);
- the circuit runs at ``dt`` (metadata ``dt_s``; NIR has no ``dt``) under Brian2's
  schedule: a spike reaches its target one step after it is emitted (one step of delay
  per hop), the reset comes right after the threshold, and refractoriness
  (``refractory_s`` in metadata, not a NIR parameter) holds ``v`` after a spike;
- NIR has no plasticity primitive: the weights are frozen, and the Oja rule of each
  plastic synapse is in ``metadata["plasticity"]`` (a list, one entry per synapse),
  including the sum-of-products form for on-chip learning engines (Loihi 2 / Lava).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import nir
import numpy as np

from ..model.circuit import CircuitSpec
from ..model.nir_meta import decode_metadata
from ..model.quantize import quantize_spec_weights

CONVENTION = {
    "time_unit": "s",
    "spike": "Dirac delta of unit area; a Linear weight W makes the target LIF jump by r*W/tau",
    "weight": "exported W = w_jump * tau_post / r, w_jump = the circuit file's weight (jump of v)",
    "reset": "reset to v_reset right after the threshold crossing (before that step's inputs)",
    "voltage": "dimensionless: v_leak = v_rest = 0, threshold 1 in the default circuit",
    "delay": "Brian2 delivers each spike one dt after it is emitted (one step per synaptic hop)",
}


LAYOUTS = ("single", "populations")
__all__ = ["CONVENTION", "LAYOUTS", "decode_metadata", "input_populations", "metadata", "output_populations",
           "read", "roundtrip", "run_snapshot", "to_nir", "write"]


def to_nir(spec: CircuitSpec, weights: np.ndarray | None = None, *, inputs: str = "spikes",
           layout: str = "single", dt_s: float | None = None, weight_bits: int | None = None,
           source: dict | None = None) -> nir.NIRGraph:
    """Build the NIR graph of ``spec`` with ``weights`` (spec synapse order; the file's by
    default), optionally quantised to ``weight_bits``, in ``layout`` (see the module)."""
    if inputs not in ("spikes", "drives"):
        raise ValueError(f"inputs must be 'spikes' or 'drives' (got {inputs!r})")
    if layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {LAYOUTS} (got {layout!r})")
    if layout == "single" and inputs != "spikes":
        raise ValueError("layout 'single' takes the sensor neurons' spikes (inputs='spikes'); "
                         "use layout='populations' for inputs='drives'")
    w = np.array([s.weight for s in spec.synapses], dtype=float) if weights is None else np.asarray(weights, float)
    if w.shape != (len(spec.synapses),):
        raise ValueError(f"weights must have one value per synapse ({len(spec.synapses)}), got {w.shape}")
    if weight_bits is not None:
        w = quantize_spec_weights(spec, w, weight_bits)
    meta = metadata(spec, w, inputs=inputs, dt_s=dt_s or spec.dt_s, weight_bits=weight_bits, source=source)
    if layout == "single":
        return _single(spec, w, meta)
    return _populations(spec, w, meta, inputs)


def _populations(spec: CircuitSpec, w: np.ndarray, meta: dict, inputs: str) -> nir.NIRGraph:
    """The ``populations`` layout (see the module): a LIF node per population (an
    ``Input`` for a sensor population with ``inputs = "spikes"``), a ``Linear`` per pair of
    populations and per plastic synapse, an ``Output`` per output population."""
    pops = spec.populations()
    kind_of = {n.name: n.group for n in spec.neurons}
    sensor_kinds = input_populations(spec)
    neuron_kinds = [k for k in pops if not (inputs == "spikes" and k in sensor_kinds)]
    nodes, edges = _population_nodes(spec, pops, sensor_kinds, neuron_kinds)
    for name, (a, b, m) in _linear_weights(spec, w, pops, kind_of).items():
        if b not in nodes or isinstance(nodes[b], nir.Input):
            raise ValueError(f"synapses onto {b!r}, a population exported as an input")
        nodes[name] = nir.Linear(weight=m)
        edges += [(a, name), (name, b)]
    for kind in output_populations(spec):
        if kind in neuron_kinds:
            nodes[f"{kind}_output"] = nir.Output(output_type=np.array([len(pops[kind])]))
            edges.append((kind, f"{kind}_output"))
    meta["layout"] = "populations"
    channels = {k: [spec.names[i] for i in idx] for k, idx in pops.items()}
    channels.update({f"{k}_drive": channels[k] for k in pops if f"{k}_drive" in nodes})
    meta["channels"] = json.dumps({k: v for k, v in channels.items() if k in nodes})
    return nir.NIRGraph(nodes=nodes, edges=edges, metadata=meta)


def _population_nodes(spec: CircuitSpec, pops: dict, sensor_kinds: list[str],
                      neuron_kinds: list[str]) -> tuple[dict[str, nir.NIRNode], list[tuple[str, str]]]:
    """Each population's node: a LIF for ``neuron_kinds`` (a sensor population among them
    with an ``Input`` of its drives, ``<kind>_drive``), an ``Input`` for the others."""
    nodes: dict[str, nir.NIRNode] = {}
    edges: list[tuple[str, str]] = []
    for kind, idx in pops.items():
        n = len(idx)
        if kind in neuron_kinds:
            nodes[kind] = _lif_node(spec, idx)
            if kind in sensor_kinds:
                nodes[f"{kind}_drive"] = nir.Input(input_type=np.array([n]))
                edges.append((f"{kind}_drive", kind))
        else:
            nodes[kind] = nir.Input(input_type=np.array([n]))
    return nodes, edges


def _linear_weights(spec: CircuitSpec, w: np.ndarray, pops: dict,
                    kind_of: dict[str, str]) -> dict[str, tuple[str, str, np.ndarray]]:
    """The weight matrix ``W = w tau_post`` (``r = 1``) of each ``Linear`` node, by name:
    one per (pre population, post population), each plastic synapse its own."""
    pos = {name: pops[kind_of[name]].index(spec.index(name)) for name in spec.names}
    lif = [n.lif(spec.lif) for n in spec.neurons]
    plastic = set(spec.plastic_indices())
    mats: dict[str, tuple[str, str, np.ndarray]] = {}
    for k, s in enumerate(spec.synapses):
        a, b = kind_of[s.pre], kind_of[s.post]
        name = f"{s.pre}_to_{s.post}" if k in plastic else f"{a}_to_{b}"
        if name not in mats:
            mats[name] = (a, b, np.zeros((len(pops[b]), len(pops[a]))))
        tau_post = lif[spec.index(s.post)].tau_m_s
        mats[name][2][pos[s.post], pos[s.pre]] += w[k] * tau_post  # r = 1
    return mats


def _lif_node(spec: CircuitSpec, idx: list[int]) -> nir.LIF:
    lif = [spec.neurons[i].lif(spec.lif) for i in idx]
    return nir.LIF(tau=np.array([p.tau_m_s for p in lif]), r=np.ones(len(idx)),
                   v_leak=np.array([p.v_rest for p in lif]), v_threshold=np.array([p.v_threshold for p in lif]),
                   v_reset=np.array([p.v_reset for p in lif]))


def _single(spec: CircuitSpec, w: np.ndarray, meta: dict) -> nir.NIRGraph:
    """The single-input, single-output layout (see the module)."""
    driven = spec.driven()
    sensors = [i for i, n in enumerate(spec.names) if n not in driven]
    neurons = [i for i, n in enumerate(spec.names) if n in driven]
    if not sensors or not neurons:
        raise ValueError(f"circuit {spec.name!r}: layout 'single' needs input neurons (no synapse onto them) "
                         f"and driven neurons")
    col = {spec.names[i]: j for j, i in enumerate(sensors)}
    row = {spec.names[i]: j for j, i in enumerate(neurons)}
    tau = {n.name: n.lif(spec.lif).tau_m_s for n in spec.neurons}
    w_in = np.zeros((len(neurons), len(sensors)))
    w_rec = np.zeros((len(neurons), len(neurons)))
    for k, s in enumerate(spec.synapses):
        m, j = (w_in, col[s.pre]) if s.pre in col else (w_rec, row[s.pre])
        m[row[s.post], j] += w[k] * tau[s.post]  # r = 1: the jump w is W r / tau
    nodes = {"sensors": nir.Input(input_type=np.array([len(sensors)])),
             "sensors_to_neurons": nir.Linear(weight=w_in),
             "neurons": _lif_node(spec, neurons),
             "neurons_output": nir.Output(output_type=np.array([len(neurons)]))}
    edges = [("sensors", "sensors_to_neurons"), ("sensors_to_neurons", "neurons")]
    if np.any(w_rec):
        nodes["neurons_to_neurons"] = nir.Linear(weight=w_rec)
        nodes["neurons_hop"] = nir.Linear(weight=np.eye(len(neurons)))
        edges += [("neurons", "neurons_to_neurons"), ("neurons_to_neurons", "neurons_hop"), ("neurons_hop", "neurons")]
    edges.append(("neurons", "neurons_output"))
    meta["layout"] = "single"
    meta["channels"] = json.dumps({"sensors": [spec.names[i] for i in sensors],
                                   "neurons": [spec.names[i] for i in neurons]})
    if spec.plastic:
        rules = json.loads(meta["plasticity"])
        for r in rules:
            r.update(node="sensors_to_neurons" if r["pre"] in col else "neurons_to_neurons",
                     row=row[r["post"]], col=col[r["pre"]] if r["pre"] in col else row[r["pre"]])
        meta["plasticity"] = json.dumps(rules)
    return nir.NIRGraph(nodes=nodes, edges=edges, metadata=meta)


def _groups(spec: CircuitSpec, names: set[str]) -> set[str]:
    return {spec.neurons[spec.index(n)].group for n in names}


def input_populations(spec: CircuitSpec) -> list[str]:
    """Populations no synapse drives: their neurons take their input from outside."""
    driven = _groups(spec, spec.driven())
    return [k for k in spec.populations() if k not in driven]


def output_populations(spec: CircuitSpec) -> list[str]:
    """Populations that are driven by synapses and project nowhere."""
    driven, projecting = _groups(spec, spec.driven()), _groups(spec, spec.projecting())
    return [k for k in spec.populations() if k in driven and k not in projecting]


def metadata(spec: CircuitSpec, weights: np.ndarray, *, inputs: str, dt_s: float,
             weight_bits: int | None, source: dict | None) -> dict:
    """Everything NIR has no field for.  Values are strings, numbers or arrays (NIR's HDF5
    writer cannot store ``None``, and reads lists of strings back as bytes); structured
    entries are JSON strings."""
    pops = spec.populations()
    meta = {
        "generator": "snn-rat",
        "circuit": spec.name,
        "inputs": inputs,
        "dt_s": float(dt_s),
        "neuron_model": "LIF",
        "populations": json.dumps({k: [spec.names[i] for i in idx] for k, idx in pops.items()}),
        "refractory_s": json.dumps({n.name: n.lif(spec.lif).refractory_s for n in spec.neurons}),
        "convention": json.dumps(CONVENTION),
        "weights_jump": np.asarray(weights, dtype=float),
        "synapses": json.dumps([[s.pre, s.post] for s in spec.synapses]),
        "neurons": json.dumps(list(spec.names)),
        "delays_s": np.array([s.delay_s for s in spec.synapses], dtype=float),
        "weight_bits": int(weight_bits) if weight_bits is not None else 0,
        "source": json.dumps(source or {}),
    }
    if spec.plastic:
        meta["plasticity"] = json.dumps([_rule(p, dt_s) for p in spec.plastic])
    return meta


def _rule(p, dt_s: float) -> dict:
    """One plastic synapse's learning rule, in the forms a chip toolchain reads."""
    if p.rule == "error":
        return _error_rule(p, dt_s)
    return {
        "rule": "oja", "pre": p.pre, "post": p.post, "node": f"{p.pre}_to_{p.post}",
        "eta": p.eta, "tau_pre_s": p.tau_pre_s, "tau_post_s": p.tau_post_s,
        "w_min": p.w_min, "w_max": p.w_max,
        "rate_form": "dw/dt = eta_r * (y*x - y^2*w)",
        "spike_form": "x += 1 per pre spike, y += 1 per post spike (traces decaying with tau_pre_s, "
                      "tau_post_s); at each post spike, before y's increment: w += eta*(x - y*w)",
        "sum_of_products": "dw = eta*y0*x1 - eta*y0*y1*w",
        "sum_of_products_terms": "y0: post spike in this step; x1: pre trace (tau_pre_s); "
                                 "y1: post trace (tau_post_s); w: the weight",
        "lava_loihi2": f"Loihi2FLearningRule(dw='{_eta_str(p.eta)}*y0*x1 - {_eta_str(p.eta)}*y0*y1*w', "
                       f"x1_impulse=1, x1_tau={p.tau_pre_s / dt_s:g}, y1_impulse=1, "
                       f"y1_tau={p.tau_post_s / dt_s:g}, t_epoch=1)  # taus in steps of dt_s",
        "weights_exported": "frozen: the snapshot the graph was made from",
    }


def _error_rule(p, dt_s: float) -> dict:
    """One plastic synapse's error-driven rule (:mod:`snn_rat.model.error_rule`)."""
    decay = f" - {_eta_str(p.eta * p.decay)}*x0*w" if p.decay else ""
    return {
        "rule": "error", "pre": p.pre, "post": p.post, "node": f"{p.pre}_to_{p.post}",
        "teacher": p.teacher, "eta": p.eta, "gain": p.gain, "tau_teacher_s": p.tau_teacher_s,
        "tau_post_s": p.tau_post_s, "decay": p.decay, "w_min": p.w_min, "w_max": p.w_max,
        "rate_form": "dw/dt = eta * nu_pre * (gain * tau_teacher * nu_teacher - tau_post * nu_post - decay * w)",
        "spike_form": "r += 1 per teacher spike, y += 1 per post spike (traces decaying with tau_teacher_s, "
                      "tau_post_s); at each pre spike, after the teacher's spikes of the step and before "
                      "the post's: w += eta*(gain*r - y - decay*w)",
        "sum_of_products": "dw = eta*gain*x0*r - eta*x0*y1 - eta*decay*x0*w",
        "sum_of_products_terms": "x0: pre spike in this step; r: third-factor trace of the teacher's spikes "
                                 "(tau_teacher_s); y1: post trace (tau_post_s); w: the weight",
        "lava_loihi2": f"Loihi3FLearningRule(dw='{_eta_str(p.eta * p.gain)}*x0*y2 - {_eta_str(p.eta)}*x0*y1{decay}', "
                       f"t_epoch=1); y1, y2 sent each step by the post neuron (a LearningLIF whose process model sends them: y1 its trace, "
                       f"tau {p.tau_post_s / dt_s:g} steps; y2 its teacher's, tau {p.tau_teacher_s / dt_s:g} "
                       f"steps, the teacher's spikes through a Dense into a_third_factor_in, one step late)",
        "weights_exported": "frozen: the snapshot the graph was made from",
    }


def _eta_str(eta: float) -> str:
    """``eta`` as a power of two if it is one (Loihi's learning engine works in 2^-k)."""
    k = -math.log2(eta)
    return f"2**-{round(k)}" if abs(k - round(k)) < 1e-9 else f"{eta:g}"


def write(path: str | Path, graph: nir.NIRGraph) -> Path:
    """Write ``graph`` to ``path`` (note NIR's argument order: file first)."""
    from .common import atomic_path

    path = Path(path)
    with atomic_path(path) as tmp:
        nir.write(tmp, graph)
    return path


def read(path: str | Path) -> nir.NIRGraph:
    return nir.read(str(path))


def roundtrip(spec: CircuitSpec, path: str | Path | None = None, weights: np.ndarray | None = None) -> nir.NIRGraph:
    """The whole circuit as a NIR file (every neuron a ``LIF``: ``inputs = "drives"``),
    written to ``path`` (a temporary file by default) and read back with ``nir.read``:
    what a backend built from NIR (:mod:`snn_rat.backends.fixed_point`) runs."""
    graph = to_nir(spec, weights, inputs="drives", layout="populations")
    if path is not None:
        return read(write(path, graph))
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        return read(write(Path(tmp) / f"{spec.name}.nir", graph))


def run_snapshot(run, at: str = "end"):
    """The circuit of a saved run and its weights at ``at``: ``start`` (the circuit file's),
    ``end`` (where the plastic synapses were at the end of the last phase that learned) or
    a time in seconds from the start of the run, phases one after another (as in the run's
    weight figure).  Reads the typed run result only."""
    from ..core.config import build

    if not isinstance(run.config.get("circuit"), dict):
        from ..results.store import RunError

        raise RunError(f"{run.path / 'config.json'}: no resolved 'circuit' (not a closed-loop run?); "
                       "no circuit to export")
    spec = build(CircuitSpec, run.config["circuit"], str(run.path / "config.json"), "circuit")
    w = np.array(spec.initial_weights(), dtype=float)
    ks = spec.plastic_indices()
    if at == "start" or not ks:
        return spec, w, {"run": str(run.path), "at": "start"}
    ts, ws = run.timeline("plastic_weights")
    if ts.size == 0:
        raise ValueError(f"{run.path}: no phase data to take weights from")
    if at == "end":
        learned = [ph for ph in run.phases if run.phase_config(ph).get("plasticity")]
        value = run.phase(learned[-1]).stream("plastic_weights")[-1] if learned else ws[-1]
        ends = run.summary.get("phases", {}).get(learned[-1], {}).get("plastic_weights_end", {}) if learned else {}
        if learned and all(lab in ends for lab in spec.plastic_labels()):  # after the phase's last tick
            value = np.array([ends[lab] for lab in spec.plastic_labels()])
        when = "end"
    else:
        try:
            t_at = float(at)
        except ValueError:
            raise ValueError(f"--at must be 'start', 'end' or a time in seconds (got {at!r})") from None
        if not ts[0] <= t_at <= ts[-1]:
            raise ValueError(f"--at {t_at} s is outside the run (0 to {ts[-1]:.1f} s)")
        value = ws[np.searchsorted(ts, t_at, side="right") - 1]
        when = f"{t_at} s"
    w[ks] = value
    labels = spec.plastic_labels()
    return spec, w, {"run": str(run.path), "at": when,
                     "plastic_weights": {lab: float(v) for lab, v in zip(labels, value)}}


def write_phase_circuit(run, phase: str, path: str | Path, start_s: float = 0.0) -> Path:
    """Write the circuit of a saved run as a NIR file (every neuron a ``LIF``) with the
    plastic weights of the phase's tick at ``start_s`` (s from the phase start)."""
    spec, w, _ = run_snapshot(run, "start")
    ks = spec.plastic_indices()
    if ks:
        p = run.phase(phase)
        k = max(int(np.searchsorted(np.asarray(p.t), start_s + 1e-9, side="right")) - 1, 0)
        w[ks] = np.asarray(p.stream("plastic_weights"))[k]
    roundtrip(spec, path, w)
    return Path(path)
