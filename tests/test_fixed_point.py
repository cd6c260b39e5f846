"""The fixed_point backend: the circuit of its NIR file in a chip's integer arithmetic.
It follows Brian2 on recorded closed-loop inputs, learns in closed loop, rounds as its
format says, and repeats itself bit for bit."""

import numpy as np
import pytest

from snn_rat.backends import make_backend
from snn_rat.backends.fixed_point import WIDE, FixedPointBackend, FixedPointFormat, parse_nir
from snn_rat.backends.replay import agreement, recorded_drives, replay
from snn_rat.core.config import ConfigError
from snn_rat.export.nir import roundtrip, to_nir
from snn_rat.interface.coding import drive_for_rate
from snn_rat.model.circuit import load_circuit

SPEC = load_circuit("associative")
T = 0.05


def fixed(fmt=WIDE, seed=0, spec=SPEC, graph=None):
    return make_backend("fixed_point", spec, graph=graph if graph is not None else roundtrip(spec), fmt=fmt, seed=seed)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A Brian2 closed-loop run (seed 0: 45 s of training, 20 s of test)."""
    from snn_rat.experiment import run_experiment

    return run_experiment("associative_learning", out=tmp_path_factory.mktemp("fp") / "run", seed=0, figures=False,
                          overrides=("record_sensors=false", "phases.training.duration_s=45", "phases.test.duration_s=20",
                                     "phases.control.duration_s=2"))


def test_the_integer_neuron_keeps_the_coded_period_as_brian2_does():
    lif = SPEC.neurons[0].lif(SPEC.lif)
    brian, chip = make_backend("brian2", SPEC), fixed()
    for rate in (20.0, 33.0, 50.0, 100.0, 140.0, 200.0):
        drives = np.zeros(len(SPEC.neurons))
        drives[:10] = drive_for_rate(np.array([rate]), lif, SPEC.dt_s)[0]
        isis = []
        for be in (brian, chip):
            be.reset()
            be.set_drives(drives)
            sp = be.run(1.0)
            isis.append(np.round(np.diff(sp.t[sp.i == 3]) / SPEC.dt_s).astype(int))
        assert np.array_equal(isis[0], isis[1]), rate
        assert set(isis[1]) == {int(np.floor(1 / (rate * SPEC.dt_s) + 0.5))}  # the period to the nearest step


def test_a_jump_onto_a_refractory_neuron_is_dropped_as_brian2_drops_it():
    """The motion neuron fires on a vibration spike; a colour spike one step later lands in
    its refractory period and must leave no trace in either backend."""
    vib, color, motion = SPEC.index("vibration"), SPEC.index("color"), SPEC.index("motion")
    lif = SPEC.neurons[vib].lif(SPEC.lif)
    w = np.array(SPEC.initial_weights())
    w[SPEC.synapse_index("color", "motion")] = 0.9
    out = []
    for be in (make_backend("brian2", SPEC), fixed()):
        be.reset(weights=w)
        drives = np.zeros(len(SPEC.neurons))
        drives[vib] = drive_for_rate(np.array([20.0]), lif, SPEC.dt_s)[0]     # first spike at step 47
        drives[color] = drive_for_rate(np.array([1000.0 / 51]), lif, SPEC.dt_s)[0]   # one step later
        be.set_drives(drives)
        sp = be.run(0.051)   # to just after the colour jump reached the refractory motion neuron
        out.append({k: np.round(sp.t[sp.i == k] / SPEC.dt_s).astype(int).tolist() for k in (vib, color, motion)})
        out[-1]["v_motion"] = float(be.snapshot()["v"][motion])
    (b, f) = out
    assert b[vib] == f[vib] == [48] and b[color] == f[color] == [49] and b[motion] == f[motion] == [49]
    assert b["v_motion"] == 0.0 and f["v_motion"] == 0.0   # kept, the jump would have left 0.86


def test_the_wide_format_follows_brian2_on_recorded_closed_loop_inputs(recorded):
    for phase in ("training", "test"):
        drives = recorded_drives(recorded, phase, SPEC)
        w = None
        if phase == "test":  # a trained weight (60 s of training leave it low), so that red alone drives motion
            w = np.array(SPEC.initial_weights())
            w[SPEC.plastic_indices()[0]] = 0.95
        learning = phase == "training"
        ref, w_ref = replay(make_backend("brian2", SPEC), drives, T, learning, w)
        out, w_out = replay(fixed(), drives, T, learning, w)
        a = agreement(ref, out, SPEC.index("motion"), "motion", SPEC.dt_s, 1e-3)
        assert a.n_reference > 20 and abs(a.count_error) <= 0.03 and a.within >= 0.95, (phase, a)
        if learning:
            assert w_ref[-1, 0] > 0.2 and w_out[-1, 0] == pytest.approx(w_ref[-1, 0], rel=0.05)


def test_small_traces_need_stochastic_rounding_to_decay():
    """8-bit traces: a 0.5 s trace loses 0.2% per 1 ms step, less than half of one unit
    of a small trace, so round-to-nearest never decays it (it saturates and the weight
    overshoots), while stochastic rounding decays it on average and learns as float does."""
    color, motion = SPEC.index("color"), SPEC.index("motion")
    drives = np.zeros((400, len(SPEC.neurons)))
    lif = SPEC.neurons[color].lif(SPEC.lif)
    drives[:, color] = drive_for_rate(np.array([12.0]), lif, SPEC.dt_s)[0]     # a faint colour
    drives[:, motion] = drive_for_rate(np.array([20.0]), lif, SPEC.dt_s)[0]    # motion firing on its own
    ends, traces = {}, {}
    for rounding in ("nearest", "stochastic"):
        be = fixed(FixedPointFormat(weight_bits=8, trace_bits=8, rounding=rounding))
        _, w = replay(be, drives, T, learning=True)
        ends[rounding], traces[rounding] = w[-1, 0], int(be.integer_state()["pre_trace"][0])
    _, w_float = replay(make_backend("brian2", SPEC), drives, T, learning=True)
    assert traces["nearest"] == 255 and traces["stochastic"] < 64     # saturated, or near 12 Hz x 0.5 s x 3
    assert ends["nearest"] > w_float[-1, 0] + 0.15
    assert ends["stochastic"] == pytest.approx(w_float[-1, 0], rel=0.2)


def test_same_seed_same_integers_and_another_seed_other_rounding(recorded):
    drives = recorded_drives(recorded, "training", SPEC)[:600]
    fmt = FixedPointFormat(weight_bits=8, trace_bits=7, rounding="stochastic")
    runs = []
    for seed in (3, 3, 4):
        be = fixed(fmt, seed=seed)
        sp, w = replay(be, drives, T, learning=True)
        runs.append((sp, w, be.integer_state()))
    (s0, w0, i0), (s1, w1, i1), (_, w2, _) = runs
    assert np.array_equal(s0.i, s1.i) and np.array_equal(s0.t, s1.t) and np.array_equal(w0, w1)
    assert all(np.array_equal(i0[k], i1[k]) for k in i0)
    assert not np.array_equal(w0, w2)


def test_the_backend_runs_what_the_nir_file_holds(tmp_path):
    from snn_rat.export.nir import read, write

    graph = to_nir(SPEC, inputs="drives", layout="populations")
    graph.nodes["vibration_to_motion"].weight[...] = 0.0       # cut the reflex in the file
    path = write(tmp_path / "cut.nir", graph)
    be = FixedPointBackend(SPEC, graph=path)
    assert be.weights()[SPEC.synapse_index("vibration", "motion")] == 0.0
    drives = np.zeros(len(SPEC.neurons))
    drives[SPEC.index("vibration")] = 7.0
    be.set_drives(drives)
    sp = be.run(0.5)
    assert np.sum(sp.i == SPEC.index("vibration")) > 50 and np.sum(sp.i == SPEC.index("motion")) == 0
    assert parse_nir(read(path)).names == SPEC.names
    with pytest.raises(ValueError, match="inputs drives"):
        FixedPointBackend(SPEC, graph=to_nir(SPEC))      # the single layout has no sensor neurons
    with pytest.raises(ValueError, match="NIR graph"):
        FixedPointBackend(SPEC)


def test_bad_formats_and_backends_are_refused_with_their_key():
    from snn_rat.experiment import load_experiment

    for item, key in (("fixed_point.weight_bits=1", "fixed_point.weight_bits"),
                      ("fixed_point.rounding=up", "fixed_point.rounding"),
                      ("fixed_point.trace_max_spikes=-1", "fixed_point.trace_max_spikes"),
                      ("circuit_backend=loihi", "circuit_backend")):
        with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
            load_experiment("associative_learning", (item,))


def test_the_closed_loop_learns_in_eight_bit_chip_arithmetic(tmp_path):
    from snn_rat.experiment import run_experiment
    from snn_rat.export.nir import read

    run = run_experiment("associative_learning", out=tmp_path / "run", seed=0, figures=False,
                         overrides=("circuit_backend=fixed_point", "fixed_point.weight_bits=8",
                                    "fixed_point.rounding=stochastic", "record_sensors=false", "phases.training.duration_s=45",
                                    "phases.test.duration_s=2", "phases.control.duration_s=2"))
    tr = run.summary["phases"]["training"]
    assert tr["bumper_contacts"] >= 3 and tr["avoidances"]["vibration"] >= 2
    assert run.summary["weight_end"] > 0.2 > run.summary["weight_start"]
    assert run.config["experiment"]["circuit_backend"] == "fixed_point"
    assert parse_nir(read(run.path / "circuit.nir")).names == SPEC.names   # the file the backend ran
