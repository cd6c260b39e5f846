"""Replay a recorded closed-loop phase through any backend, and compare two backends
spike for spike.

A closed-loop run records, per control tick, the target rate the encoder set for every
neuron (the ``rates`` stream).  :func:`recorded_drives` turns them back into the drives
``I`` the loop wrote (:func:`~snn_rat.interface.coding.drive_for_rate` with each neuron's
own LIF parameters; the rates are stored as float32, so the drives agree with the loop's
to about 1e-7).  :func:`replay` feeds them, tick by tick, to a backend with plasticity as
the phase had it, so two backends (``brian2`` and ``fixed_point``) see the same inputs
open loop; :func:`agreement` says how many of one's spikes the other has within a
tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..interface.coding import drive_for_rate
from . import SpikeTrains


def recorded_drives(run, phase: str, spec, dt_s: float | None = None) -> np.ndarray:
    """The drives ``(n_ticks, n_neurons)`` of a saved phase, from its recorded rates, for
    neurons stepped at ``dt_s`` (the run's: its experiment's ``dt_s`` or the circuit's)."""
    if dt_s is None:
        dt_s = run.config.get("experiment", {}).get("dt_s") or spec.dt_s
    rates = np.asarray(run.phase(phase).stream("rates"), dtype=float)
    if rates.shape[1] != len(spec.neurons):
        raise ValueError(f"{run.path}: phase {phase!r} records {rates.shape[1]} neurons, the circuit has "
                         f"{len(spec.neurons)}")
    out = np.zeros_like(rates)
    for i, nrn in enumerate(spec.neurons):
        out[:, i] = drive_for_rate(rates[:, i], nrn.lif(spec.lif), dt_s)
    return out


def replay(backend, drives: np.ndarray, tick_period_s: float, learning: bool,
           weights: np.ndarray | None = None) -> tuple[SpikeTrains, np.ndarray]:
    """Run ``backend`` open loop on ``drives`` (one row per tick); returns its spikes and
    the plastic weights at the start of every tick."""
    backend.reset(weights=weights, learning=learning)
    k = 0
    trace = np.zeros((len(drives), len(backend.plastic_weights())))

    def tick(_t: float) -> None:
        nonlocal k
        trace[k] = backend.plastic_weights()
        backend.set_drives(drives[k])
        k += 1

    spikes = backend.run(len(drives) * tick_period_s, tick, tick_period_s)
    return spikes, trace


@dataclass(frozen=True)
class Agreement:
    """Spikes of one neuron in a reference and another run: counts, the share of the
    reference's spikes that the other has within ``tolerance_s``, and those at the same step."""

    neuron: str
    n_reference: int
    n_other: int
    within: float
    identical: float
    tolerance_s: float

    @property
    def count_error(self) -> float:
        """``(n_other - n_reference) / n_reference`` (0 when both are silent)."""
        if self.n_reference == 0:
            return 0.0 if self.n_other == 0 else float("inf")
        return (self.n_other - self.n_reference) / self.n_reference


def nearest_distance(reference: np.ndarray, other: np.ndarray) -> np.ndarray:
    """For each time of ``reference``, the distance (s) to the nearest time of ``other``
    (both sorted; ``other`` not empty)."""
    pos = np.searchsorted(other, reference)
    after = np.abs(other[np.minimum(pos, len(other) - 1)] - reference)
    before = np.abs(other[np.maximum(pos - 1, 0)] - reference)
    return np.minimum(after, before)


def matched_share(reference: np.ndarray, other: np.ndarray, tolerance_s: float) -> float:
    """The share of ``reference``'s spike times with a time of ``other`` within
    ``tolerance_s`` (1 when both are empty, 0 when only one is)."""
    a, b = np.sort(reference), np.sort(other)
    if len(a) == 0 or len(b) == 0:
        return 1.0 if len(a) == len(b) else 0.0
    return float(np.mean(nearest_distance(a, b) <= tolerance_s + 1e-9))


def agreement(reference: SpikeTrains, other: SpikeTrains, index: int, name: str, dt_s: float,
              tolerance_s: float = 1e-3) -> Agreement:
    """How well ``other``'s spikes of neuron ``index`` follow ``reference``'s: each
    reference spike counts as matched when ``other`` has a spike within ``tolerance_s``."""
    a = np.sort(reference.t[reference.i == index])
    b = np.sort(other.t[other.i == index])
    if len(a) == 0 or len(b) == 0:
        share = 1.0 if len(a) == len(b) else 0.0
        return Agreement(name, len(a), len(b), share, share, tolerance_s)
    near = nearest_distance(a, b)
    return Agreement(name, len(a), len(b), float(np.mean(near <= tolerance_s + 1e-9)),
                     float(np.mean(near < 0.5 * dt_s)), tolerance_s)
