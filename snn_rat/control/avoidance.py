"""The avoidance controller: the motion neuron's spikes and the percept to wheel speeds.

Each tick it reads the spike counts of the tick just simulated, names the cause of an
avoidance from which bound inputs spiked (``vibration`` before ``color``, else
``other``), turns away from the most salient bound colour it sees, and steps the
explore / avoid state machine of :mod:`snn_rat.control.behaviour`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import behaviour as bh

CAUSES = ("vibration", "color")  # checked in this order; no spike of either: "other"
MODE_CODE = {m: i for i, m in enumerate(bh.MODES)}


@dataclass(frozen=True)
class AvoidanceController:
    """``motion_idx``: the neuron bound to the avoidance actuator; ``cause_idx``: cause ->
    indices of the input neurons whose spikes name it."""

    spec: bh.BehaviourSpec
    cruise_m_s: float
    wheel_separation_m: float
    motion_idx: int
    cause_idx: dict[str, tuple[int, ...]]

    def cue_bearing(self, colors: dict) -> float:
        """Bearing (rad) of the bound colour covering most of the frame; NaN if none shows."""
        best, bearing = 0.0, math.nan
        for blob in colors.values():
            if blob.fraction > best:
                best, bearing = blob.fraction, blob.bearing_rad
        return bearing

    def step(self, state: bh.BehaviourState, counts: np.ndarray, colors: dict, wall: tuple[float, float],
             dt_s: float, rng: np.random.Generator, orient: bool = False):
        """Returns ``(state, left, right, event)``: wheel surface speeds (m/s) and the
        avoidance started this tick, if any; ``orient``: the pose is not known (turn on
        the spot to find the landmarks)."""
        spikes = {c: sum(counts[i] for i in self.cause_idx.get(c, ())) for c in CAUSES}
        state, v, w, event = bh.step(state, counts[self.motion_idx], spikes["vibration"], spikes["color"],
                                     self.cue_bearing(colors), wall, dt_s, self.spec, rng, self.cruise_m_s,
                                     orient)
        left, right = bh.wheels(v, w, self.wheel_separation_m)
        return state, left, right, event
