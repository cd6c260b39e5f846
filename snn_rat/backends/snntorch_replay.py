"""Replay a saved run's sensor spikes through an exported NIR graph in snnTorch.

The proof that the export is faithful: the NIR file is read back from disk, each ``LIF``
node becomes an ``snntorch.Leaky`` neuron and each ``Linear`` node a ``torch.nn.Linear``;
the recorded spike trains of the sensor neurons (the graph's ``Input`` nodes) are fed in,
and the motion neuron's spikes are compared with Brian2's.  Between steps with input the
membrane only decays (``mem * beta^gap``), so ``Leaky`` is called on input steps only.

Discretisation, from the graph's metadata (NIR itself has no ``dt``): at ``dt_s``, a LIF
leaks by ``beta = exp(-dt / tau)`` per step (the exact solution Brian2 uses); a spike is
delivered one step after it is emitted (Brian2's hop), so a ``Linear`` weight ``W`` becomes
the jump ``r W / tau_post``, decayed once, ``beta r W / tau_post``; ``Leaky`` resets to zero
after a spike (``v_reset = 0``).  snnTorch's own ``import_from_nir`` (1.0.0) is not used: it
hard-codes ``dt = 1e-4`` and hangs on graphs with several ``Input`` nodes.  snnTorch has no
refractory period, so the circuit's (metadata ``refractory_s``) is not replayed.
"""

from __future__ import annotations

import json
import math

import numpy as np
import snntorch as snn
import torch

from .replay import matched_share


def topological_order(graph) -> tuple[list[str], dict[str, list[str]]]:
    """``(order, preds)``: the nodes of a feed-forward NIR ``graph`` with every node after
    the nodes that feed it, and each node's presynaptic nodes (in edge order); raises
    ``ValueError`` on a cycle.  Shared by :func:`replay` and the NeuroBench bridge
    (:func:`snn_rat.backends.neurobench_bridge.step_net`)."""
    preds: dict[str, list[str]] = {k: [] for k in graph.nodes}
    for a, b in graph.edges:
        preds[b].append(a)
    order, seen, active = [], set(), set()

    def visit(k):
        if k in seen:
            return
        if k in active:
            raise ValueError(f"the graph has a cycle through {k!r}; this replay handles feed-forward graphs")
        active.add(k)
        for p in preds[k]:
            visit(p)
        active.discard(k)
        seen.add(k)
        order.append(k)

    for k in graph.nodes:
        visit(k)
    return order, preds


def replay(graph, inputs: dict[str, np.ndarray], n_steps: int) -> dict[str, np.ndarray]:
    """Run ``graph`` for ``n_steps`` with ``inputs[name]`` the spike raster ``(n_steps, n)``
    of each ``Input`` node; returns the spike raster of every LIF node."""
    import nir

    dt = float(graph.metadata["dt_s"])
    order, preds = topological_order(graph)
    modules = torch_modules(graph, dt)
    # feed-forward graph: each node over the whole run at once, in topological order; only
    # the neurons step through time (a Linear's output is a matrix product of its input)
    full: dict[str, torch.Tensor] = {}
    out: dict[str, np.ndarray] = {}
    with torch.no_grad():
        for k in order:
            node = graph.nodes[k]
            if isinstance(node, nir.Input):
                full[k] = torch.tensor(np.asarray(inputs[k], dtype=float))
            elif isinstance(node, nir.Linear):
                src = full[preds[k][0]]
                delayed = torch.zeros_like(src)
                delayed[1:] = src[:-1]  # a spike arrives one step after it is emitted (Brian2)
                full[k] = modules[k](delayed)
            elif isinstance(node, nir.LIF):
                full[k] = _run_leaky(modules[k], sum(full[p] for p in preds[k]))
                out[k] = full[k].numpy().astype(np.int8)
            elif isinstance(node, nir.Output):
                full[k] = full[preds[k][0]]
            else:
                raise ValueError(f"node {k}: {type(node).__name__} is not supported by this replay")
    return out


def torch_modules(graph, dt: float) -> dict[str, object]:
    """Node name -> module, in float64: the snnTorch module of every ``LIF`` node (a
    ``Leaky``, leaking by ``exp(-dt / tau)`` per step of ``dt`` seconds, resetting to zero)
    and the torch module of every ``Linear`` (a bias-free ``torch.nn.Linear`` whose weight
    is the jump ``r W / tau_post`` decayed once, in units of the post neuron's ``v``);
    refuses a LIF that ``Leaky`` cannot be.  Shared by :func:`replay` and the NeuroBench
    bridge (:func:`snn_rat.backends.neurobench_bridge.step_net`)."""
    import nir

    tau_of = {k: np.asarray(n.tau, float) for k, n in graph.nodes.items() if isinstance(n, nir.LIF)}
    modules: dict[str, object] = {}
    for k, node in graph.nodes.items():
        if isinstance(node, nir.LIF):
            if not np.allclose(node.v_reset, 0.0) or not np.allclose(node.v_leak, 0.0):
                raise ValueError(f"node {k}: snnTorch's Leaky needs v_leak = v_reset = 0")
            beta = torch.tensor(np.exp(-dt / tau_of[k]), dtype=torch.float64)
            thr = np.unique(node.v_threshold)
            if thr.size != 1:
                raise ValueError(f"node {k}: snnTorch's Leaky takes one threshold per layer")
            modules[k] = snn.Leaky(beta=beta, threshold=float(thr[0]), reset_mechanism="zero",
                                   reset_delay=False)
        elif isinstance(node, nir.Linear):
            post = next(b for a, b in graph.edges if a == k)
            post_node = graph.nodes[post]
            scale = np.asarray(post_node.r, float) / tau_of[post] * np.exp(-dt / tau_of[post])
            lin = torch.nn.Linear(node.weight.shape[1], node.weight.shape[0], bias=False).double()
            lin.weight.data = torch.tensor(np.asarray(node.weight) * scale[:, None], dtype=torch.float64)
            modules[k] = lin
    return modules


def _run_leaky(leaky, drive: torch.Tensor) -> torch.Tensor:
    """The spikes ``(n_steps, n)`` of a ``Leaky`` layer from rest under ``drive``.  Leaky is
    called on every step with input; in between, with no input and the membrane below
    threshold, a step only multiplies it by beta."""
    mem = torch.zeros(drive.shape[1], dtype=torch.float64)
    spikes = torch.zeros_like(drive)
    active = torch.nonzero(drive.abs().sum(dim=1) > 0).flatten().tolist()
    last = -1
    for step in active:
        mem = mem * leaky.beta ** (step - last - 1)
        spk, mem = leaky(drive[step], mem)
        spikes[step] = spk
        last = step
    return spikes


def raster_from_trains(trains: list[np.ndarray], dt: float, n_steps: int) -> np.ndarray:
    """Spike raster ``(n_steps, len(trains))`` from spike times (s), one train per column."""
    r = np.zeros((n_steps, len(trains)), dtype=np.int8)
    for col, times in enumerate(trains):
        steps = np.rint(np.asarray(times) / dt).astype(int)
        r[steps[steps < n_steps], col] = 1
    return r


def compare(brian_times: np.ndarray, other_times: np.ndarray, tol_s: float = 0.002) -> dict:
    """Spike counts and the fraction of Brian2's spikes with a match within ``tol_s``."""
    a, b = np.asarray(brian_times), np.asarray(other_times)
    matched = matched_share(a, b, tol_s)
    return {"brian2_spikes": int(a.size), "replay_spikes": int(b.size),
            "count_ratio": (b.size / a.size) if a.size else math.nan, "matched_within_tol": matched,
            "tol_s": tol_s}


def channels(graph) -> dict[str, list[str]]:
    """The neuron names of each ``Input`` and ``LIF`` node, in channel order (metadata
    ``channels``; files written before it name ``populations``)."""
    meta = graph.metadata
    text = meta.get("channels", meta.get("populations"))
    return json.loads(text.decode() if isinstance(text, bytes) else text)


def sensor_rasters(graph, phase, dt: float) -> tuple[dict[str, np.ndarray], int]:
    """The recorded spikes of a saved phase as the raster ``(n_steps, n)`` of each
    ``Input`` node of ``graph``, and ``n_steps``."""
    chans = channels(graph)
    trains = phase.spike_trains()
    t = phase.t
    duration = float(t[-1] + (t[1] - t[0])) if len(t) > 1 else 0.0
    n_steps = int(round(duration / dt))
    inputs = {k: raster_from_trains([trains[n] for n in members], dt, n_steps)
              for k, members in chans.items() if k in graph.nodes and type(graph.nodes[k]).__name__ == "Input"}
    return inputs, n_steps


def replay_run_phase(graph, phase) -> dict:
    """Replay one saved phase (a :class:`~snn_rat.results.store.PhaseView`) through
    ``graph`` and compare every exported neuron's spikes with Brian2's (by name).  The
    graph's weights must be those of the phase: a phase without plasticity, exported at
    its weight."""
    dt = float(graph.metadata["dt_s"])
    chans = channels(graph)
    inputs, n_steps = sensor_rasters(graph, phase, dt)
    trains = phase.spike_trains()
    out = replay(graph, inputs, n_steps)
    res: dict = {"duration_s": n_steps * dt}
    for node, raster in out.items():
        for col, name in enumerate(chans[node]):
            res[name] = compare(trains[name], np.flatnonzero(raster[:, col]) * dt)
    return res
