"""The circuit as the ``fixed_point`` backend reads it from a NIR graph: every neuron a
``LIF``, every synapse group a ``Linear``, the Oja rule of each plastic synapse from the
graph's ``metadata["plasticity"]`` (:func:`parse_nir`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...model.nir_meta import decode_metadata


@dataclass(frozen=True)
class NirCircuit:
    """The circuit as read from a NIR graph: per neuron (spec order) its LIF parameters,
    per synapse (spec order) its ends, group (the ``Linear`` node) and jump weight, and the
    plastic synapses' rules."""

    names: tuple[str, ...]
    dt_s: float
    tau_s: np.ndarray
    v_leak: np.ndarray
    v_threshold: np.ndarray
    v_reset: np.ndarray
    refractory_s: np.ndarray
    pre: np.ndarray
    post: np.ndarray
    group: tuple[str, ...]
    weights: np.ndarray
    plastic: tuple[dict, ...]      # each: synapse index k, rule, eta, tau_pre_s, tau_post_s, w_min, w_max;
                                   # an "error" rule also teacher (neuron index), gain, tau_teacher_s, decay


def _plastic_entry(k: int, rule: dict, names: tuple[str, ...]) -> dict:
    """One plastic synapse's rule as the backend reads it (Oja's when the entry names none)."""
    kind = rule.get("rule", "oja")
    entry = {"k": k, "rule": kind, "eta": float(rule["eta"]), "tau_post_s": float(rule["tau_post_s"]),
             "w_min": float(rule["w_min"]), "w_max": float(rule["w_max"])}
    if kind == "oja":
        entry["tau_pre_s"] = float(rule["tau_pre_s"])
    elif kind == "error":
        if rule.get("teacher") not in names:
            raise ValueError(f"NIR graph: the error rule of {rule['pre']}->{rule['post']} names teacher "
                             f"{rule.get('teacher')!r}, which is no neuron of the graph")
        entry.update(teacher=names.index(rule["teacher"]), gain=float(rule["gain"]),
                     tau_teacher_s=float(rule["tau_teacher_s"]), decay=float(rule.get("decay", 0.0)))
    else:
        raise ValueError(f"NIR graph: plastic synapse {rule['pre']}->{rule['post']} has rule {kind!r}; the "
                         f"fixed_point backend runs 'oja' and 'error'")
    return entry


def read_graph(graph):
    """``graph`` itself, or the NIR graph read (``nir.read``) from a file path."""
    if isinstance(graph, (str, Path)):
        import nir

        return nir.read(str(graph))
    return graph


def parse_nir(graph) -> NirCircuit:
    """The circuit of an exported NIR graph (``layout = "populations"``, ``inputs =
    "drives"``: every neuron a ``LIF`` node).  Weights come from the ``Linear`` nodes,
    ``w = r W / tau_post``; a clear error when the graph is not such an export."""
    import nir

    meta = decode_metadata(graph.metadata)
    if meta.get("generator") != "snn-rat" or meta.get("layout") != "populations" or meta.get("inputs") != "drives":
        raise ValueError("the fixed_point backend runs the whole circuit, sensor neurons included: it needs the "
                         "NIR export with every neuron a LIF node (snn-rat export nir --inputs drives; got layout "
                         f"{meta.get('layout')!r}, inputs {meta.get('inputs')!r}, generator {meta.get('generator')!r})")
    pops = meta["populations"]
    channels = meta["channels"]
    names = tuple(meta.get("neurons") or [n for ns in pops.values() for n in ns])
    pop_of = {n: k for k, ns in pops.items() for n in ns}
    n = len(names)
    arr = {key: np.zeros(n) for key in ("tau", "r", "v_leak", "v_threshold", "v_reset")}
    seen = set()
    for node_name, node in graph.nodes.items():
        if isinstance(node, nir.LIF):
            for j, name in enumerate(channels[node_name]):
                i = names.index(name)
                seen.add(name)
                for key in arr:
                    arr[key][i] = float(np.asarray(getattr(node, key)).reshape(-1)[j])
    missing = [nm for nm in names if nm not in seen]
    if missing:
        raise ValueError(f"NIR graph: no LIF node holds neurons {missing}")
    refractory = meta["refractory_s"]
    plastic_rules = {(r["pre"], r["post"]): r for r in meta.get("plasticity", [])}
    delays = np.asarray(meta.get("delays_s", np.zeros(len(meta["synapses"]))), dtype=float).reshape(-1)
    pre, post, group, weights, plastic = [], [], [], [], []
    for k, (a, b) in enumerate(meta["synapses"]):
        if delays.size and delays[k] > 0:
            raise ValueError(f"synapse {a}->{b}: delay_s = {delays[k]} s; the fixed_point backend delivers every "
                             f"spike one step after it is emitted (delay_s = 0)")
        rule = plastic_rules.get((a, b))
        node_name = rule["node"] if rule else f"{pop_of[a]}_to_{pop_of[b]}"
        node = graph.nodes.get(node_name)
        if not isinstance(node, nir.Linear):
            raise ValueError(f"NIR graph: synapse {a}->{b} should be in a Linear node {node_name!r}")
        col, row = channels[pop_of[a]].index(a), channels[pop_of[b]].index(b)
        j = names.index(b)
        pre.append(names.index(a))
        post.append(j)
        group.append(node_name)
        weights.append(float(np.asarray(node.weight)[row, col]) * arr["r"][j] / arr["tau"][j])
        if rule:
            plastic.append(_plastic_entry(k, rule, names))
    pairs = list(zip(pre, post))
    if len(set(pairs)) != len(pairs):
        raise ValueError("NIR graph: two synapses join the same pair of neurons; their weights cannot be told apart")
    return NirCircuit(names=names, dt_s=float(meta["dt_s"]), tau_s=arr["tau"], v_leak=arr["v_leak"],
                      v_threshold=arr["v_threshold"], v_reset=arr["v_reset"],
                      refractory_s=np.array([float(refractory[nm]) for nm in names]),
                      pre=np.array(pre, dtype=int), post=np.array(post, dtype=int), group=tuple(group),
                      weights=np.array(weights), plastic=tuple(plastic))
