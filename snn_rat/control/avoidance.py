"""The avoidance controller: the motion neuron's spikes and the percept to wheel speeds.

Each tick it reads the spike counts of the tick just simulated, names the cause of an
avoidance (:func:`attribute`), turns away from the most salient bound colour it sees, and
steps the explore / avoid state machine of :mod:`snn_rat.control.behaviour`.

**The cause of an avoidance.**  The motion neuron fired in the tick because its inputs
delivered charge: an input neuron ``i`` that spiked ``n_i`` times through a synapse of
weight ``w_i`` (the jump of the motion neuron's ``v`` per spike, threshold 1) delivered
``n_i w_i``.  The cause is

- ``vibration`` if a vibration neuron spiked in the tick (the unconditioned stimulus: its
  synapse alone fires the motion neuron);
- else whichever of ``color`` and ``place`` delivered more charge,
  ``Q_c = sum over the inputs i of cause c of n_i w_i`` (a tie goes to ``color``), with the
  weights as they stand at the end of the tick;
- else ``other`` (no input of a named cause spiked: the motion neuron's own state).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.linalg import matmul
from ..spatial.place import observe_landmarks
from . import behaviour as bh

CAUSES = tuple(c for c in bh.AVOIDANCE_CAUSES if c != "other")  # "other": no input of these spiked
MODE_CODE = {m: i for i, m in enumerate(bh.MODES)}


def attribute(counts: np.ndarray, w_in: np.ndarray, cause_idx: dict[str, tuple[int, ...]]) -> str:
    """The cause of the motion neuron's spikes in a tick (the rule of the module's
    docstring): ``counts`` the tick's spike counts per neuron, ``w_in`` each neuron's weight
    onto the motion neuron (0 where it has no synapse), ``cause_idx`` cause -> neurons."""
    if any(counts[i] > 0 for i in cause_idx.get("vibration", ())):
        return "vibration"
    q = {c: float(sum(counts[i] * w_in[i] for i in cause_idx.get(c, ()))) for c in ("color", "place")}
    if q["color"] <= 0 and q["place"] <= 0:
        return "other"
    return "color" if q["color"] >= q["place"] else "place"


def inputs_onto(circuit, posts: set[int]) -> tuple[tuple[float, ...], tuple[tuple[int, int], ...]]:
    """The synapses onto the neurons ``posts`` (indices): each neuron's summed static weight
    onto them (0 where none) and ``(slot, neuron)`` of each plastic synapse onto them,
    ``slot`` its index in the backend's ``plastic_weights()``."""
    w = [0.0] * len(circuit.neurons)
    slot = {k: j for j, k in enumerate(circuit.plastic_indices())}
    p_in = []
    for k, syn in enumerate(circuit.synapses):
        if circuit.index(syn.post) not in posts:
            continue
        i = circuit.index(syn.pre)
        if k in slot:
            p_in.append((slot[k], i))
        else:
            w[i] += syn.weight
    return tuple(w), tuple(p_in)


def weights_onto(w_static, plastic_in, plastic_weights: np.ndarray) -> np.ndarray:
    """Each neuron's weight onto the posts of :func:`inputs_onto` now: its static weight plus
    the plastic weights (the backend's, now) of its plastic synapses."""
    w = np.array(w_static, dtype=float)
    for j, i in plastic_in:
        w[i] += plastic_weights[j]
    return w


def memory_centre(place_centres, w_in) -> tuple[float, float] | None:
    """The centre of the place memory: ``c = sum_i w_i c_i / sum_i w_i`` over the place
    fields' centres ``(neuron, x, y)`` (m), ``w_i = max(w_in[neuron], 0)`` each neuron's
    weight onto the motion neuron; ``None`` when no place has a weight."""
    w = np.array([max(float(w_in[i]), 0.0) for i, _, _ in place_centres])
    if not len(w) or w.sum() <= 0:
        return None
    cx, cy = matmul(w, np.array([(x, y) for _, x, y in place_centres])) / w.sum()
    return float(cx), float(cy)


@dataclass(frozen=True)
class AvoidanceController:
    """``motion_idx``: the neuron bound to the avoidance actuator; ``cause_idx``: cause ->
    indices of the input neurons whose spikes name it; ``w_static``: each neuron's fixed
    weight onto the motion neuron (0 where none); ``plastic_in``: ``(slot, neuron)`` of
    each plastic synapse onto the motion neuron, ``slot`` its index in the backend's
    ``plastic_weights()``; ``place_centres``: ``(neuron, x, y)`` of each place neuron's
    field centre (m), for a behaviour whose place-caused turns face away from the place
    memory (:meth:`memory_bearing`)."""

    spec: bh.BehaviourSpec
    cruise_m_s: float
    wheel_separation_m: float
    motion_idx: int
    cause_idx: dict[str, tuple[int, ...]]
    w_static: tuple[float, ...]
    plastic_in: tuple[tuple[int, int], ...] = ()
    place_centres: tuple[tuple[int, float, float], ...] = ()

    def __post_init__(self):
        if not self.w_static:
            raise ValueError("AvoidanceController needs each neuron's weight onto the motion neuron (w_static): "
                             "build it with AvoidanceController.for_circuit(circuit, ...)")

    @classmethod
    def for_circuit(cls, circuit, motion: str, cause_idx: dict[str, tuple[int, ...]], **kw) -> "AvoidanceController":
        """The controller of ``circuit`` with ``motion`` bound to the avoidance."""
        m = circuit.index(motion)
        w, p_in = inputs_onto(circuit, {m})
        return cls(motion_idx=m, cause_idx=cause_idx, w_static=w, plastic_in=p_in, **kw)

    def weights_in(self, plastic_weights: np.ndarray) -> np.ndarray:
        """Each neuron's weight onto the motion neuron now."""
        return weights_onto(self.w_static, self.plastic_in, plastic_weights)

    def cue_bearing(self, colors: dict) -> float:
        """Bearing (rad) of the bound colour covering most of the frame; NaN if none shows."""
        best, bearing = 0.0, math.nan
        for blob in colors.values():
            if blob.fraction > best:
                best, bearing = blob.fraction, blob.bearing_rad
        return bearing

    def memory_bearing(self, w_in: np.ndarray, pose) -> float:
        """Bearing (rad, counter-clockwise from the heading, in ``(-pi, pi]``) of the place
        memory's centre seen from ``pose = (x, y, yaw)``: the place fields' centres
        weighted by their weights onto the motion neuron now (negative weights count 0),
        ``c = sum_i w_i c_i / sum_i w_i``.  NaN without a pose, place centres or weight."""
        centre = memory_centre(self.place_centres, w_in)
        if pose is None or centre is None:
            return math.nan
        return float(observe_landmarks(pose[:2], pose[2], np.array([centre]))[1][0])

    def step(self, state: bh.BehaviourState, counts: np.ndarray, colors: dict, wall: tuple[float, float],
             dt_s: float, rng: np.random.Generator, orient: bool = False, plastic_weights=(),
             respond_to: tuple[str, ...] | None = None, pose=None):
        """Returns ``(state, left, right, event)``: wheel surface speeds (m/s) and the
        avoidance started this tick, if any; ``orient``: the pose is not known (turn on
        the spot to find the landmarks); ``plastic_weights``: the backend's, now;
        ``respond_to``: the causes that start an avoidance (every cause when ``None``);
        ``pose``: the pose estimate ``(x, y, yaw)``, or ``None`` when it is not known."""
        if len(counts) != len(self.w_static):
            raise ValueError(f"{len(counts)} spike counts for a controller of {len(self.w_static)} neurons")
        w_in = self.weights_in(np.asarray(plastic_weights, dtype=float))
        cause = attribute(counts, w_in, self.cause_idx)
        starts = counts[self.motion_idx] >= self.spec.trigger_spikes and state.mode in ("explore", "orient")
        memory = (self.memory_bearing(w_in, pose)
                  if starts and cause == "place" and self.spec.place_turn == "away_from_memory" else math.nan)
        state, v, w, event = bh.step(state, counts[self.motion_idx], cause,
                                     self.cue_bearing(colors), wall, dt_s, self.spec, rng, self.cruise_m_s,
                                     orient, respond_to, memory)
        left, right = bh.wheels(v, w, self.wheel_separation_m)
        return state, left, right, event
