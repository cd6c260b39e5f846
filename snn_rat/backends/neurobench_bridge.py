"""NeuroBench's own ``static`` and ``workload`` metrics over the snnTorch import of an
exported circuit (run inside the NeuroBench side environment by
:func:`snn_rat.analysis.neurobench_env.run_bridge`).

``python -m snn_rat.backends.neurobench_bridge --nir FILE.nir --inputs IN.npz --out OUT``:
``IN.npz`` holds ``n_steps`` and ``input/NODE`` (each ``Input`` node's raster ``(n_steps,
n)``); ``OUT.json`` gets NeuroBench's results (``Footprint``, ``ConnectionSparsity``,
``ActivationSparsity``, ``SynapticOperations``) and the versions, ``OUT.npz`` the replay's
spikes of every LIF node (``spikes/NODE``).

The model is :func:`step_net`: the torch modules of
:func:`snn_rat.backends.snntorch_replay.torch_modules`
(a ``torch.nn.Linear`` per ``Linear`` node, an ``snntorch.Leaky`` per ``LIF`` node) in
float32, stepped once per time step as NeuroBench's ``SNNTorchModel`` steps a network: at
step ``t`` every ``Leaky`` takes what its ``Linear`` nodes computed at ``t - 1`` (Brian2's
one-step hop), then every ``Linear`` takes its presynaptic spikes of step ``t``, so each
spike passes through its ``Linear`` exactly once, in the step it is emitted, which is where
NeuroBench counts it.
"""

from __future__ import annotations

import argparse
import json

import numpy as np


def step_net(graph):
    """The circuit of ``graph`` as a ``torch.nn.Module`` stepped one time step per call:
    ``net(x) -> (spikes of the last LIF node, None)`` with ``x`` ``(batch, sum of the Input
    nodes' sizes)`` in the order of :func:`input_order`."""
    import nir
    import torch

    from .snntorch_replay import topological_order, torch_modules

    dt = float(graph.metadata["dt_s"])
    order, preds = topological_order(graph)
    mods = torch_modules(graph, dt)
    inputs = [k for k in order if isinstance(graph.nodes[k], nir.Input)]
    sizes = {k: int(np.prod(np.asarray(graph.nodes[k].input_type["input"]))) for k in inputs}
    linears = [k for k in order if isinstance(graph.nodes[k], nir.Linear)]
    lifs = [k for k in order if isinstance(graph.nodes[k], nir.LIF)]

    class StepNet(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.lin = torch.nn.ModuleDict({k: mods[k].float() for k in linears})
            self.lif = torch.nn.ModuleDict({k: mods[k] for k in lifs})
            for m in self.lif.values():
                m.beta = m.beta.float() if torch.is_tensor(m.beta) else m.beta
            self.reset()

        def reset(self):
            self.mem = {k: None for k in lifs}
            self.pending = {k: None for k in linears}
            self.spikes = {}

        def forward(self, x):
            spk, at = {}, 0
            for k in inputs:
                spk[k] = x[:, at:at + sizes[k]]
                at += sizes[k]
            for k in lifs:
                n = graph.nodes[k].tau.size
                drive = torch.zeros(x.shape[0], n, dtype=torch.float32)
                for p in preds[k]:
                    if self.pending[p] is not None:
                        drive = drive + self.pending[p]
                if self.mem[k] is None:
                    self.mem[k] = torch.zeros_like(drive)
                spk[k], self.mem[k] = self.lif[k](drive, self.mem[k])
                self.spikes.setdefault(k, []).append(spk[k].detach().clone())
            for k in linears:
                self.pending[k] = self.lin[k](spk[preds[k][0]])
            return spk[lifs[-1]], None

    return StepNet(), inputs, lifs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m snn_rat.backends.neurobench_bridge")
    ap.add_argument("--nir", required=True)
    ap.add_argument("--inputs", required=True)
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    import importlib.metadata as md

    import nir
    import torch
    from neurobench.benchmarks import Benchmark
    from neurobench.metrics.static import ConnectionSparsity, Footprint
    from neurobench.metrics.workload import ActivationSparsity, SynapticOperations
    from neurobench.models import SNNTorchModel

    graph = nir.read(args.nir)
    net, inputs, lifs = step_net(graph)
    with np.load(args.inputs) as f:
        n_steps = int(f["n_steps"])
        x = np.concatenate([f[f"input/{k}"].astype(np.float32) for k in inputs], axis=1)
    data = torch.tensor(x[None, :n_steps])                                  # (batch 1, steps, channels)
    loader = torch.utils.data.DataLoader(torch.utils.data.TensorDataset(data, torch.zeros(1)), batch_size=1)
    model = SNNTorchModel(net)
    bench = Benchmark(model, loader, [], [], [[Footprint, ConnectionSparsity], [ActivationSparsity, SynapticOperations]])
    results = bench.run(quiet=True)
    spikes = {k: torch.cat(v).numpy().astype(np.int8) for k, v in net.spikes.items()}
    out = {"results": {k: (v if not isinstance(v, dict) else {kk: float(vv) for kk, vv in v.items()})
                       for k, v in results.items()},
           "versions": {p: md.version(p) for p in ("neurobench", "torch", "snntorch", "nir")},
           "n_steps": n_steps, "inputs": inputs, "lifs": lifs,
           "parameters": {name: [list(p.shape), str(p.dtype)] for name, p in net.named_parameters()},
           "buffers": {name: [list(b.shape), str(b.dtype)] for name, b in net.named_buffers()}}
    with open(args.out + ".json", "w") as fh:
        json.dump(out, fh, indent=1, default=float)
    np.savez(args.out + ".npz", **{f"spikes/{k}": v for k, v in spikes.items()})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
