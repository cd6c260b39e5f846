"""Oja's rule: the Brian2 synapse against the numpy references, and bounded where Hebb is not."""

import brian2 as b2
import numpy as np
import pytest

from snn_rat.core import seeding
from snn_rat.backends.brian2 import OJA_ON_POST, ON_PRE_TRACE, SYNAPSE_MODEL
from snn_rat.model.oja import fixed_point, oja_rate, oja_spikes

DT = 1e-4  # fine enough that spike times on the grid barely differ from the prescribed ones
ETA, TAU = 2e-4, 0.2


def poisson(rate_fn, T, rng):
    """Spike times of an inhomogeneous Poisson process sampled on the DT grid."""
    t = np.arange(int(round(T / DT))) * DT
    return t[rng.random(t.size) < rate_fn(t) * DT]


def brian_weight(pre_t, post_t, T, w0, hebb=False, eta=ETA):
    """Drive the project's synapse model with prescribed pre and post spikes."""
    b2.prefs.codegen.target = "cython"
    dt = DT * b2.second
    pre = b2.SpikeGeneratorGroup(1, np.zeros(len(pre_t), int), pre_t * b2.second, dt=dt)
    post = b2.SpikeGeneratorGroup(1, np.zeros(len(post_t), int), post_t * b2.second, dt=dt)
    on_post = OJA_ON_POST.replace("- y * w", "") if hebb else OJA_ON_POST
    S = b2.Synapses(pre, post, SYNAPSE_MODEL, on_pre=ON_PRE_TRACE, on_post=on_post, dt=dt)
    S.connect(i=0, j=0)
    S.w, S.plastic, S.eta, S.learning = w0, 1, eta, 1
    S.w_min, S.w_max = -np.inf, np.inf
    S.taux = S.tauy = TAU * b2.second
    mon = b2.StateMonitor(S, "w", record=0, dt=0.05 * b2.second)
    net = b2.Network(pre, post, S, mon)
    net.run(T * b2.second)
    return np.asarray(mon.t / b2.second), np.asarray(mon.w[0])


def test_brian2_synapse_follows_the_spike_reference_exactly():
    rng = seeding.rng(0, "oja-test")
    T = 20.0
    pre_t = poisson(lambda t: np.full_like(t, 40.0), T, rng)
    post_t = poisson(lambda t: np.where((t % 4) < 2, 60.0, 5.0), T, rng)
    tb, wb = brian_weight(pre_t, post_t, T, w0=0.1)
    _, wr = oja_spikes(0.1, pre_t, post_t, ETA, TAU, TAU, t_grid=tb)
    assert np.max(np.abs(wb - wr)) < 1e-9


def test_brian2_synapse_agrees_with_the_rate_rule_and_stays_bounded():
    rng = seeding.rng(1, "oja-test")
    T = 60.0
    pre_rate = lambda t: 30.0 + 20.0 * (t > 20)  # noqa: E731
    post_rate = lambda t: np.where(t < 40, 50.0, 25.0)  # noqa: E731
    pre_t, post_t = poisson(pre_rate, T, rng), poisson(post_rate, T, rng)
    tb, wb = brian_weight(pre_t, post_t, T, w0=0.0)
    grid = np.arange(int(T / DT)) * DT
    wr = oja_rate(0.0, pre_rate(grid), post_rate(grid), DT, ETA, TAU, TAU)
    wr_at = np.interp(tb, np.r_[grid, T], wr)
    late = tb > 5.0
    rel = np.abs(wb[late] - wr_at[late]) / wr_at[late]
    assert rel.mean() < 0.05 and rel.max() < 0.15, (rel.mean(), rel.max())
    # the rule is bounded: never far above the largest fixed point x / y of the epochs
    assert wb.max() < 1.15 * fixed_point(50.0, 25.0, TAU, TAU)
    # and it tracks the fixed point: falling post rate (t > 40 s) raises the weight
    assert wb[-1] > 1.3 * wb[np.searchsorted(tb, 40.0)]


def test_plain_hebb_grows_without_limit_where_oja_levels_off():
    rng = seeding.rng(2, "oja-test")
    T = 40.0
    pre_t = poisson(lambda t: np.full_like(t, 40.0), T, rng)
    post_t = poisson(lambda t: np.full_like(t, 40.0), T, rng)
    # eta 1e-3: learning time constant 1 / (eta tau nu^2) = 3 s, so Oja settles within T / 2
    tb, w_oja = brian_weight(pre_t, post_t, T, w0=0.0, eta=1e-3)
    _, w_hebb = brian_weight(pre_t, post_t, T, w0=0.0, hebb=True, eta=1e-3)
    q = len(tb) // 4
    third, fourth = w_oja[2 * q:3 * q].mean(), w_oja[3 * q:].mean()
    assert abs(fourth - third) < 0.1 * fourth                 # levelled off ...
    x_over_y = fixed_point(len(pre_t) / T, len(post_t) / T, TAU, TAU)  # realised rates, ~1
    assert fourth == pytest.approx(x_over_y, rel=0.15)  # ... near x / y
    assert w_hebb[-1] > 1.8 * w_hebb[2 * q] > 0               # Hebb still grows linearly
    assert w_hebb[-1] > 10 * w_oja[-1]
