"""The closed loop with real Brian2 and real pybullet: learning, latency, determinism."""


import numpy as np
import pytest

from snn_rat.cli import main
from snn_rat.experiment import load_experiment, run_experiment
from snn_rat.results import store as record
from snn_rat.tasks.closed_loop import PhaseSpec, make_loop, run_phase, summarize

TRAIN = PhaseSpec(30.0, bumpers=True, vibration=True, plasticity=True)
TEST = PhaseSpec(40.0, bumpers=False, vibration=False, plasticity=False, weight="learned")


@pytest.fixture(scope="module")
def exp():
    return load_experiment("associative_learning")[0]


@pytest.fixture(scope="module")
def training(exp):
    """30 s of training, seed 3, world in its own process; and the same in this process."""
    runs = {}
    for parallel in (True, False):
        loop, files = make_loop(exp, 3, parallel=parallel)
        try:
            runs[parallel] = (run_phase(loop, files, "training", TRAIN, 3), files, loop.backend.weights())
        finally:
            loop.close()
    return runs


def test_same_seed_same_run_bit_for_bit_in_or_out_of_process(training):
    a, _, wa = training[True]
    b, _, wb = training[False]
    for key in a.ticks:
        assert np.array_equal(a.ticks[key], b.ticks[key], equal_nan=True), key
    assert np.array_equal(a.spike_i, b.spike_i) and np.array_equal(a.spike_t, b.spike_t)
    assert np.array_equal(wa, wb)
    assert a.events == b.events


def test_weight_does_not_move_before_the_first_bump_and_steps_up_at_it(training):
    rec, _, _ = training[True]
    tk = rec.ticks
    bumps = np.flatnonzero(tk["bumper_contact"] > 0)
    assert bumps.size, "the robot should reach the bumpers in 30 s"
    first = bumps[0]
    w = tk["plastic_weights"][:, 0]
    assert np.all(w[:first + 1] == w[0])               # not a bit of change before the bump
    assert w[-1] > w[0] + 0.05                          # the exposure raised it
    causes = [e["cause"] for e in rec.events]
    assert causes and causes[0] == "vibration"


def test_sensor_to_motor_latency_is_exactly_one_tick(training):
    rec, files, _ = training[True]
    tk = rec.ticks
    i_motion = files.circuit.index("motion")
    over = np.flatnonzero(tk["vibration_peak"] > files.bindings.inputs["vibration"].threshold_m_s2)
    j = over[0]                                          # first observation over threshold
    assert tk["mode"][j] == 0                           # exploring when it happens
    assert np.all(tk["counts"][:j, i_motion] == 0)       # motion silent before
    assert tk["counts"][j, i_motion] > 0                 # it fires during [t_j, t_j+1) ...
    ev = rec.events[0]
    assert ev["t"] == pytest.approx(tk["t"][j + 1])      # ... and the turn starts at t_j+1
    assert tk["left"][j] > 0 and tk["left"][j + 1] < 0 and tk["right"][j + 1] < 0  # backing off


def test_trained_robot_turns_at_red_without_any_vibration(exp):
    loop, files = make_loop(exp, 1, parallel=True)
    try:
        learned = np.array(files.circuit.initial_weights())
        learned[files.circuit.plastic_indices()[0]] = 1.2
        trained = run_phase(loop, files, "test", TEST, 1, learned)
        control = run_phase(loop, files, "control", PhaseSpec(40.0, bumpers=False, vibration=False,
                                                               plasticity=False, weight="initial"), 1)
    finally:
        loop.close()
    s = summarize([trained, control], files.arena, exp)["phases"]
    assert s["test"]["avoidances"]["color"] >= 1 and s["test"]["avoidances"]["vibration"] == 0
    assert s["control"]["avoidances_total"] == 0
    assert s["test"]["spikes"]["vibration"] == 0 and s["test"]["bumper_contacts"] == 0
    assert s["test"]["closest_to_red_wall_m"] > s["control"]["closest_to_red_wall_m"]


def test_halving_the_neural_dt_barely_changes_the_outcome(exp):
    from dataclasses import replace

    out = {}
    for dt in (0.001, 0.0005):
        loop, files = make_loop(replace(exp, dt_s=dt), 2, parallel=True)
        try:
            learned = np.array(files.circuit.initial_weights())
            learned[files.circuit.plastic_indices()[0]] = 1.2
            out[dt] = run_phase(loop, files, "test", PhaseSpec(20.0, bumpers=False, vibration=False,
                                                                plasticity=False, weight="learned"), 2, learned)
        finally:
            loop.close()
    a, b = out[0.001], out[0.0005]
    ta, tb = a.events[0]["t"], b.events[0]["t"]
    assert abs(ta - tb) <= 0.1  # the first colour-triggered turn within two ticks
    ka = int(round(ta / 0.05))
    assert np.allclose(a.ticks["x"][:ka], b.ticks["x"][:ka], atol=1e-9)  # same path until then
    na, nb = (np.sum(r.spike_i == r.names.index("color")) for r in (a, b))
    assert nb == pytest.approx(na, rel=0.1)


def test_a_real_sigint_ends_the_phase_at_the_end_of_its_tick(tmp_path):
    """The progress callback runs inside tick 59 (t = 3 s); a real SIGINT sent there stops
    training at tick 60: 60 ticks saved, marked incomplete, no later phase."""
    import os
    import signal

    from snn_rat.experiment import RunInterrupted

    def interrupt(phase, t, duration, wall):
        if t >= 3.0:
            os.kill(os.getpid(), signal.SIGINT)

    out = tmp_path / "cut"
    with pytest.raises(RunInterrupted) as stop:
        run_experiment("associative_learning", out=out, figures=False, progress=interrupt)
    assert stop.value.exit_code == 130 and stop.value.where == {"phase": "training", "tick": 60, "t_s": 3.0,
                                                                 "saved": True}
    run = record.load_run(out)
    assert run.status == "interrupted" and run.info["stopped"]["tick"] == 60
    assert run.phase_status() == {"training": False}
    assert len(run.phase("training").t) == 60
    assert run.summary["phases"]["training"]["complete"] is False
    assert signal.getsignal(signal.SIGINT) is not None and signal.getsignal(signal.SIGTERM) == signal.SIG_DFL


@pytest.mark.parametrize("override,key", [
    ("circuit.neurons[0].tau_m_s=-0.01", "circuit.neurons[0].tau_m_s"),
    ("arena.bumpers[0].height_m=-0.01", "arena.bumpers[0].height_m"),
    ("phases.test.weight=best", "phases.test.weight"),
    ("behaviour.no_such=1", "behaviour.no_such"),
])
def test_bad_values_stop_the_run_before_any_folder_exists(tmp_path, capsys, override, key):
    out = tmp_path / "never"
    assert main(["run", "--out", str(out), "--set", override]) == 2
    assert key in capsys.readouterr().err
    assert not out.exists()


def test_a_run_has_its_figures_and_loads_back_by_name(tmp_path):
    import snn_rat

    run = snn_rat.run_experiment("associative_learning", out=tmp_path / "r", seed=3,
                                 overrides=("phases.training.duration_s=20", "phases.test.duration_s=5",
                                            "phases.control.duration_s=5"))
    names = ("trajectories", "raster", "weight", "spatial_firing", "after_learning")
    for name in names:
        assert (run.path / "figures" / f"{name}.png").stat().st_size > 10_000
    (run.path / "figures" / "weight.png").unlink()
    assert main(["plot", str(run.path)]) == 0
    assert (run.path / "figures" / "weight.png").exists()
    back = snn_rat.load_run(run.path)
    assert back.phases == ["training", "test", "control"]
    spikes = back.spikes("training")
    assert set(spikes) == {n["name"] for n in run.config["circuit"]["neurons"]}
    assert spikes["motion"].size > 0 and back.events and back.events[0]["cause"] == "vibration"
    # the weight after training's last tick: where the test starts
    assert back.summary["weight_end"] == float(back.phase("test").column("plastic_weights", "color->motion")[0])
    assert back.config["circuit"]["plastic"][0]["eta"] == pytest.approx(3e-4)  # resolved config saved
    assert back.unit("x") == "m" and back.unit("red_fraction") == "1" and back.unit("in_zone") == "bool"
