"""Rat-like random motion in a circular arena, for simulations without the robot.

Speed and turning are Ornstein-Uhlenbeck processes, each advanced with its exact
discretisation, so their statistics do not depend on ``dt``::

    l(t + dt)     = mu_l + (l(t) - mu_l) e^{-dt/tau_v} + sigma_l sqrt(1 - e^{-2 dt/tau_v}) xi
    speed         = exp(l)        (log-normal: always positive, mean ``mean_speed_m_s``)
    omega(t + dt) = omega(t) e^{-dt/tau_w} + sigma_w sqrt(1 - e^{-2 dt/tau_w}) xi      (rad/s)

with ``sigma_l^2 = ln(1 + cv^2)`` and ``mu_l = ln(mean) - sigma_l^2 / 2``.  The heading
integrates ``omega`` and the position moves along the mid-step heading.

Near the wall (closer than ``wall_distance_m``) and heading outwards, the heading relaxes
towards the wall's tangent with time constant ``tau_wall_s * (distance / wall_distance_m)``
(exactly, per step), so the walker turns along the wall rather than bouncing off it and
then follows it for a while: the wall-hugging (thigmotaxis) of rats in an open field.  A
hard limit keeps the body at least ``margin_m`` inside the wall, so the walk never leaves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.angles import wrap_angle


@dataclass(frozen=True)
class RandomWalkSpec:
    """Parameters of the rat-like walk (SI units in the names)."""

    arena_radius_m: float = 1.3
    mean_speed_m_s: float = 0.3
    speed_cv: float = 0.5
    tau_speed_s: float = 1.0
    turn_std_rad_s: float = 2.0
    tau_turn_s: float = 0.5
    wall_distance_m: float = 0.15
    tau_wall_s: float = 0.3
    margin_m: float = 0.03

    def validate(self, check) -> None:
        check.positive(self, "arena_radius_m", "mean_speed_m_s", "tau_speed_s", "tau_turn_s",
                       "wall_distance_m", "tau_wall_s")
        check.non_negative(self, "speed_cv", "turn_std_rad_s", "margin_m")
        check.that(self.margin_m < self.arena_radius_m / 2, "margin_m",
                   f"must be less than half the arena radius (got {self.margin_m})")


@dataclass
class Trajectory:
    """A sampled path: ``t`` (s), ``xy`` (m, shape ``(n, 2)``), ``heading`` (rad), ``speed`` (m/s)."""

    t: np.ndarray
    xy: np.ndarray
    heading: np.ndarray
    speed: np.ndarray

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0]) if len(self.t) > 1 else 0.0


def _ou_coeffs(dt: float, tau: float) -> tuple[float, float]:
    a = math.exp(-dt / tau)
    return a, math.sqrt(max(0.0, 1.0 - a * a))


def random_walk(spec: RandomWalkSpec, duration_s: float, dt_s: float, rng: np.random.Generator,
                start=(0.0, 0.0), heading: float | None = None) -> Trajectory:
    """Simulate ``duration_s`` seconds of the walk in steps of ``dt_s``, from ``start``.

    Draws from ``rng`` only (no global random state): same generator state, same path.
    """
    if dt_s <= 0 or duration_s <= 0:
        raise ValueError("duration_s and dt_s must be > 0")
    n = int(round(duration_s / dt_s)) + 1
    var_l = math.log(1.0 + spec.speed_cv ** 2)
    sig_l, mu_l = math.sqrt(var_l), math.log(spec.mean_speed_m_s) - var_l / 2
    a_v, b_v = _ou_coeffs(dt_s, spec.tau_speed_s)
    a_w, b_w = _ou_coeffs(dt_s, spec.tau_turn_s)
    noise = rng.standard_normal((n, 2))
    l = mu_l + sig_l * noise[0, 0]
    w = spec.turn_std_rad_s * noise[0, 1]
    th = rng.uniform(-math.pi, math.pi) if heading is None else float(heading)
    x, y = float(start[0]), float(start[1])
    r_max = spec.arena_radius_m - spec.margin_m
    if math.hypot(x, y) > r_max:
        raise ValueError(f"start {start} is outside the walkable disc of radius {r_max} m")
    xy = np.empty((n, 2))
    hd = np.empty(n)
    sp = np.empty(n)
    for k in range(n):
        v = math.exp(l)
        xy[k] = x, y
        hd[k] = th
        sp[k] = v
        # wall: turn towards the tangent when heading outwards close to the wall
        r = math.hypot(x, y)
        dist = spec.arena_radius_m - r
        turn = w * dt_s
        if r > 0 and dist < spec.wall_distance_m:
            phi = math.atan2(y, x)
            rel = wrap_angle(th - phi)
            if abs(rel) < math.pi / 2:  # heading outwards
                target = math.copysign(math.pi / 2, rel) if rel != 0 else math.pi / 2
                tau = spec.tau_wall_s * max(dist, 1e-3) / spec.wall_distance_m
                turn += (target - rel) * (1.0 - math.exp(-dt_s / tau))
        mid = th + turn / 2
        x_new, y_new = x + v * dt_s * math.cos(mid), y + v * dt_s * math.sin(mid)
        th = wrap_angle(th + turn)
        r_new = math.hypot(x_new, y_new)
        if r_new > r_max:  # hard limit: stay inside, slide along the wall
            x_new, y_new = x_new * r_max / r_new, y_new * r_max / r_new
            phi = math.atan2(y_new, x_new)
            rel = wrap_angle(th - phi)
            if abs(rel) < math.pi / 2:
                th = phi + math.copysign(math.pi / 2, rel if rel != 0 else 1.0)
        x, y = x_new, y_new
        l = mu_l + (l - mu_l) * a_v + sig_l * b_v * noise[k, 0]
        w = w * a_w + spec.turn_std_rad_s * b_w * noise[k, 1]
    return Trajectory(t=np.arange(n) * dt_s, xy=xy, heading=hd, speed=sp)


def path_stats(traj: Trajectory, lag_s: float = 0.5) -> dict:
    """Statistics of a sampled path that do not depend on its time step.

    Mean speed (m/s, distance over time), the mean absolute heading change per second
    (rad/s) and the standard deviation of the heading change over ``lag_s`` seconds (rad).
    """
    step = np.diff(traj.xy, axis=0)
    dist = np.hypot(step[:, 0], step[:, 1])
    heading = np.unwrap(traj.heading)
    T = traj.t[-1] - traj.t[0]
    k = max(1, int(round(lag_s / traj.dt)))
    return {"mean_speed_m_s": float(dist.sum() / T),
            "mean_abs_turn_rad_s": float(np.abs(np.diff(heading)).sum() / T),
            "heading_change_std_rad": float(np.std(heading[k:] - heading[:-k]))}
