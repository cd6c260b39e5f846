"""The exported NIR file run by the toolchains' own importers: snnTorch's
``import_from_nir`` and Norse's ``from_nir``, fed the recorded sensor spikes of a run.

Both importers build a torch module from the graph (``nirtorch``) that is called once per
time step, ``out, state = module(x_t, state)``.  What each does with a NIR ``LIF``
(``tau dv/dt = (v_leak - v) + r I``, spikes as unit-area Dirac deltas), read from their
source (snnTorch 1.0.0 ``snntorch/import_nir.py``, Norse 1.1.0
``norse/torch/utils/import_nir.py``, nirtorch 2.6):

- **Norse**: ``LIFBoxCell`` at the ``dt`` passed to ``from_nir``, forward Euler
  ``v <- v + dt/tau (v_leak - v + I)``, spike when ``v > v_th``, reset to 0 in the same
  step; ``I = W x``.  A unit-area delta in a step of ``dt`` is ``x = 1/dt`` for that step,
  which gives the jump ``W / tau`` of the NIR equation (``r = 1``).  The leak per step is
  ``1 - dt/tau`` instead of ``exp(-dt/tau)`` (0.950 vs 0.951 at tau = 20 ms, dt = 1 ms).
- **snnTorch**: ``snn.Leaky`` with ``dt = 1e-4`` fixed inside the importer (no argument),
  ``beta = 1 - dt/tau``, and the threshold divided by ``r dt / tau`` of the node's first
  neuron only (``np.unique(...)[0]``): a node whose neurons have different ``tau`` gets the
  wrong threshold for all but one of them.  Called at 0.1 ms per step with ``x = 1/dt``
  it is the NIR equation for the neurons whose ``tau`` is the first; the circuit's single
  ``LIF`` node mixes tau = 100 ms (place) and 20 ms (motion), so motion's threshold is
  5 x too high.  :func:`patch_snntorch` sets each neuron's ``beta = exp(-dt/tau)`` and
  threshold ``v_th tau / (r dt)`` at the circuit's ``dt`` after the import, which is what
  the importer would do with a settable ``dt`` and per-neuron scaling.

Timing: in both executors a spike reaches the next node in the same call, while Brian2
delivers it one step later; the sensor spikes of step ``k`` are therefore fed at step
``k + 1`` (``Input -> Linear -> LIF`` is one hop, as in Brian2).  Neither importer models
the refractory period (``metadata["refractory_s"]``).
"""

from __future__ import annotations

import contextlib
import io
import math
import warnings

import numpy as np
import torch

from .snntorch_replay import channels, compare, sensor_rasters

SNNTORCH_DT = 1e-4   # hard-coded in snntorch 1.0.0 import_nir.py


def _single(graph) -> tuple[str, str]:
    ins = [k for k, n in graph.nodes.items() if type(n).__name__ == "Input"]
    outs = [k for k, n in graph.nodes.items() if type(n).__name__ == "Output"]
    if len(ins) != 1 or len(outs) != 1:
        raise ValueError(f"the importers take one Input and one Output node (this graph has {ins} and {outs}); "
                         f"export with layout 'single'")
    return ins[0], outs[0]


def _lif_name(graph) -> str:
    lifs = [k for k, n in graph.nodes.items() if type(n).__name__ == "LIF"]
    if len(lifs) != 1:
        raise ValueError(f"expected one LIF node (got {lifs})")
    return lifs[0]


def load_norse(graph, dt: float):
    """``norse.torch.from_nir(graph, dt=dt)``; returns ``(module, messages)`` where
    ``messages`` are the warnings and log lines the import emitted."""
    import logging

    import norse.torch

    _single(graph)
    records: list[str] = []

    class Keep(logging.Handler):
        def emit(self, record):
            records.append(record.getMessage())

    handler = Keep(level=logging.WARNING)
    root = logging.getLogger()
    root.addHandler(handler)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            module = norse.torch.from_nir(graph, dt=dt)
    finally:
        root.removeHandler(handler)
    return module, records + [f"{w.category.__name__}: {w.message}" for w in caught]


def load_snntorch(graph):
    """``snntorch.import_nir.import_from_nir(graph)`` (on a copy: the importer rewrites
    the graph it is given); returns ``(module, messages)`` with what it printed or warned."""
    import copy

    from snntorch.import_nir import import_from_nir

    _single(graph)
    out = io.StringIO()
    with warnings.catch_warnings(record=True) as caught, contextlib.redirect_stdout(out):
        warnings.simplefilter("always")
        module = import_from_nir(copy.deepcopy(graph))
    lines = [ln for ln in out.getvalue().splitlines() if ln.strip()]
    return module, lines + [f"{w.category.__name__}: {w.message}" for w in caught]


def patch_snntorch(module, graph, dt: float) -> None:
    """Give the imported ``Leaky`` the circuit's step: ``beta = exp(-dt / tau)`` and the
    threshold ``v_th tau / (r dt)`` per neuron (see the module text)."""
    name = _lif_name(graph)
    node = graph.nodes[name]
    tau, r = np.asarray(node.tau, float), np.asarray(node.r, float)
    leaky = getattr(module, name)
    leaky.beta = torch.tensor(np.exp(-dt / tau), dtype=torch.float32)
    leaky.threshold = torch.tensor(np.asarray(node.v_threshold, float) * tau / (r * dt), dtype=torch.float32)


def step_module(module, x: np.ndarray, reset=None) -> np.ndarray:
    """Call ``module`` once per row of ``x`` (``(n_steps, n_in)``) as nirtorch modules are
    called, ``out, state = module(x_t, state)``; returns the outputs ``(n_steps, n_out)``."""
    if reset is not None:
        reset(module)
    state = None
    rows = []
    with torch.no_grad():
        for xt in torch.tensor(x, dtype=torch.float32):
            out, state = module(xt, state)
            if isinstance(out, (tuple, list)):
                out = out[0]
            rows.append(out.detach().reshape(-1).numpy().copy())
    return np.array(rows)


def _feed(graph, phase, dt: float, upsample: int = 1, seconds: float | None = None) -> tuple[np.ndarray, int]:
    """The sensor raster of a phase (or of its first ``seconds``) as Dirac deltas at step
    ``dt / upsample``: one step later (Brian2's hop), amplitude ``upsample / dt``."""
    name, _ = _single(graph)
    inputs, n = sensor_rasters(graph, phase, dt)
    if seconds is not None:
        n = min(n, int(round(seconds / dt)))
    raster = inputs[name][:n].astype(np.float32)
    x = np.zeros((n * upsample, raster.shape[1]), dtype=np.float32)
    shifted = np.zeros_like(raster)
    shifted[1:] = raster[:-1]
    x[::upsample] = shifted * (upsample / dt)
    return x, n


def run_importer(graph, phase, importer: str, *, patched: bool = False, seconds: float | None = None) -> dict:
    """Run a saved phase's sensor spikes through ``importer`` (``"norse"`` or
    ``"snntorch"``; ``patched``: snnTorch with :func:`patch_snntorch`, stepped at the
    circuit's ``dt``) and compare each exported neuron's spikes with Brian2's, over the
    phase or its first ``seconds``."""
    dt = float(graph.metadata["dt_s"])
    chans = channels(graph)[_lif_name(graph)]
    trains = phase.spike_trains()
    if seconds is not None:
        trains = {k: v[v < seconds - 1e-9] for k, v in trains.items()}
    if importer == "norse":
        module, messages = load_norse(graph, dt)
        x, n = _feed(graph, phase, dt, seconds=seconds)
        out, step = step_module(module, x), dt
    elif importer == "snntorch":
        import snntorch.utils

        module, messages = load_snntorch(graph)
        if patched:
            patch_snntorch(module, graph, dt)
            x, n = _feed(graph, phase, dt, seconds=seconds)
            step = dt
        else:
            up = int(round(dt / SNNTORCH_DT))
            if not math.isclose(up * SNNTORCH_DT, dt):
                raise ValueError(f"dt {dt} is not a whole number of snnTorch's {SNNTORCH_DT} s steps")
            x, n = _feed(graph, phase, dt, upsample=up, seconds=seconds)
            step = SNNTORCH_DT
        out = step_module(module, x, reset=snntorch.utils.reset)
    else:
        raise ValueError(f"importer must be 'norse' or 'snntorch' (got {importer!r})")
    res: dict = {"duration_s": n * dt, "messages": messages, "importer": importer, "patched": patched}
    for col, name in enumerate(chans):
        res[name] = compare(trains[name], np.flatnonzero(out[:, col] > 0) * step)
    return res
