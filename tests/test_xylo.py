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
    from snn_rat.backends.xylo import MAX_INPUTS, map_circuit, tau_of_dash

    spec, circuit = _circuit()
    xmap = map_circuit(circuit)
    assert len(xmap.inputs) == 12 <= MAX_INPUTS and xmap.hidden == ("place_0", "place_1", "place_2", "motion")
    assert xmap.outputs == ("motion",)
    s = xmap.spec
    # 100 ms -> 2^-7 per step (127.5 ms), 20 ms -> 2^-4 (15.5 ms): the nearest powers of two in log
    assert list(s["dash_mem"]) == [7, 7, 7, 4]
    assert tau_of_dash(7, 0.001) == pytest.approx(0.1275, abs=1e-4)
    for key in ("weights_in", "weights_rec", "weights_out"):
        assert s[key].min() >= -128 and s[key].max() <= 127, key
    assert np.all(s["threshold"] == xmap.scale) and 0 < xmap.scale < 2 ** 15
    # the weights Xylo holds, back in the project's units, within 5 % of the file's, the
    # largest error as the changes list it
    w = np.array(spec.initial_weights())
    err = np.abs(xmap.weights_effective - w) / w
    assert err.max() < 0.05
    assert f"largest relative weight rounding error {err.max():.2%}" in "\n".join(xmap.changes)
    text = "\n".join(xmap.changes)
    for said in ("refractory period 2 ms -> none", "dash_mem 7", "dash_mem 4", "subtraction of the threshold",
                 "no learning: color -> motion"):
        assert said in text, said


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
@pytest.mark.xfail(strict=True, reason="not met with a colour weight below threshold: Xylo's subtractive reset keeps "
                   "the overshoot and its 15.5 ms membrane follows two colour spikes otherwise than 20 ms "
                   "(docs/PORTING.md, Xylo); measured 37 against 35 spikes, 63 % within 2 ms")
def test_xylosim_gives_brian2s_motor_spikes_on_a_recorded_test_phase(xylo_test_phase):
    """Issue 34's acceptance: motion's spike count within 5 % of Brian2's and >= 90 % of
    Brian2's motion spikes with a XyloSim spike within 2 ms."""
    m = xylo_test_phase["neurons"]["motion"]
    assert abs(m["ratio"] - 1) <= 0.05, m
    assert m["within_2ms"] >= 0.9, m
