"""Encoders and decoders as pure functions, and the rate code checked on a real Brian2 LIF."""

import math

import numpy as np
import pytest

from snn_rat.control import behaviour as bh
from snn_rat.core.resources import resolve
from snn_rat.interface.bindings import load_bindings
from snn_rat.interface.coding import drive_for_rate, lif_rate, ramp_rate
from snn_rat.interface.encoder import Encoder
from snn_rat.model.circuit import LifParams, load_circuit
from snn_rat.perception.lidar import wall_steer

LIF = LifParams()
BIND = load_bindings("associative")
VIB, COL = BIND.inputs["vibration"], BIND.inputs["color"]
CRUISE = 0.25


def vibration_rate(peak):
    return ramp_rate(peak, VIB.threshold_m_s2, VIB.saturation_m_s2, VIB.rate_min_hz, VIB.rate_max_hz)


def color_rate(fraction):
    return ramp_rate(fraction, COL.fraction_min, COL.fraction_max, COL.rate_min_hz, COL.rate_max_hz)


def test_drive_for_rate_inverts_the_lif_transfer_function():
    rates = np.array([5.0, 20.0, 40.0, 100.0, 200.0])
    assert np.allclose(lif_rate(drive_for_rate(rates, LIF), LIF), rates, rtol=1e-9)
    assert drive_for_rate(np.array([0.0]), LIF)[0] == 0.0
    assert np.all(drive_for_rate(rates, LIF) > LIF.v_threshold)


def test_vibration_is_silent_up_to_the_paper_threshold_and_fires_above_it():
    assert VIB.threshold_m_s2 == 5.0                     # the paper's threshold, bound in the data
    assert vibration_rate(0.2) == 0.0          # flat floor
    assert vibration_rate(4.99) == 0.0
    assert vibration_rate(5.0) == 0.0           # "exceeds 5"
    assert vibration_rate(5.01) >= VIB.rate_min_hz
    assert vibration_rate(30.0) == VIB.rate_max_hz
    assert vibration_rate(float("nan")) == 0.0


def test_colour_rate_grows_with_the_red_fraction():
    fr = np.linspace(0, 1, 21)
    r = np.array([color_rate(f) for f in fr])
    assert np.all(r[fr <= COL.fraction_min] == 0)
    assert np.all(np.diff(r[fr > COL.fraction_min]) >= 0)
    assert r[-1] == COL.rate_max_hz


def test_encoder_drives_grid_cells_from_the_pose_and_the_bound_inputs():
    spec = load_circuit("associative")
    enc = Encoder.from_bindings(spec, BIND)
    iv, ic = spec.index("vibration"), spec.index("color")
    r = enc.rates((0.7, 0.0), vibration_peak=0.3, color_fractions={"red": 0.0})
    # grid_1..3 share a firing centre at (0.7, 0): all at their peak rate there
    assert np.allclose(r[enc.grid_idx[1:4]], BIND.inputs["grid_1"].rate_max_hz, rtol=1e-3)  # phases to 4 decimals
    assert np.all(r[enc.grid_idx[4:]] < 0.9 * BIND.inputs["grid_1"].rate_max_hz)  # the other places' cells
    assert r[iv] == 0 and r[ic] == 0
    assert enc.rates((0.7, 0.0), 9.0, {}, vibration_on=False)[iv] == 0
    assert enc.rates((0.7, 0.0), 9.0, {})[iv] > 0
    assert enc.rates((0.0, 0.0), 0.0, {"red": 0.5, "blue": 0.9})[ic] == color_rate(0.5)  # only its colour


def test_bindings_refuse_keys_of_another_channel_and_unknown_neurons(tmp_path):
    from snn_rat.core.config import ConfigError

    with pytest.raises(ConfigError, match=r"bindings.inputs.vibration.color is not a key of a 'vibration' input"):
        load_bindings("associative", ("bindings.inputs.vibration.color=red",))
    src = resolve("associative", "experiments/bindings").read_text()
    (tmp_path / "b.toml").write_text(src.replace("fraction_min = 0.15", ""))
    with pytest.raises(ConfigError, match=r"b.toml: bindings.inputs.color.fraction_min is required"):
        load_bindings(tmp_path / "b.toml")
    bad = load_bindings("associative", ('bindings.inputs.whisker={channel="vibration", threshold_m_s2=5.0, '
                                        'saturation_m_s2=9.0, rate_min_hz=10.0, rate_max_hz=20.0}',))
    with pytest.raises(ConfigError, match="bindings.inputs.whisker names no neuron"):
        bad.check_circuit(load_circuit("associative"), "test")
    placed = load_bindings("associative", ('bindings.inputs.place_0={channel="color", color="red", '
                                           'fraction_min=0.1, fraction_max=0.5, rate_min_hz=10.0, rate_max_hz=20.0}',))
    with pytest.raises(ConfigError, match="place_0 is driven by synapses"):
        placed.check_circuit(load_circuit("associative"), "test")


def test_brian2_neuron_fires_at_the_coded_rate():
    import brian2 as b2

    from snn_rat.backends.brian2 import Brian2Backend

    spec = load_circuit("associative")
    before = b2.prefs.codegen.target
    circ = Brian2Backend(spec)
    enc = Encoder.from_bindings(spec, BIND)
    target = np.zeros(len(spec.neurons))
    target[spec.index("color")] = 50.0
    target[enc.grid_idx[0]] = 20.0
    circ.set_drives(enc.drives(target))
    spikes = circ.run(2.0)
    for k in (spec.index("color"), enc.grid_idx[0]):
        measured = np.sum(spikes.i == k) / 2.0
        assert measured == pytest.approx(target[k], rel=0.06)  # 1 ms time grid
    assert b2.prefs.codegen.target == before  # the backend restores Brian2's preferences


def test_wheels_and_avoidance_turn_away_from_the_cue():
    l, r = bh.wheels(0.2, 1.0, 0.23)
    assert l == pytest.approx(0.2 - 0.115) and r == pytest.approx(0.2 + 0.115)
    spec = bh.BehaviourSpec()
    rng = np.random.default_rng(0)
    angles = np.radians(np.arange(-135, 136))
    far = np.full(angles.shape, 2.0)
    # red seen to the left (bearing > 0): a colour-triggered turn goes right (clockwise)
    st, v, w, ev = bh.step(bh.BehaviourState(), 1, "color", math.radians(10), wall_steer(angles, far, spec.wall_sector_deg), 0.05, spec, rng, CRUISE)
    assert ev.cause == "color" and st.mode == "turn" and w < 0 and v == 0
    # a bump: back off first
    st, v, w, ev = bh.step(bh.BehaviourState(), 2, "vibration", math.nan, wall_steer(angles, far, spec.wall_sector_deg), 0.05, spec, rng, CRUISE)
    assert ev.cause == "vibration" and st.mode == "backup" and v < 0
    # no motion spike: explore at cruise speed
    st, v, w, ev = bh.step(bh.BehaviourState(), 0, "other", math.nan, wall_steer(angles, far, spec.wall_sector_deg), 0.05, spec, rng, CRUISE)
    assert ev is None and v == CRUISE
    # a wall ahead: slow down and steer to the open side
    near = far.copy()
    near[np.abs(angles) < np.radians(40)] = 0.2
    near[angles > np.radians(40)] = 0.5
    st, v, w, ev = bh.step(bh.BehaviourState(), 0, "other", math.nan, wall_steer(angles, near, spec.wall_sector_deg), 0.05, spec, rng, CRUISE)
    assert v < CRUISE and w < 0  # more room on the right


def test_the_encoder_computes_every_neuron_at_once_bit_for_bit_as_one_by_one():
    from snn_rat.interface.coding import drive_for_rate
    from snn_rat.spatial import grid_rate

    spec = load_circuit("associative")
    enc = Encoder.from_bindings(spec, BIND)
    rng = np.random.default_rng(4)
    for _ in range(200):
        xy = rng.uniform(-1.3, 1.3, 2)
        r = enc.rates(xy, float(rng.uniform(0, 12)), {"red": float(rng.uniform(0, 1))})
        assert np.array_equal(r[enc.grid_idx], [float(grid_rate(xy, c)) for c in enc.grid_cells])
        want = [float(drive_for_rate(r[k], enc.lif[k], spec.dt_s)) if r[k] > 0 else 0.0 for k in range(len(r))]
        assert np.array_equal(enc.drives(r), want)


def _open_floor(range_m: float, sector_deg: float):
    """``wall_steer`` of a 271-ray scan (-135..135 deg) that meets nothing nearer than ``range_m``."""
    angles = np.radians(np.arange(-135, 136))
    return wall_steer(angles, np.full(angles.shape, range_m), sector_deg)


def test_an_avoidance_place_memory_starts_turns_back_by_place_turn_deg():
    open_field = _open_floor(2.0, 20.0)
    spec = bh.BehaviourSpec(turn_deg=(120.0, 130.0), place_turn_deg=(175.0, 180.0))

    def turn_deg(cause, seed):
        st, v, w, ev = bh.step(bh.BehaviourState(), 1, cause, math.nan, open_field, 0.05, spec,
                               np.random.default_rng(seed), CRUISE)
        assert ev.cause == cause and st.mode == "turn"
        return math.degrees(st.turn_s * spec.turn_rate_rad_s)

    place = [turn_deg("place", s) for s in range(20)]
    other = [turn_deg(c, s) for s in range(20) for c in ("color", "other")]
    assert 175.0 <= min(place) and max(place) <= 180.0
    assert 120.0 <= min(other) and max(other) <= 130.0
    # a cause other than place draws its turn exactly as with place_turn_deg unset
    default = bh.BehaviourSpec(turn_deg=(120.0, 130.0))
    st, *_ = bh.step(bh.BehaviourState(), 1, "color", math.nan, open_field, 0.05, default,
                     np.random.default_rng(3), CRUISE)
    assert math.degrees(st.turn_s * spec.turn_rate_rad_s) == turn_deg("color", 3)


def test_place_turn_deg_follows_turn_deg_unless_set_and_bad_ranges_name_the_key():
    from snn_rat.core.config import ConfigError, build

    spec = build(bh.BehaviourSpec, {"turn_deg": [60.0, 90.0]}, "behaviour.toml")
    open_field = _open_floor(2.0, 20.0)
    for seed in range(10):
        st, *_ = bh.step(bh.BehaviourState(), 1, "place", math.nan, open_field, 0.05, spec,
                         np.random.default_rng(seed), CRUISE)
        assert 60.0 <= math.degrees(st.turn_s * spec.turn_rate_rad_s) <= 90.0 + 1e-9
    for bad in ([190.0, 180.0], [0.0, 10.0], [10.0]):
        with pytest.raises(ConfigError, match="place_turn_deg"):
            build(bh.BehaviourSpec, {"place_turn_deg": bad}, "behaviour.toml")


def test_a_place_memory_turns_the_robot_away_from_its_centre_and_backs_it_off_only_when_ahead():
    from snn_rat.core.config import ConfigError, build

    open_field = _open_floor(3.0, 50.0)
    spec = bh.BehaviourSpec(place_turn_deg=(175.0, 180.0), place_turn="away_from_memory",
                            backup_causes=("vibration", "place"))

    def onset(bearing_deg, cause="place", seed=0):
        st, v, w, ev = bh.step(bh.BehaviourState(), 1, cause, math.nan, open_field, 0.05, spec,
                               np.random.default_rng(seed), CRUISE, memory_bearing=math.radians(bearing_deg))
        return st, v, math.degrees(st.turn_sign * st.turn_s * spec.turn_rate_rad_s)

    # the centre 30 deg to the left, ahead: back off, then turn right by 150 deg to face away
    st, v, turn = onset(30.0)
    assert st.mode == "backup" and v < 0 and turn == pytest.approx(-150.0)
    st, v, turn = onset(-60.0)
    assert st.mode == "backup" and turn == pytest.approx(120.0)
    # the centre behind, 135 deg to the right: the robot already heads away; no backup, a 45 deg turn left
    st, v, turn = onset(-135.0)
    assert st.mode == "turn" and v == 0.0 and turn == pytest.approx(45.0)
    # across +-180 deg: the centre 170 deg to the right, a 10 deg turn to the left, and mirrored
    assert onset(-170.0)[2] == pytest.approx(10.0) and onset(170.0)[2] == pytest.approx(-10.0)
    # straight behind, or within half a tick's turn of it: no turn, the escape straight on at once
    for b in (180.0, -180.0, 178.6):
        st, v, w, ev = bh.step(bh.BehaviourState(), 1, "place", math.nan, open_field, 0.05, spec,
                               np.random.default_rng(0), CRUISE, memory_bearing=math.radians(b))
        assert ev.cause == "place" and st.mode == "escape" and (v, w) == (CRUISE, 0.0)
    st, v, w, ev = bh.step(bh.BehaviourState(), 1, "place", math.nan, open_field, 0.05, spec,
                           np.random.default_rng(0), CRUISE, memory_bearing=math.radians(176.0))
    assert (v, w) == (0.0, -spec.turn_rate_rad_s)  # 4 deg, more than half a tick's turn: one tick of it
    # without a bearing (no pose estimate) the turn is place_turn_deg's; other causes ignore it
    # (a colour onset would turn by 30 deg if the memory's turn were applied to it)
    for seed in range(5):
        st, _, turn = onset(float("nan"), seed=seed)
        assert 175.0 <= abs(turn) <= 180.0
        st, _, turn = onset(150.0, cause="color", seed=seed)
        assert st.mode == "turn" and 120.0 <= abs(turn) <= 180.0
    with pytest.raises(ConfigError, match="place_turn"):
        build(bh.BehaviourSpec, {"place_turn": "sideways"}, "behaviour.toml")


def test_the_place_memory_centre_is_the_fields_weighted_by_their_weights_onto_motion():
    from snn_rat.control.avoidance import AvoidanceController
    from snn_rat.interface.encoder import place_field_centres

    c, b = load_circuit("spatial_memory"), load_bindings("spatial_memory")
    centres = place_field_centres(c, b, Encoder.from_bindings(c, b), 1.3)
    # where each place neuron's three grid inputs peak together: the centres the bindings name
    want = {"place_0": (0.46, -0.42), "place_1": (0.46, 0.0), "place_2": (0.46, 0.42), "place_3": (0.8, -0.42),
            "place_4": (0.8, 0.42), "place_5": (-0.7, 0.0), "place_6": (-0.55, 0.75), "place_7": (-0.55, -0.75)}
    got = {c.neurons[k].name: (x, y) for k, x, y in centres}
    assert set(got) == set(want)
    for name, xy in want.items():
        assert got[name] == pytest.approx(xy, abs=0.011), name
    ctl = AvoidanceController.for_circuit(c, "motion", {}, spec=bh.BehaviourSpec(place_turn="away_from_memory"),
                                          cruise_m_s=0.2, wheel_separation_m=0.2, place_centres=centres)
    w = np.zeros(len(c.neurons))
    w[c.index("place_1")] = 1.5          # only the front of the bump area learned
    x1, y1 = got["place_1"]
    assert ctl.memory_bearing(w, (0.0, 0.0, 0.0)) == pytest.approx(math.atan2(y1, x1))
    assert ctl.memory_bearing(w, (0.0, 0.0, math.pi / 2)) == pytest.approx(math.atan2(y1, x1) - math.pi / 2)
    w[c.index("place_5")] = 0.5          # a third as much: the place in front of the blue arc
    w[c.index("place_6")] = -1.0         # a negative weight counts nothing
    x5, y5 = got["place_5"]
    cx, cy = (1.5 * x1 + 0.5 * x5) / 2.0, (1.5 * y1 + 0.5 * y5) / 2.0
    assert ctl.memory_bearing(w, (0.5, 0.5, 0.0)) == pytest.approx(math.atan2(cy - 0.5, cx - 0.5))
    # seen from beyond it, facing +x: the bearing wraps to (-pi, pi]
    assert ctl.memory_bearing(w, (cx + 1.0, cy, 0.0)) == pytest.approx(math.pi)
    assert ctl.memory_bearing(w, (cx + 1.0, cy + 1e-6, 0.0)) == pytest.approx(-math.pi, abs=1e-5)
    assert math.isnan(ctl.memory_bearing(w, None)) and math.isnan(ctl.memory_bearing(w * 0, (0.0, 0.0, 0.0)))


def test_an_escape_at_a_wall_ends_or_runs_on_steered_off_it_as_escape_at_wall_says():
    from snn_rat.core.config import ConfigError, build

    angles = np.radians(np.arange(-135, 136))
    ranges = np.full(angles.shape, 2.0)
    ranges[np.abs(angles) < math.radians(20)] = 0.25          # a wall 0.25 m ahead, open to the left
    ranges[angles > math.radians(20)] = 3.0
    wall = wall_steer(angles, ranges, 50.0)
    escaping = bh.BehaviourState("escape", 1.0, 1.0, 0.0)
    rng = np.random.default_rng(0)
    st, v, w, ev = bh.step(escaping, 0, "other", math.nan, wall, 0.05, bh.BehaviourSpec(), rng, CRUISE)
    assert st.mode == "explore" and ev is None
    follow = bh.BehaviourSpec(escape_at_wall="follow")
    st2, v2, w2, _ = bh.step(escaping, 0, "other", math.nan, wall, 0.05, follow, rng, CRUISE)
    assert st2.mode == "escape" and st2.time_left_s == pytest.approx(0.95)
    assert (v2, w2) == (v, w) and w2 > 0 and v2 < CRUISE    # steered off the wall, as exploring does
    # motion spikes during the followed escape start nothing; once it is over they do
    st3, *_, ev3 = bh.step(st2, 5, "place", math.nan, wall, 0.05, follow, rng, CRUISE)
    assert st3.mode == "escape" and ev3 is None
    st4, *_ = bh.step(bh.BehaviourState("escape", 0.05, 1.0, 0.0), 0, "other", math.nan, wall, 0.05, follow,
                      rng, CRUISE)
    assert st4.mode == "explore"
    with pytest.raises(ConfigError, match="escape_at_wall"):
        build(bh.BehaviourSpec, {"escape_at_wall": "stop"}, "behaviour.toml")


def test_backup_causes_name_which_avoidances_back_the_robot_off_first():
    from snn_rat.core.config import ConfigError, build

    open_field = _open_floor(3.0, 50.0)

    def first_mode(spec, cause):
        st, v, w, ev = bh.step(bh.BehaviourState(), 1, cause, math.nan, open_field, 0.05, spec,
                               np.random.default_rng(0), CRUISE)
        return st.mode, v

    default = bh.BehaviourSpec()
    assert first_mode(default, "vibration") == ("backup", -default.backup_speed_m_s)
    assert first_mode(default, "place")[0] == "turn"
    both = bh.BehaviourSpec(backup_causes=("vibration", "place"))
    assert first_mode(both, "place") == ("backup", -both.backup_speed_m_s)
    assert first_mode(both, "color")[0] == "turn"
    with pytest.raises(ConfigError, match="backup_causes"):
        build(bh.BehaviourSpec, {"backup_causes": ["vibration", "smell"]}, "behaviour.toml")


def test_respond_to_ignores_the_motion_spikes_of_the_causes_it_does_not_name():
    open_field = _open_floor(3.0, 50.0)
    spec = bh.BehaviourSpec()

    def onset(cause, respond_to):
        rng = np.random.default_rng(0)
        st, v, w, ev = bh.step(bh.BehaviourState(), 4, cause, math.nan, open_field, 0.05, spec, rng, CRUISE,
                               respond_to=respond_to)
        return st.mode, ev, (v, w), rng.random()

    for cause in bh.AVOIDANCE_CAUSES:
        mode, ev, *_ = onset(cause, None)
        assert ev is not None and ev.cause == cause and mode in ("backup", "turn")
    bumps_only = ("vibration",)
    mode, ev, *_ = onset("vibration", bumps_only)
    assert ev.cause == "vibration" and mode == "backup"
    for cause in ("color", "place", "other"):
        mode, ev, vw, next_draw = onset(cause, bumps_only)
        # ignored: the tick is the one with no motion spike, the random draws included
        rng = np.random.default_rng(0)
        st0, v0, w0, _ = bh.step(bh.BehaviourState(), 0, cause, math.nan, open_field, 0.05, spec, rng, CRUISE)
        assert ev is None and mode == st0.mode == "explore"
        assert vw == (v0, w0) and next_draw == rng.random()
