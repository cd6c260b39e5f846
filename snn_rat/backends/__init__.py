"""Neural backends behind one protocol; the loop never names a simulator.

A backend is built from a :class:`~snn_rat.model.circuit.CircuitSpec`, then for each
phase: ``reset(weights, learning)``; ``run(duration_s, tick, tick_period_s)`` simulates
the phase in one go, calling ``tick(t_s)`` at the start of every control period, inside
which the loop reads ``take_spike_counts()`` (spikes of each neuron since the last call)
and writes ``set_drives(values)``.  ``weights()`` gives every synapse's weight in spec
order, ``plastic_weights()`` those of the ``[[plastic]]`` synapses, ``snapshot()`` the
full state (membranes, traces, weights) as arrays.  ``run`` returns the phase's spikes.
``stop()``, called from the tick, ends the current ``run`` after the time step under way
(the loop's stop at the end of a tick); a ``run`` that ends early for any other reason
raises :class:`KeyboardInterrupt`, so a cut phase is never taken for a whole one.

Backends, registered in :data:`BACKENDS` (name -> ``"module:class"``) and built only by
:func:`make_backend`: ``brian2`` (:mod:`snn_rat.backends.brian2`, the only module
importing brian2); ``fixed_point`` (:mod:`snn_rat.backends.fixed_point`: the circuit of a
NIR file in a neuromorphic chip's integer arithmetic, learning included, its format the
experiment's ``[fixed_point]`` table, :class:`FixedPointFormat`); ``loihi2``
(:mod:`snn_rat.backends.loihi2`: the same in the arithmetic of Lava's fixed-point
process models); ``xylo`` (:mod:`snn_rat.backends.xylo_loop`: the frozen circuit on
SynSense's ``XyloSim`` in its side environment, frozen phases only).  An experiment names one with ``circuit_backend``; ``fixed_point`` with
``fixed_point.preset = "loihi2"`` is the ``loihi2`` backend.  Adding a backend is one
module here and one line in :data:`BACKENDS`; nothing outside this package imports a
backend's module (``tests/test_architecture.py``).

A process that runs backends in a thread other than its main one (a Dask worker runs its
tasks in a worker thread) calls :func:`prepare_worker` in its main thread first: some
simulators must be imported there (Brian2 installs a SIGINT handler at import, which
only the main thread may do).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Callable, Protocol, runtime_checkable

import numpy as np

from ..core.registry import load_entry

BACKENDS = {"brian2": "snn_rat.backends.brian2:Brian2Backend",
            "fixed_point": "snn_rat.backends.fixed_point:FixedPointBackend",
            "loihi2": "snn_rat.backends.loihi2:Loihi2Backend",
            "xylo": "snn_rat.backends.xylo_loop:XyloBackend"}
# backends built from the circuit's NIR file (graph=), with a format (fmt=) and a seed
FROM_NIR = ("fixed_point", "loihi2")
# backend modules to import in a process's main thread before a run in another thread
MAIN_THREAD_IMPORTS = ("snn_rat.backends.brian2",)


@dataclass
class SpikeTrains:
    """Spikes of one run: neuron indices and times (s, from the start of the run)."""

    i: np.ndarray
    t: np.ndarray


@runtime_checkable
class Backend(Protocol):
    dt_s: float
    names: tuple[str, ...]

    def reset(self, weights: np.ndarray | None = None, learning: bool = False) -> None: ...

    def run(self, duration_s: float, tick: Callable[[float], None] | None = None,
            tick_period_s: float | None = None) -> SpikeTrains: ...

    def take_spike_counts(self) -> np.ndarray: ...

    def set_drives(self, values: np.ndarray) -> None: ...

    def weights(self) -> np.ndarray: ...

    def plastic_weights(self) -> np.ndarray: ...

    def snapshot(self) -> dict[str, np.ndarray]: ...

    def stop(self) -> None: ...


@dataclass(frozen=True)
class BuildContext:
    """What a run hands a backend's factory, ``Cls.build(spec, ctx)``: the neural time step
    (s; ``None``: the circuit's), the control period (s), the run's seed, the experiment's
    tables by name (``sections["fixed_point"]``: the ``[fixed_point]`` table, a
    :class:`FixedPointFormat`), each backend reading its own, and ``graph()``, which writes
    the circuit as a NIR file (the run folder's ``circuit.nir``) and reads it back, for a
    backend built from NIR."""

    tick_period_s: float
    dt_s: float | None = None
    seed: int = 0
    sections: dict = field(default_factory=dict)
    graph: Callable[[], object] | None = None

    def nir_graph(self, backend: str):
        """The circuit's NIR graph (``graph()``), or a clear error naming ``backend``."""
        if self.graph is None:
            raise ValueError(f"the {backend} backend is built from the circuit's NIR graph, and the run gave none")
        return self.graph()


def build_backend(name: str, spec, ctx: BuildContext) -> Backend:
    """Build the experiment's backend ``name`` (a key of :data:`BACKENDS`, after
    :func:`resolve_backend` with the ``[fixed_point]`` table) for ``spec``: its class's
    factory ``build(spec, ctx)`` reads what it needs from ``ctx``."""
    cls = load_entry(BACKENDS, resolve_backend(name, ctx.sections.get("fixed_point")), "backend")
    return cls.build(spec, ctx)


def resolve_backend(name: str, fmt=None) -> str:
    """The registered backend an experiment's ``circuit_backend`` and ``[fixed_point]``
    format name: ``fixed_point`` with the ``loihi2`` preset is ``loihi2``."""
    if name == "fixed_point" and getattr(fmt, "preset", None) == "loihi2":
        return "loihi2"
    return name


def make_backend(name: str, spec, *, dt_s: float | None = None, **options) -> Backend:
    """Build backend ``name`` (a key of :data:`BACKENDS`, after :func:`resolve_backend`
    with ``options["fmt"]``) for ``spec``; ``options`` go to its constructor (the
    :data:`FROM_NIR` backends: ``graph``, ``fmt``, ``seed``, ``tick_period_s``)."""
    cls = load_entry(BACKENDS, resolve_backend(name, options.get("fmt")), "backend")
    return cls(spec, dt_s=dt_s, **options)


def prepare_worker() -> None:
    """Import, in the calling thread (a worker process's main thread, before its first
    task), every backend module that must be imported there (:data:`MAIN_THREAD_IMPORTS`:
    Brian2 installs its SIGINT handler at import, which only the main thread may do)."""
    for module in MAIN_THREAD_IMPORTS:
        importlib.import_module(module)


def __getattr__(name):
    # the [fixed_point] table's dataclass, for the experiment's schema, without importing
    # the backend's module before it is asked for
    if name == "FixedPointFormat":
        return getattr(importlib.import_module(".fixed_point", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
