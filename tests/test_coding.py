"""Encoders and decoders as pure functions, and the rate code checked on a real Brian2 LIF."""

import math

import numpy as np
import pytest

from snn_rat import behaviour as bh
from snn_rat.circuit.spec import CodingSpec, LifParams, load_circuit
from snn_rat.coding import Encoder, color_rate, drive_for_rate, lif_rate, vibration_rate

LIF = LifParams()
CODING = CodingSpec()


def test_drive_for_rate_inverts_the_lif_transfer_function():
    rates = np.array([5.0, 20.0, 40.0, 100.0, 200.0])
    assert np.allclose(lif_rate(drive_for_rate(rates, LIF), LIF), rates, rtol=1e-9)
    assert drive_for_rate(np.array([0.0]), LIF)[0] == 0.0
    assert np.all(drive_for_rate(rates, LIF) > LIF.v_threshold)


def test_vibration_is_silent_up_to_the_paper_threshold_and_fires_above_it():
    assert vibration_rate(0.2, CODING) == 0.0          # flat floor
    assert vibration_rate(4.99, CODING) == 0.0
    assert vibration_rate(5.0, CODING) == 0.0           # "exceeds 5"
    assert vibration_rate(5.01, CODING) >= CODING.vibration_rate_min_hz
    assert vibration_rate(30.0, CODING) == CODING.vibration_rate_max_hz
    assert vibration_rate(float("nan"), CODING) == 0.0


def test_colour_rate_grows_with_the_red_fraction():
    fr = np.linspace(0, 1, 21)
    r = np.array([color_rate(f, CODING) for f in fr])
    assert np.all(r[fr <= CODING.color_fraction_min] == 0)
    assert np.all(np.diff(r[fr > CODING.color_fraction_min]) >= 0)
    assert r[-1] == CODING.color_rate_max_hz


def test_encoder_drives_grid_cells_from_the_odometry_pose():
    enc = Encoder.from_spec(load_circuit("associative"))
    r = enc.rates((0.7, 0.0), vibration_peak=0.3, color_fraction=0.0)
    # grid_1..3 share a firing centre at (0.7, 0): all at their peak rate there
    assert np.allclose(r[enc.grid_idx[1:]], CODING.grid_rate_max_hz, rtol=1e-3)  # phases to 4 decimals
    assert r[enc.vibration_idx] == 0 and r[enc.color_idx] == 0
    assert enc.rates((0.7, 0.0), 9.0, 0.0, vibration_on=False)[enc.vibration_idx] == 0


def test_brian2_neuron_fires_at_the_coded_rate():
    import brian2 as b2

    from snn_rat.circuit.brian import BrianCircuit

    spec = load_circuit("associative")
    circ = BrianCircuit(spec)
    enc = Encoder.from_spec(spec)
    target = np.zeros(len(spec.neurons))
    target[enc.color_idx] = 50.0
    target[enc.grid_idx[0]] = 20.0
    circ.drive(enc.drives(target))
    spikes = circ.run(2.0)
    for k in (enc.color_idx, enc.grid_idx[0]):
        measured = np.sum(spikes.i == k) / 2.0
        assert measured == pytest.approx(target[k], rel=0.06)  # 1 ms time grid
    assert b2.prefs.codegen.target == "cython"


def test_wheels_and_avoidance_turn_away_from_the_cue():
    l, r = bh.wheels(0.2, 1.0, 0.23)
    assert l == pytest.approx(0.2 - 0.115) and r == pytest.approx(0.2 + 0.115)
    spec = bh.BehaviourSpec()
    rng = np.random.default_rng(0)
    angles = np.radians(np.arange(-135, 136))
    far = np.full(angles.shape, 2.0)
    # red seen to the left (bearing > 0): a colour-triggered turn goes right (clockwise)
    st, v, w, ev = bh.step(bh.BehaviourState(), 1, 0, 3, math.radians(10), bh.wall_steer(angles, far, spec), 0.05, spec, rng)
    assert ev.cause == "color" and st.mode == "turn" and w < 0 and v == 0
    # a bump: back off first
    st, v, w, ev = bh.step(bh.BehaviourState(), 2, 1, 0, math.nan, bh.wall_steer(angles, far, spec), 0.05, spec, rng)
    assert ev.cause == "vibration" and st.mode == "backup" and v < 0
    # no motion spike: explore at cruise speed
    st, v, w, ev = bh.step(bh.BehaviourState(), 0, 0, 0, math.nan, bh.wall_steer(angles, far, spec), 0.05, spec, rng)
    assert ev is None and v == spec.cruise_speed_m_s
    # a wall ahead: slow down and steer to the open side
    near = far.copy()
    near[np.abs(angles) < np.radians(40)] = 0.2
    near[angles > np.radians(40)] = 0.5
    st, v, w, ev = bh.step(bh.BehaviourState(), 0, 0, 0, math.nan, bh.wall_steer(angles, near, spec), 0.05, spec, rng)
    assert v < spec.cruise_speed_m_s and w < 0  # more room on the right
