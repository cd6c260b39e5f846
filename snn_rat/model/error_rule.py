"""The error-driven rule: a local three-factor rule, a spiking form of Rescorla-Wagner.

Rescorla & Wagner (1972): on each trial every present cue's associative strength moves by
``dV_i = alpha_i beta (lambda - sum_j V_j)``: by the error between what the trial brings
(``lambda``, the unconditioned stimulus) and what the cues present predict together.  So
learning stops when the US is predicted (blocking), and a cue shown without the US loses
strength (extinction).  Oja's rule (:mod:`snn_rat.model.oja`) has no such error term.

Spike form (what Brian2, the ``fixed_point`` backend and a chip's learning engine run).
Three traces, each a low-pass filter of one neuron's spikes: the post neuron's
``dy/dt = -y / tau_post`` (``y += 1`` per post spike) and the teacher's
``dr/dt = -r / tau_teacher`` (``r += 1`` per spike of the ``teacher`` neuron: the third
factor, e.g. the bump's vibration).  At each pre spike::

    w <- clip(w + eta (gain r - y - decay w), w_min, w_max)

The prediction is the post neuron's own response ``y`` (what the cues make it do) and,
with ``decay > 0``, the cue's own weight ``decay w``; the teacher's trace ``gain r`` is
the target.  Within one time step the teacher's spike counts first, then the pre spike's
update, then the post spike's trace increment.

Why the weight term.  ``y`` counts the post neuron's spikes, and a neuron below its
threshold sends none: with ``decay = 0`` a cue shown without the US loses strength only
until it no longer fires the post neuron, and stops there (extinction "to threshold":
the cue keeps a weight just under the one that fires ``post``, and any other input that
adds to it fires it again).  Rescorla-Wagner's prediction is the cues' summed strength,
``sum_j V_j``, which a synapse cannot read; its own part ``V_i`` it can: ``decay w``.  So
the prediction is the post's response, shared by every cue onto it (what blocking needs),
plus the synapse's own strength, and a cue without the US loses strength all the way to
``w_min``, at ``eta decay`` per pre spike (a time constant of ``1 / (eta decay nu_pre)``).

Averaged over Poisson spikes at rates ``nu_pre``, ``nu_teacher``, ``nu_post``
(``<r> = tau_teacher nu_teacher``, ``<y> = tau_post nu_post``, updates at ``nu_pre``)::

    dw/dt = eta nu_pre (gain tau_teacher nu_teacher - tau_post nu_post - decay w)

which is Rescorla-Wagner in rates: the cue's rate ``nu_pre`` gates learning (a cue
absent learns nothing), and with ``decay = 0`` the weight stops where the post neuron's
rate during the cue is ``nu_post* = gain (tau_teacher / tau_post) nu_teacher``: the
teacher's rate, with ``gain = 1`` and equal time constants; with ``decay > 0`` where
``decay w* = gain tau_teacher nu_teacher - tau_post nu_post``.  Several cues onto one post neuron share one
prediction ``y``, so with ``decay = 0`` a cue already predicting the US leaves a new one
nothing to learn (blocking).  The own term works against that: with ``decay > 0`` every
cue present heads for the same ``w*``, at the rate ``eta decay nu_pre``, whatever it
learned before, so a head start fades instead of blocking (``docs/CONDITIONING.md``).
Weights at ``w_min = 0`` cannot go negative: no conditioned inhibition, so a cue that
predicts the US's absence is not learned.  On a chip's learning engine the rule is a sum
of products over the pre spike ``x0``, a post trace ``y1``, a third-factor trace and the
weight ``w`` (``docs/PORTING.md``).
"""

from __future__ import annotations

import math

import numpy as np


def error_rate(w0: float, pre_hz, teacher_hz, post_hz, dt_s: float, eta: float, tau_teacher_s: float,
               tau_post_s: float, gain: float = 1.0, w_min: float = -math.inf,
               w_max: float = math.inf, decay: float = 0.0) -> np.ndarray:
    """Integrate the averaged rule over rate profiles sampled every ``dt_s`` (Hz arrays),
    the post rate given (open loop): ``w[k+1] = clip(w[k] + dt eta nu_pre (gain tau_r nu_r
    - tau_y nu_post - decay w[k]))``."""
    pre, teach, post = (np.asarray(a, dtype=float) for a in (pre_hz, teacher_hz, post_hz))
    w = np.empty(len(pre) + 1)
    w[0] = w0
    for k in range(len(pre)):
        dw = eta * pre[k] * (gain * tau_teacher_s * teach[k] - tau_post_s * post[k] - decay * w[k]) * dt_s
        w[k + 1] = min(max(w[k] + dw, w_min), w_max)
    return w


def error_spikes(w0: float, pre_times, teacher_times, post_times, eta: float, tau_teacher_s: float,
                 tau_post_s: float, gain: float = 1.0, w_min: float = -math.inf,
                 w_max: float = math.inf, decay: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The spike form, event by event, in numpy: the reference for the backends.

    Returns the times of the pre spikes and the weight after each, from the traces
    :func:`error_traces` gives at them."""
    out_t, r, y = error_traces(pre_times, teacher_times, post_times, tau_teacher_s, tau_post_s)
    w = w0
    out_w = np.empty(len(out_t))
    for k in range(len(out_t)):
        w = min(max(w + eta * (gain * r[k] - y[k] - decay * w), w_min), w_max)
        out_w[k] = w
    return out_t, out_w


def error_traces(pre_times, teacher_times, post_times, tau_teacher_s: float,
                 tau_post_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The teacher's trace ``r`` and the post's ``y`` at each pre spike, as the update
    there reads them: returns the pre spikes' times, ``r`` and ``y``.  Events at the same
    time: the teacher's spike first, then the pre spike's update, then the post spike's
    trace increment (the order the backends keep within a time step)."""
    order = {"teacher": 0, "pre": 1, "post": 2}
    events = sorted([(float(t), order["teacher"]) for t in teacher_times]
                    + [(float(t), order["pre"]) for t in pre_times]
                    + [(float(t), order["post"]) for t in post_times])
    r = y = 0.0
    t_last = 0.0
    out_t, out_r, out_y = [], [], []
    for t, kind in events:
        r *= math.exp(-(t - t_last) / tau_teacher_s)
        y *= math.exp(-(t - t_last) / tau_post_s)
        t_last = t
        if kind == 0:
            r += 1.0
        elif kind == 1:
            out_t.append(t)
            out_r.append(r)
            out_y.append(y)
        else:
            y += 1.0
    return np.array(out_t), np.array(out_r), np.array(out_y)


def equilibrium_post_hz(teacher_hz: float, tau_teacher_s: float, tau_post_s: float, gain: float = 1.0) -> float:
    """The post rate at which the averaged rule stops: ``gain tau_teacher nu_teacher / tau_post``."""
    return gain * tau_teacher_s * teacher_hz / tau_post_s
