"""The loihi2 preset (Lava's fixed-point arithmetic in numpy) on its own: the mapping of
the default circuit and the integer Oja rule learning the colour -> bump association."""

from dataclasses import replace

import numpy as np
import pytest

from snn_rat.backends.fixed_point import parse_nir
from snn_rat.backends.loihi2 import input_raster, literal, map_circuit, replay
from snn_rat.export.nir import roundtrip
from snn_rat.model.circuit import load_circuit


@pytest.fixture(scope="module")
def circuit():
    return map_circuit(parse_nir(roundtrip(load_circuit("associative"))))


def test_the_default_circuit_maps_to_lava_processes_with_its_weights_and_rule(circuit):
    assert set(circuit.sources) == {"sensors", "color"}           # the plastic pre neuron alone
    motion = circuit.lif("motion")
    assert motion.neurons == ("motion",) and motion.dv == 199      # floor(4096 (1 - exp(-1/20)))
    assert motion.vth < 1 << 17
    plastic = next(d for d in circuit.denses if d.rule is not None)
    r = plastic.rule
    beta = (4096 - motion.dv) / 4096
    # A = eta_eff beta vth / 2^e: the literal the rule holds, to the rounding of vth
    assert r.a_mant * 2.0 ** r.a_exp == pytest.approx(r.eta_eff * beta * motion.vth / 2.0 ** plastic.weight_exp,
                                                      rel=2e-3)
    assert r.eta_eff == pytest.approx(2.0 ** -12) and abs(r.eta_eff / r.eta - 1) < 0.2
    # every weight within 8 bits, w_max too, and the jumps kept to within one step
    assert circuit.weight_value(plastic, 0, 0, 255) >= 3.0
    for d in circuit.denses:
        assert d.weights.max() <= 255 and d.weights.min() >= 0
    vib = next(d for d in circuit.denses if d.post == "motion" and d.rule is None)
    assert float(circuit.weight_value(vib, 0, 0, vib.weights.max())) == pytest.approx(1.5, abs=0.01)
    assert "y0 * (y1 - 1) * w" in r.dw


def test_a_literal_below_lavas_smallest_is_refused():
    assert literal(2.0 ** -7) == (1, -7)
    with pytest.raises(ValueError, match="smallest learning-rule literal"):
        literal(1e-4)


def _pairing(circuit, n_pairs, n_steps_each=1000, with_bump=True):
    """Colour at 100 Hz for 300 ms, the last 30 ms with vibration at 200 Hz (a bump)."""
    names = circuit.names
    ii, tt = [], []
    for b in range(n_pairs):
        t0 = b * n_steps_each + 100
        col = np.arange(t0, t0 + 300, 10)
        ii += [names.index("color")] * col.size
        tt += list(col)
        if with_bump:
            vib = np.arange(t0 + 270, t0 + 300, 5)
            ii += [names.index("vibration")] * vib.size
            tt += list(vib)
    n = n_pairs * n_steps_each
    return input_raster(circuit, np.array(ii), np.array(tt) * circuit.dt_s, n)


def test_pairing_colour_with_bumps_teaches_the_integer_weight_until_colour_alone_fires_motion(circuit):
    plastic = next(d for d in circuit.denses if d.rule is not None)
    train = replay(circuit, _pairing(circuit, 25), rng_seed=0)
    w = train["weights"][plastic.name][:, 0, 0]
    assert w[0] == plastic.weights[0, 0]
    assert w[-1] >= 5 * w[0]
    # learned: colour alone now fires the motion neuron; untrained it does not
    learned = replace(plastic, weights=np.array([[w[-1]]]))
    trained = replace(circuit, denses=tuple(learned if d is plastic else d for d in circuit.denses))
    alone = _pairing(circuit, 3, with_bump=False)
    assert replay(trained, alone)["spikes"]["motion"].size >= 3
    assert replay(circuit, alone)["spikes"]["motion"].size == 0
    # same seed, same integers; the rule's stochastic rounding draws on Lava's own streams
    again = replay(circuit, _pairing(circuit, 8), rng_seed=0)
    assert np.array_equal(again["weights"][plastic.name], train["weights"][plastic.name][:8000])


def test_the_preset_is_a_key_of_the_fixed_point_format_and_its_widths_are_lavas():
    from snn_rat.core.config import ConfigError
    from snn_rat.experiment import load_experiment

    exp = load_experiment("associative_learning", ("circuit_backend=fixed_point", "fixed_point.preset=loihi2"))[0]
    assert exp.fixed_point.preset == "loihi2"
    for item, key in (("fixed_point.preset=loihi3", "fixed_point.preset"),
                      ("fixed_point.weight_bits=8", "fixed_point.weight_bits")):
        with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
            load_experiment("associative_learning", ("circuit_backend=fixed_point", "fixed_point.preset=loihi2", item))
    with pytest.raises(ConfigError, match=r"fixed_point\.preset.*needs circuit_backend"):
        load_experiment("associative_learning", ("fixed_point.preset=loihi2",))


def test_the_closed_loop_learns_in_lavas_arithmetic(tmp_path):
    from snn_rat.backends.loihi2 import Loihi2Backend
    from snn_rat.experiment import run_experiment
    from snn_rat.loop.assemble import build_backend

    over = ("circuit_backend=fixed_point", "fixed_point.preset=loihi2", "record_sensors=false",
            "phases.training.duration_s=45", "phases.test.duration_s=2", "phases.control.duration_s=2")
    run = run_experiment("associative_learning", out=tmp_path / "run", seed=0, figures=False, overrides=over)
    tr = run.summary["phases"]["training"]
    assert tr["bumper_contacts"] >= 3 and tr["avoidances"]["vibration"] >= 2
    assert run.summary["weight_end"] > 0.2 > run.summary["weight_start"]
    assert run.config["experiment"]["fixed_point"]["preset"] == "loihi2"
    from snn_rat.experiment import load_experiment

    exp = load_experiment("associative_learning", over)[0]
    backend = build_backend(exp, load_circuit("associative"), seed=0, tick_period_s=0.05)
    assert isinstance(backend, Loihi2Backend)


def test_the_preset_reproduces_lavas_own_run_of_a_stress_input_without_lava():
    """tests/reference/make_lava_golden.py ran Lava 0.10 (fixed_pt) on this input: every
    spike and the integer weight after every step, through a saturated pre trace."""
    import nir

    from pathlib import Path

    ref = Path(__file__).parent / "reference"
    circuit = map_circuit(parse_nir(nir.read(str(ref / "lava_golden.nir"))))
    with np.load(ref / "lava_golden.npz") as g:
        out = replay(circuit, input_raster(circuit, g["i"], g["t"], int(g["n_steps"])), rng_seed=int(g["seed"]))
        for name, steps in out["spikes"].items():
            assert np.array_equal(steps, g[f"spikes/{name}"]), name
        plastic = next(d for d in circuit.denses if d.rule is not None)
        assert np.array_equal(out["weights"][plastic.name], g[f"weights/{plastic.name}"])
        assert g[f"weights/{plastic.name}"].max() > 5 * g[f"weights/{plastic.name}"][0].max()
    assert out["spikes"]["motion"].size > 100


def test_literals_are_those_lava_accepts():
    for value in (2.0 ** -7, 0.0117, 0.03, 0.07, 3.0, 100.0):
        m, e = literal(value)
        assert 1 <= m <= 7 and -7 <= e <= 8           # Lava refuses |m| > 7 (odd) and e outside -7..8
        if value >= 4 * 2.0 ** -7:                     # a mantissa of 4-7 is in reach: within 1/8
            assert abs(np.log(m * 2.0 ** e / value)) < np.log(9 / 8)
    assert literal(0.0117) == (1, -6)                  # between 2^-7 and 2^-6, nearer 2^-6 in ratio


def test_sensor_neurons_keep_the_coded_period_without_a_refractory_period():
    """Lava's LIF is never refractory; the preset remaps the drive so that the encoder's
    rates hold, as in the fixed_point backend (10 Hz and up)."""
    from snn_rat.backends.fixed_point import FixedPointBackend
    from snn_rat.backends.loihi2 import Loihi2Backend
    from snn_rat.interface.coding import drive_for_rate
    from snn_rat.model.circuit import LifParams

    spec = load_circuit("associative")
    graph = roundtrip(spec)
    lava_like, chip = Loihi2Backend(spec, graph=graph), FixedPointBackend(spec, graph=graph)
    k = spec.names.index("grid_0")
    for rate in (20.0, 50.0, 100.0, 200.0):
        counts = []
        for backend in (lava_like, chip):
            backend.reset()
            drives = np.zeros(len(spec.names))
            drives[k] = drive_for_rate(rate, LifParams(), 0.001)
            backend.set_drives(drives)
            backend.run(2.0)
            counts.append(backend.take_spike_counts()[k])
        assert counts[0] == counts[1] == pytest.approx(2 * rate, abs=1), (rate, counts)


def test_the_closed_loop_backend_keeps_the_protocol_and_its_weights():
    from snn_rat.backends import Backend
    from snn_rat.backends.loihi2 import Loihi2Backend

    spec = load_circuit("associative")
    backend = Loihi2Backend(spec, graph=roundtrip(spec))
    assert isinstance(backend, Backend)
    w = np.array(spec.initial_weights(), dtype=float)
    k = spec.plastic_indices()[0]
    w[k] = 1.0
    backend.reset(w, learning=True)
    got = backend.weights()
    step = float(backend.lava.weight_value(next(d for d in backend.lava.denses if d.rule), 0, 0, 1))
    assert np.all(np.abs(got - w) <= np.maximum(step, 0.01 * w)), (got, w)   # within one 8-bit step
    assert backend.plastic_weights()[0] == pytest.approx(got[k])
    snap = backend.snapshot()
    assert set(snap) >= {"t_s", "v", "I", "weights", "pre_trace", "post_trace"}
    with pytest.raises(ValueError, match="excitatory"):
        backend.reset(-w)
    # a tick that stops the run ends it after the step under way
    backend.reset(w)
    backend.run(1.0, tick=lambda t: backend.stop() if t >= 0.2 else None)
    assert backend.t == pytest.approx(0.201)


def test_loihi2_is_a_backend_of_its_own_named_directly_or_by_the_preset():
    from snn_rat.backends import BACKENDS, resolve_backend
    from snn_rat.backends.loihi2 import Loihi2Backend
    from snn_rat.core.config import ConfigError
    from snn_rat.experiment import load_experiment
    from snn_rat.loop.assemble import build_backend

    assert BACKENDS["loihi2"] == "snn_rat.backends.loihi2:Loihi2Backend"
    exp = load_experiment("associative_learning", ("circuit_backend=loihi2",))[0]
    assert resolve_backend(exp.circuit_backend, exp.fixed_point) == "loihi2"
    backend = build_backend(exp, load_circuit("associative"), seed=0, tick_period_s=0.05)
    assert isinstance(backend, Loihi2Backend) and backend.fmt.preset == "loihi2"
    with pytest.raises(ConfigError, match="loihi2 backend does not use"):
        load_experiment("associative_learning", ("circuit_backend=loihi2", "fixed_point.weight_bits=8"))


@pytest.fixture(scope="module")
def spatial():
    return map_circuit(parse_nir(roundtrip(load_circuit("spatial_memory"))))


def test_the_spatial_memory_circuit_maps_ten_plastic_synapses_onto_motion_with_one_vth(spatial):
    """Two LearningDense onto motion (colour 1 x 2, place 1 x 8, the place neurons a LIF
    process fed by the grid neurons), one vth, each connection's own exponent, and each
    rule's A exact for that vth: A = eta_eff beta' vth / 2^e."""
    assert set(spatial.sources) == {"sensors", "color"} and spatial.sources["color"] == ("color_red", "color_blue")
    place, motion = spatial.lif("place"), spatial.lif("motion")
    assert place.neurons == tuple(f"place_{k}" for k in range(8)) and motion.neurons == ("motion",)
    learners = {d.name: d for d in spatial.denses if d.rule is not None}
    assert set(learners) == {"color_to_motion", "place_to_motion"}
    assert learners["place_to_motion"].pre == "place" and learners["place_to_motion"].weights.shape == (1, 8)
    assert learners["color_to_motion"].weight_exp != learners["place_to_motion"].weight_exp
    for d, eta, w_max in ((learners["color_to_motion"], 0.0006, 3.0), (learners["place_to_motion"], 0.003, 1.5)):
        r = d.rule
        assert r.a_mant * 2.0 ** r.a_exp == pytest.approx(r.eta_eff * motion.beta * motion.vth / 2.0 ** d.weight_exp,
                                                          rel=1.0 / motion.vth)
        assert abs(np.log(r.eta_eff / eta)) < np.log(1.25)
        assert 128 <= round(w_max / float(spatial.weight_value(d, 0, 0, 1))) <= 255     # w_max in 8 bits, > 7 used
        assert np.all(d.weights == 3 if eta < 0.001 else d.weights == 6)
    assert learners["place_to_motion"].rule.y_tau == 2 and learners["color_to_motion"].rule.y_tau == 200


def _spatial_episodes(circuit, n, grids=("grid_10", "grid_11", "grid_12"), bump=True, red=True):
    """Each second: three grid neurons at 100 Hz for 600 ms (place_3's field), red at
    50 Hz, the last 30 ms with vibration at 200 Hz (a bump)."""
    names, ii, tt = circuit.names, [], []
    for b in range(n):
        t0 = b * 1000 + 100
        for j, g in enumerate(grids):
            s = np.arange(t0, t0 + 600, 10) + 3 * j
            ii += [names.index(g)] * s.size
            tt += list(s)
        for on, nm, s in ((red, "color_red", np.arange(t0, t0 + 600, 20)),
                          (bump, "vibration", np.arange(t0 + 570, t0 + 600, 5))):
            if on:
                ii += [names.index(nm)] * s.size
                tt += list(s)
    return input_raster(circuit, np.array(ii), np.array(tt) * circuit.dt_s, n * 1000)


def test_the_spatial_memory_circuit_learns_in_lavas_arithmetic_the_place_and_colour_of_its_bumps(spatial):
    """Bumps in place_3's field with red in view teach place_3 -> motion and red ->
    motion, no other synapse; then place_3's grid input alone, or red alone, fires
    motion, where before training neither did and another place still does not."""
    out = replay(spatial, _spatial_episodes(spatial, 8), rng_seed=0)
    assert out["spikes"]["place_3"].size >= 8 * 10 and out["spikes"]["place_0"].size == 0
    w_place, w_col = out["weights"]["place_to_motion"], out["weights"]["color_to_motion"]
    assert w_place[-1, 0, 3] >= 5 * w_place[0, 0, 3]
    assert np.array_equal(np.delete(w_place[-1, 0], 3), np.delete(w_place[0, 0], 3))     # the other places: untouched
    assert w_col[-1, 0, 0] >= 5 * w_col[0, 0, 0] and w_col[-1, 0, 1] <= w_col[0, 0, 1]    # red learns, blue not
    trained = replace(spatial, denses=tuple(replace(d, weights=out["weights"][d.name][-1]) if d.rule else d
                                            for d in spatial.denses))
    for grids, red, before, after in ((("grid_10", "grid_11", "grid_12"), False, 0, 3),
                                      (("grid_1", "grid_2", "grid_3"), False, 0, 0), ((), True, 0, 3)):
        episodes = _spatial_episodes(spatial, 2, grids=grids, bump=False, red=red)
        assert replay(spatial, episodes)["spikes"]["motion"].size == before, grids
        got = replay(trained, episodes)["spikes"]["motion"].size
        assert got >= after if after else got == 0, (grids, red, got)


def test_the_closed_loop_backend_runs_the_spatial_memory_circuit_sensor_neurons_included():
    from snn_rat.backends.loihi2 import Loihi2Backend
    from snn_rat.interface.coding import drive_for_rate
    from snn_rat.model.circuit import LifParams

    spec = load_circuit("spatial_memory")
    backend = Loihi2Backend(spec, graph=roundtrip(spec))
    assert [p.name for p in backend.lava.lifs] == ["sensor_tau20ms", "place", "color", "motion"]
    backend.reset(learning=True)
    drives = np.zeros(len(spec.names))
    for nm in ("grid_10", "grid_11", "grid_12"):
        drives[spec.names.index(nm)] = drive_for_rate(100.0, LifParams(), 0.001)
    backend.set_drives(drives)
    backend.run(1.0)
    counts = backend.take_spike_counts()
    assert counts[spec.names.index("place_3")] >= 10 and counts[spec.names.index("place_0")] == 0
    state = backend.integer_state()
    assert state["pre_trace"].shape == (10,) and state["pre_trace"][2 + 3] > 0 == state["pre_trace"][2]


def test_plastic_connections_that_cannot_share_one_vth_are_refused_saying_why(spatial):
    """A rule whose B is 7 2^-7 and whose w_max leaves A below 7 2^-7 has A / B in
    {1/7, 3/7, 5/7} up to powers of two; one with B = 2^-7 and w_max 3 only 1: no vth holds both."""
    from snn_rat.backends.fixed_point import parse_nir as parse

    c = parse(roundtrip(load_circuit("spatial_memory")))
    rules = tuple({**p, "eta": 7 * 2.0 ** -12, "w_max": 10.0} if c.names[c.pre[p["k"]]].startswith("place")
                  else {**p, "eta": 3e-4} for p in c.plastic)
    with pytest.raises(ValueError, match=r"LIF process motion: its plastic connections cannot share one vth"):
        map_circuit(replace(c, plastic=rules))


def test_the_spatial_memory_experiment_learns_in_lavas_arithmetic_in_closed_loop(tmp_path):
    """30 s of experiments/spatial_memory.toml training, seed 0, in the loihi2 backend: a
    bump teaches red and the places it happened in; blue and the other places stay."""
    from snn_rat.experiment import run_experiment
    from snn_rat.results.store import load_run

    short = [f"phases.{p}.duration_s=1" for p in ("cue_hidden", "place_lesion", "intact", "control", "extinction")]
    over = ["circuit_backend=loihi2", "phases.training.duration_s=30", "phases.cue_hidden.cue_off_after_s=0.5",
            "phases.control.cue_off_after_s=0.5", "record_sensors=false"] + short
    run = run_experiment("spatial_memory", out=tmp_path / "run", seed=0, figures=False, overrides=tuple(over))
    tr = run.summary["phases"]["training"]
    assert tr["bumper_contacts"] >= 1 and tr["avoidances"]["vibration"] >= 1
    w = np.asarray(load_run(run.path).phase("training").stream("plastic_weights"))   # red, blue, place_0..7
    step = 3.0 / 192                                                                   # the colour weight's step
    assert w[-1, 0] > 0.2 > w[0, 0] and w[-1, 1] <= w[0, 1] + step
    assert np.max(w[-1, 2:]) > 0.3 and np.sum(w[-1, 2:] > w[0, 2:] + step) <= 3        # a few places learned


def _error_circuit(**plastic):
    """``cs`` plastic onto ``cr`` by the error rule, ``us`` the teacher (as in
    tests/test_error_rule.py)."""
    from snn_rat.core.config import build
    from snn_rat.model.circuit import CircuitSpec

    rule = {"rule": "error", "teacher": "us", "eta": 0.002, "w_min": 0.0, "w_max": 3.0, **plastic}
    data = {"name": "t", "dt_s": 0.001, "neurons": [{"name": "cs"}, {"name": "us"}, {"name": "cr"}],
            "synapses": [{"pre": "cs", "post": "cr", "weight": 0.3}], "plastic": [{"pre": "cs", "post": "cr", **rule}]}
    return build(CircuitSpec, data, "test circuit")


def _error_run(backend, seconds: int) -> list[float]:
    """``cs`` at ~100 Hz; ``us`` at ~40 Hz in the first second of every four, never after
    8 s; the weight after each second."""
    ws = []
    for s in range(seconds):
        teach = s < 8 and s % 4 == 0
        backend.run(1.0, lambda t: backend.set_drives(np.array([3.0, 1.5 if teach else 0.0, 0.0])))
        ws.append(float(backend.plastic_weights()[0]))
    return ws


def test_the_error_rule_maps_to_a_three_factor_rule_with_the_teacher_on_the_third_factor_input():
    spec = _error_circuit(gain=1.5)
    c = map_circuit(parse_nir(roundtrip(spec)), inputs="lif")
    cr = c.lif("cr")
    assert cr.traces == (500, 500)                       # y1: tau_post, y2: tau_teacher, in steps
    plastic = next(d for d in c.denses if d.rule is not None)
    r = plastic.rule
    assert r.kind == "error" and r.dw == f"{r.a_mant}*2^{r.a_exp} * x0 * y2 - {r.b_mant}*2^{r.b_exp} * x0 * y1"
    beta = (4096 - cr.dv) / 4096
    # B = eta beta' vth / 2^e (to the rounding of vth), A the literal nearest gain B
    assert r.b_mant * 2.0 ** r.b_exp == pytest.approx(0.002 * beta * cr.vth / 2.0 ** plastic.weight_exp, rel=2e-3)
    assert r.gain_eff == pytest.approx(1.5, rel=0.1)
    teach = next(d for d in c.denses if d.port == "third")
    assert teach.post == "cr" and teach.rule is None and teach.weights.tolist() == [[1]]
    assert c.sources == {} and "us" in c.lif(teach.pre).neurons
    replayed = map_circuit(parse_nir(roundtrip(spec)))      # inputs as spike sources: the teacher among them
    teach = next(d for d in replayed.denses if d.port == "third")
    assert replayed.sources[teach.pre] == ("us",) and teach.weights.tolist() == [[1]]


def test_the_error_rules_decay_maps_to_a_product_with_a_constant_y3():
    from snn_rat.backends.loihi2.rules import decay_literal

    spec = _error_circuit(decay=1.2)
    c = map_circuit(parse_nir(roundtrip(spec)), inputs="lif")
    r = next(d for d in c.denses if d.rule is not None).rule
    assert r.dw.endswith(f" - {r.c_mant}*2^{r.c_exp} * x0 * y3 * w") and c.lif("cr").y3 == r.y3 > 0
    assert r.decay_eff == pytest.approx(1.2, rel=0.02)          # m y3 2^(e - 5) / eta
    m, e, y3 = decay_literal(24 * 1e-4)                           # the conditioning circuit's
    assert m * y3 * 2.0 ** (e - 5) == pytest.approx(24 * 1e-4, rel=0.02) and 1 <= y3 <= 127
    assert decay_literal(24 * 1e-4, y3=y3) == (m, e, y3)
    no_decay = map_circuit(parse_nir(roundtrip(_error_circuit())), inputs="lif")
    assert no_decay.lif("cr").y3 == 0 and "y3" not in next(d for d in no_decay.denses if d.rule).rule.dw


@pytest.mark.parametrize("decay", [0.0, 1.2])
def test_the_error_rule_learns_with_the_teacher_and_unlearns_without_it_near_the_fixed_point_backend(decay):
    from snn_rat.backends.fixed_point import FixedPointBackend, FixedPointFormat
    from snn_rat.backends.loihi2 import Loihi2Backend

    spec = _error_circuit(decay=decay)
    g = roundtrip(spec)
    b = Loihi2Backend(spec, graph=g, tick_period_s=0.05, seed=0)
    b.reset(learning=True)
    wl = _error_run(b, 12)
    assert wl[0] > 0.6 and wl[4] > 0.6                  # each taught second raises it
    assert wl[2] < 0.2 and wl[6] < 0.2 and max(wl[9:]) < 0.2    # and it falls while cs fires alone
    f = FixedPointBackend(spec, graph=g, tick_period_s=0.05, fmt=FixedPointFormat(weight_bits=12, trace_bits=12))
    f.reset(learning=True)
    wf = _error_run(f, 12)
    diff = np.abs(np.array(wl) - np.array(wf))
    assert diff.max() < 0.15 and diff.mean() < 0.05
