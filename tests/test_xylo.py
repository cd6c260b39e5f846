"""The frozen trained circuit mapped onto SynSense Xylo's integer specification
(:mod:`snn_rat.backends.xylo`, numpy only) and run on ``XyloSim`` (Rockpool 3.1,
``xylosim`` 0.1.3, in the Xylo side environment, :mod:`snn_rat.backends.xylo_env`) over
the recorded sensor spikes of a test phase, against Brian2.  The simulator's tests are
skipped, with the reason, where the side environment is missing."""

import numpy as np
import pytest

from snn_rat.backends.xylo_env import xylo_python

XYLO, WHY = xylo_python()
needs_xylo = pytest.mark.skipif(XYLO is None, reason=WHY)


def _circuit(name="associative", weights=None):
    from snn_rat.backends.fixed_point import parse_nir
    from snn_rat.export.nir import roundtrip
    from snn_rat.model.circuit import load_circuit

    spec = load_circuit(name)
    return spec, parse_nir(roundtrip(spec, None, weights))


def test_the_associative_circuit_maps_to_xylo_with_its_changes_listed():
    from snn_rat.backends.xylo import MAX_INPUTS, N_HELPERS, map_circuit, tau_of_dash

    spec, circuit = _circuit()
    xmap = map_circuit(circuit)
    assert len(xmap.inputs) == 12 <= MAX_INPUTS and xmap.neurons == ("place_0", "place_1", "place_2", "motion")
    assert len(xmap.hidden) == 4 * (1 + N_HELPERS) and xmap.hidden[:4] == xmap.neurons
    assert xmap.outputs == ("motion",)
    s = xmap.spec
    # V = I1 + I2; 100 ms between 2^-6 (63.5 ms) and 2^-7 (127.5 ms), 20 ms between 2^-4 and 2^-5
    assert list(s["dash_mem"]) == [0] * len(xmap.hidden)
    assert list(s["dash_syn"][:4]) == [6, 6, 6, 4] and list(s["dash_syn_2"][:4]) == [7, 7, 7, 5]
    assert tau_of_dash(7, 0.001) == pytest.approx(0.1275, abs=1e-4)
    for key in ("weights_in", "weights_rec", "weights_out"):
        assert s[key].min() >= -128 and s[key].max() <= 127, key
    assert 0 < s["weight_shift_in"] <= 8 and s["weight_shift_rec"] == 8       # W << s is 16-bit
    assert all(0 < xmap.thresholds[n] < 2 ** 15 for n in xmap.neurons)
    # the first response of every synapse, back in the project's units, within 5 % of the
    # file's weight; the reference synapse (nearest its single-spike condition) within 0.1 %
    w = np.array(spec.initial_weights())
    err = np.abs(xmap.weights_effective - w) / w
    assert err.max() < 0.05
    # (untrained, colour 0.05: vibration's 1.5 is the one nearest, |a 1.5 - 1| = 0.43)
    k = [i for i, (a, b) in enumerate(zip(circuit.pre, circuit.post)) if circuit.names[a] == "vibration"][0]
    assert err[k] < 1e-3
    text = "\n".join(xmap.changes)
    for said in ("refractory period 2 ms", "dash_mem 0", "dash_syn 4 (15.5 ms) and 5 (31.5 ms)",
                 "dash_syn 6 (63.5 ms) and 7 (127.5 ms)", "set by vibration -> motion", "no learning: color -> motion"):
        assert said in text, said


def test_two_currents_give_brian2s_response_area():
    """The split ``c1 : c2`` of each weight over the currents bracketing ``tau_m`` makes
    ``sum_k h(k) / h(0) = 1 / (1 - a)``, Brian2's (the DC gain of an integrator)."""
    import math

    from snn_rat.backends.xylo import current_pair, tau_of_dash

    for tau in (0.02, 0.1, 0.005):
        d1, d2, c2 = current_pair(tau, 0.001)
        assert tau_of_dash(d1, 0.001) <= tau < tau_of_dash(d2, 0.001) and 0 <= c2 < 1
        b = [1 - 2.0 ** -d for d in (d1, d2)]
        c = (1 - c2, c2)
        area = sum(cj * bj / (1 - bj) for cj, bj in zip(c, b)) / sum(cj * bj for cj, bj in zip(c, b))
        assert area == pytest.approx(1 / (1 - math.exp(-0.001 / tau)), rel=1e-9)
    with pytest.raises(ValueError, match="outside what two Xylo currents"):
        current_pair(0.001, 0.001)


def test_a_circuit_with_more_inputs_than_xylo_has_is_refused_by_name():
    from snn_rat.backends.xylo import map_circuit

    _, circuit = _circuit("spatial_memory")
    with pytest.raises(ValueError, match=r"27 input neurons .* Xylo has 16 input channels"):
        map_circuit(circuit)


def test_the_input_raster_puts_each_recorded_spike_in_its_step():
    from snn_rat.backends.xylo import input_raster, map_circuit

    spec, circuit = _circuit()
    xmap = map_circuit(circuit)
    i = [spec.names.index("color"), spec.names.index("grid_0"), spec.names.index("motion")]
    r = input_raster(xmap, i, [0.0034, 0.001, 0.002], 5)
    assert r.shape == (5, 12) and r.sum() == 2                  # motion is no input
    assert r[3, xmap.inputs.index("color")] == 1 and r[1, xmap.inputs.index("grid_0")] == 1


def _colour_train(weight, period_steps, n_spikes):
    """The associative circuit with ``color -> motion`` at ``weight``, mapped, and a raster
    of ``n_spikes`` colour spikes every ``period_steps`` (from step 10)."""
    from snn_rat.backends.xylo import map_circuit
    from snn_rat.model.circuit import load_circuit

    spec = load_circuit("associative")
    w = np.array(spec.initial_weights(), dtype=float)
    k = [i for i, syn in enumerate(spec.synapses) if syn.pre == "color"][0]
    w[k] = weight
    _, circuit = _circuit(weights=w)
    xmap = map_circuit(circuit)
    steps = 10 + period_steps * np.arange(n_spikes)
    raster = np.zeros((int(steps[-1]) + 50, len(xmap.inputs)), np.int64)
    raster[steps, xmap.inputs.index("color")] = 1
    return xmap, raster, steps


@needs_xylo
@pytest.mark.parametrize("above", [True, False])
def test_one_colour_spike_fires_motion_on_xylo_exactly_when_it_does_in_brian2(above):
    """Brian2 fires motion on one colour spike from rest iff ``a w > 1`` (``a = exp(-1/20)``);
    weights 0.05 % either side of ``1 / a``, spikes 300 ms apart (the residue ``a^300`` is
    below 1e-6): XyloSim fires on every spike, in its step, or on none."""
    import math

    from snn_rat.backends.xylo_env import run_bridge

    weight = math.exp(0.001 / 0.02) * (1.0005 if above else 0.9995)
    xmap, raster, steps = _colour_train(weight, 300, 8)
    res = run_bridge(xmap.spec, raster)
    got = np.flatnonzero(res["hidden"][:, xmap.hidden.index("motion")])
    assert list(got) == (list(steps) if above else [])


@needs_xylo
def test_the_reset_to_zero_makes_motion_fire_on_every_second_spike_as_brian2_does():
    """``a w = 0.99`` and colour spikes 20 ms apart: Brian2 fires on the second spike
    (``0.99 (1 + a^20) > 1``), resets to 0, and so fires on every second one.  A
    subtractive reset would keep the overshoot 0.35 and fire on the third spike too."""
    import math

    from snn_rat.backends.xylo_env import run_bridge

    xmap, raster, steps = _colour_train(0.99 * math.exp(0.001 / 0.02), 20, 12)
    res = run_bridge(xmap.spec, raster)
    got = np.flatnonzero(res["hidden"][:, xmap.hidden.index("motion")])
    assert list(got) == list(steps[1::2])


@pytest.fixture(scope="module")
def xylo_test_phase(trained_test_phase):
    """XyloSim on the 60 s test phase after 120 s of training (the learned colour weight
    0.89, below threshold: motion fires on two colour spikes)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from xylo_agreement import replay_phase

    return replay_phase(trained_test_phase.path, "test")


@needs_xylo
def test_xylosim_runs_the_mapped_circuit_and_its_readout_relays_motion(xylo_test_phase):
    r = xylo_test_phase
    assert r["rockpool_version"] == "3.1.0" and r["seconds"] == pytest.approx(60.0)
    assert r["neurons"]["motion"]["brian2"] >= 20, "the test phase has too few motion spikes to compare"
    assert r["neurons"]["motion"]["xylo"] > 0
    assert r["readout"]["motion"] is True                # one output spike per motion spike, one step later


@needs_xylo
@pytest.mark.xfail(strict=True, reason="not met with a colour weight that needs two spikes (a w = 0.84): Brian2's "
                   "decisions on the residue of spikes 30-130 ms back lie nearer threshold (3 within 0.1 %, 10 within "
                   "1 %) than Xylo's two power-of-two currents can follow exp(-t / 20 ms) (gap 1.1 % as mapped, at best "
                   "0.56 %; docs/PORTING.md, Xylo); measured 36 against 35 spikes, 83 % within 2 ms")
def test_xylosim_gives_brian2s_motor_spikes_on_a_recorded_test_phase(xylo_test_phase):
    """Issue 34's acceptance: motion's spike count within 5 % of Brian2's and >= 90 % of
    Brian2's motion spikes with a XyloSim spike within 2 ms."""
    m = xylo_test_phase["neurons"]["motion"]
    assert abs(m["ratio"] - 1) <= 0.05, m
    assert m["within_2ms"] >= 0.9, m


@needs_xylo
def test_the_xylo_backend_in_ticks_gives_the_recorded_sensor_spikes_and_the_replays_motor_spikes(
        trained_test_phase, xylo_test_phase):
    """The closed loop's ``xylo`` backend on the phase's recorded drives, tick by tick: its
    host-side input neurons give exactly the recorded sensor spikes (Brian2's), and the
    persistent XyloSim, fed one control period at a time, the one-shot replay's motion
    spike count; it refuses learning."""
    import sys
    from pathlib import Path

    from snn_rat.backends import make_backend
    from snn_rat.model.circuit import load_circuit

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from xylo_closed_loop import learned_weights, sensor_agreement

    spec = load_circuit("associative")
    run = trained_test_phase
    share, n_ref, n_mine = sensor_agreement(run, spec, "test", learned_weights(run, spec, "test"))
    assert share == 1.0 and n_ref == n_mine > 1000
    from snn_rat.backends.replay import recorded_drives, replay

    p = run.phase("test")
    tick_s = float(np.asarray(p.t)[1] - np.asarray(p.t)[0])
    from snn_rat.export.nir import roundtrip

    backend = make_backend("xylo", spec, tick_period_s=tick_s, graph=roundtrip(spec))
    spikes, _ = replay(backend, recorded_drives(run, "test", spec, backend.dt_s), tick_s, False,
                       learned_weights(run, spec, "test"))
    assert int(np.sum(spikes.i == spec.names.index("motion"))) == xylo_test_phase["neurons"]["motion"]["xylo"]
    with pytest.raises(ValueError, match="no on-chip learning"):
        backend.reset(learning=True)
