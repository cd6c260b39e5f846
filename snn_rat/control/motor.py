"""The motor controller: wheel speeds from the spikes of motor neurons only.

For a circuit that decides what the robot does (bindings with ``turn_left`` and
``turn_right`` actuators, and optionally ``escape``): each tick it reads the spike counts
of the neurons bound to those actuators, the LiDAR wall reflex, its own state and its own
random stream, and nothing else: not the input neurons, not the weights, not the camera
percept, not the pose.

- An avoidance starts when the motor neurons together fire at least ``trigger_spikes``
  in a tick while the robot explores (:mod:`snn_rat.control.behaviour`).
- Its direction: towards the side whose turn neurons fired more in that tick
  (``turn_left`` counter-clockwise); a tie turns a random side (the controller's stream),
  and so does every avoidance of a circuit bound to ``escape`` alone (it says when, not
  which way).
- Its angle: drawn from ``turn_deg``; it backs up first for ``backup_s`` when an
  ``escape`` neuron fired in the tick.

Reflexes, not learned, named as such: the LiDAR wall reflex (slow down and steer to the
freer side near a wall, :func:`snn_rat.perception.lidar.wall_steer`) and ``orient`` (turn
on the spot while the localiser has not found the robot).

The cause of an avoidance (:func:`snn_rat.control.avoidance.attribute` over the inputs
onto the motor neurons) is named after the decision, for the run's events, figures and
analysis only: it changes no wheel command (``tests/test_motor_control.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import behaviour as bh
from .avoidance import attribute, inputs_onto, weights_onto


@dataclass(frozen=True)
class MotorController:
    """``left_idx``, ``right_idx``, ``escape_idx``: the neurons bound to ``turn_left``,
    ``turn_right`` and ``escape``.  For the events' cause only: ``cause_idx`` (cause ->
    input neurons), ``w_static`` (each neuron's fixed weight onto the motor neurons, summed)
    and ``plastic_in`` (``(slot, neuron)`` of each plastic synapse onto a motor neuron)."""

    spec: bh.BehaviourSpec
    cruise_m_s: float
    wheel_separation_m: float
    left_idx: tuple[int, ...]
    right_idx: tuple[int, ...]
    escape_idx: tuple[int, ...] = ()
    cause_idx: dict | None = None
    w_static: tuple[float, ...] = ()
    plastic_in: tuple[tuple[int, int], ...] = ()

    @classmethod
    def for_circuit(cls, circuit, bindings, cause_idx: dict[str, tuple[int, ...]], **kw) -> "MotorController":
        """The controller of ``circuit`` with the motor neurons ``bindings`` name."""
        idx = {a: tuple(circuit.index(k) for k in bindings.motor(a)) for a in ("turn_left", "turn_right", "escape")}
        w, p_in = inputs_onto(circuit, set(idx["turn_left"] + idx["turn_right"] + idx["escape"]))
        return cls(left_idx=idx["turn_left"], right_idx=idx["turn_right"], escape_idx=idx["escape"],
                   cause_idx=cause_idx, w_static=w, plastic_in=p_in, **kw)

    @property
    def motor_idx(self) -> tuple[int, ...]:
        """Every neuron the controller reads."""
        return self.left_idx + self.right_idx + self.escape_idx

    def decide(self, state: bh.BehaviourState, counts: np.ndarray, wall: tuple[float, float], dt_s: float,
               rng: np.random.Generator, orient: bool = False):
        """The tick's decision from the motor counts alone: ``(state, left, right, spikes)``,
        wheel speeds (m/s) and the motor spikes that started an avoidance (0: none)."""
        n_left = int(sum(counts[i] for i in self.left_idx))
        n_right = int(sum(counts[i] for i in self.right_idx))
        n_escape = int(sum(counts[i] for i in self.escape_idx))
        total = n_left + n_right + n_escape
        side = 1.0 if n_left > n_right else -1.0 if n_right > n_left else 0.0
        state, v, w, started = bh.motor_step(state, total, n_escape > 0, side, wall, dt_s, self.spec, rng,
                                             self.cruise_m_s, orient)
        left, right = bh.wheels(v, w, self.wheel_separation_m)
        return state, left, right, (total if started else 0)

    def cause(self, counts: np.ndarray, plastic_weights) -> str:
        """What delivered the motor neurons' charge this tick (for the record only)."""
        return attribute(counts, weights_onto(self.w_static, self.plastic_in, plastic_weights), self.cause_idx or {})

    def step(self, state: bh.BehaviourState, counts: np.ndarray, colors: dict, wall: tuple[float, float],
             dt_s: float, rng: np.random.Generator, orient: bool = False, plastic_weights=(),
             respond_to: tuple[str, ...] | None = None, pose=None):
        """The loop's call, as :meth:`snn_rat.control.avoidance.AvoidanceController.step`:
        ``(state, left, right, event)``.  The decision is :meth:`decide`'s, from the motor
        counts, the wall reflex and ``orient``; ``colors``, ``respond_to`` and ``pose`` are
        not read, and the counts of other neurons and ``plastic_weights`` only name the
        event's cause."""
        if len(counts) != len(self.w_static):
            raise ValueError(f"{len(counts)} spike counts for a controller of {len(self.w_static)} neurons")
        state, left, right, spikes = self.decide(state, counts, wall, dt_s, rng, orient)
        event = (bh.Avoidance(self.cause(counts, np.asarray(plastic_weights, dtype=float)), spikes)
                 if spikes else None)
        return state, left, right, event
