"""Oja's rule: the rate form of the paper and the spike (trace) form the circuit runs.

Rate form (the paper): ``dw/dt = eta_r (y x - y^2 w)`` with pre rate ``x`` and post rate
``y``.  Its fixed point is ``w* = x / y``: the weight is bounded, where plain Hebb,
``dw/dt = eta_r y x``, grows without limit.

Spike form (what Brian2 and a neuromorphic learning engine run): low-pass traces of the
pre and post spikes, ``dx/dt = -x / tau_pre`` with ``x += 1`` per pre spike and
``dy/dt = -y / tau_post`` with ``y += 1`` per post spike; at each post spike, before its
own increment,

    w <- clip(w + eta (x - y w), w_min, w_max)

Averaged over Poisson spikes at rates ``nu_pre``, ``nu_post``: ``<x> = tau_pre nu_pre``,
``<y> = tau_post nu_post`` and updates arrive at rate ``nu_post``, so

    dw/dt = eta nu_post (tau_pre nu_pre - tau_post nu_post w)

which is the rate form with ``eta_r = eta tau`` when ``tau_pre = tau_post = tau``, and in
general has the fixed point ``w* = tau_pre nu_pre / (tau_post nu_post)``.
"""

from __future__ import annotations

import math

import numpy as np


def oja_rate(w0: float, pre_hz, post_hz, dt_s: float, eta: float, tau_pre_s: float,
             tau_post_s: float, w_min: float = -math.inf, w_max: float = math.inf,
             hebb: bool = False) -> np.ndarray:
    """Integrate the averaged rule over rate profiles sampled every ``dt_s`` (Hz arrays).

    Exact for piecewise-constant rates: on each step the linear ODE
    ``dw/dt = a - b w`` with ``a = eta nu_post tau_pre nu_pre``, ``b = eta tau_post nu_post^2``
    is solved in closed form.  ``hebb=True`` drops the ``-y^2 w`` term.
    """
    pre = np.asarray(pre_hz, dtype=float)
    post = np.asarray(post_hz, dtype=float)
    w = np.empty(len(pre) + 1)
    w[0] = w0
    for k in range(len(pre)):
        a = eta * post[k] * tau_pre_s * pre[k]
        b = 0.0 if hebb else eta * tau_post_s * post[k] ** 2
        if b > 0:
            wk = a / b + (w[k] - a / b) * math.exp(-b * dt_s)
        else:
            wk = w[k] + a * dt_s
        w[k + 1] = min(max(wk, w_min), w_max)
    return w


def oja_spikes(w0: float, pre_times, post_times, eta: float, tau_pre_s: float, tau_post_s: float,
               w_min: float = -math.inf, w_max: float = math.inf, t_grid=None) -> tuple[np.ndarray, np.ndarray]:
    """The spike form, event by event, in numpy: the reference for the Brian2 synapse.

    Returns the times of the post spikes and the weight after each; with ``t_grid``, the
    weight sampled at those times instead.  A pre and a post spike at the same time: the
    pre spike's trace increment counts first (Brian2's default order: ``on_pre`` before
    ``on_post`` within a time step).
    """
    events = sorted([(float(t), 0) for t in pre_times] + [(float(t), 1) for t in post_times])
    x = y = 0.0
    t_last = 0.0
    w = w0
    out_t, out_w = [], []
    for t, kind in events:
        x *= math.exp(-(t - t_last) / tau_pre_s)
        y *= math.exp(-(t - t_last) / tau_post_s)
        t_last = t
        if kind == 0:
            x += 1.0
        else:
            w = min(max(w + eta * (x - y * w), w_min), w_max)
            y += 1.0
            out_t.append(t)
            out_w.append(w)
    times, weights = np.array(out_t), np.array(out_w)
    if t_grid is None:
        return times, weights
    idx = np.searchsorted(times, np.asarray(t_grid), side="right") - 1
    return np.asarray(t_grid), np.where(idx >= 0, weights[np.maximum(idx, 0)] if len(weights) else w0, w0)


def fixed_point(pre_hz: float, post_hz: float, tau_pre_s: float, tau_post_s: float) -> float:
    """``w* = tau_pre nu_pre / (tau_post nu_post)``."""
    return tau_pre_s * pre_hz / (tau_post_s * post_hz)
