"""The loihi2 preset against Lava's own Loihi 2 fixed-point simulation (``lava-nc``, in
its Python 3.10 side environment), learning included, on the recorded sensor spikes of a
closed-loop run.  Skipped, with the reason, where the side environment is missing."""

import numpy as np
import pytest

from snn_rat.backends.lava_env import lava_python

LAVA, WHY = lava_python()
pytestmark = pytest.mark.skipif(LAVA is None, reason=WHY)


def test_preset_and_lava_give_the_same_spikes_and_weights_on_a_recorded_bump(trained_test_phase, tmp_path):
    import nir

    from snn_rat.backends.fixed_point import parse_nir
    from snn_rat.backends.lava_env import phase_inputs, run_bridge
    from snn_rat.backends.loihi2 import input_raster, map_circuit, replay
    from snn_rat.export.nir import write_phase_circuit
    from snn_rat.results.store import load_run

    run = load_run(trained_test_phase.path)
    p = run.phase("training")
    names = [str(n) for n in p["neuron_names"]]
    vib = np.asarray(p["spike_t"])[np.asarray(p["spike_i"]) == names.index("vibration")]
    assert vib.size, "the training phase has no bump to learn from"
    start = max(0.0, round(float(vib[0]) - 4.0, 2))     # 4 s before the first bump, 2 s after
    path = write_phase_circuit(run, "training", tmp_path / "c.nir", start_s=start)
    circuit = map_circuit(parse_nir(nir.read(str(path))))
    si, st, n_steps, _ = phase_inputs(run, "training", circuit, start, 6.0)
    mine = replay(circuit, input_raster(circuit, si, st, n_steps), rng_seed=0)
    lava = run_bridge(path, si, st, n_steps, seed=0)
    for name, steps in mine["spikes"].items():
        assert np.array_equal(lava["spikes"][name], steps), name
    assert mine["spikes"]["motion"].size >= 3                # the bump fired the motion neuron
    plastic = next(d for d in circuit.denses if d.rule is not None)
    w_mine, w_lava = mine["weights"][plastic.name], lava["weights"][plastic.name]
    assert np.array_equal(w_lava, w_mine)
    assert w_mine[-1, 0, 0] > w_mine[0, 0, 0]                # and it learned


@pytest.fixture(scope="module")
def spatial_training(tmp_path_factory):
    """Seed 0 of experiments/spatial_memory.toml with 21 s of training (its first bump
    near 19.8 s) and every test phase cut to 1 s."""
    from snn_rat.experiment import run_experiment

    short = [f"phases.{p}.duration_s=1" for p in ("cue_hidden", "place_lesion", "intact", "control", "extinction")]
    over = ["phases.training.duration_s=21", "phases.cue_hidden.cue_off_after_s=0.5",
            "phases.control.cue_off_after_s=0.5", "record_sensors=false"] + short
    return run_experiment("spatial_memory", out=tmp_path_factory.mktemp("spatial") / "run", seed=0, figures=False,
                          overrides=tuple(over))


def test_preset_and_lava_agree_on_every_plastic_synapse_of_the_spatial_memory_circuit(spatial_training, tmp_path):
    """Ten plastic synapses onto motion (red and blue in one LearningDense, the eight
    place neurons, LIFs fed by the grid neurons, in another; one vth): a recorded bump
    replayed in Lava and in the preset gives every spike at the same step and every
    integer weight the same after every step."""
    import nir

    from snn_rat.backends.fixed_point import parse_nir
    from snn_rat.backends.lava_env import phase_inputs, run_bridge
    from snn_rat.backends.loihi2 import input_raster, map_circuit, replay
    from snn_rat.export.nir import write_phase_circuit
    from snn_rat.results.store import load_run

    run = load_run(spatial_training.path)
    p = run.phase("training")
    names = [str(n) for n in p["neuron_names"]]
    vib = np.asarray(p["spike_t"])[np.asarray(p["spike_i"]) == names.index("vibration")]
    assert vib.size, "the training phase has no bump to learn from"
    start = max(0.0, round(float(vib[0]) - 1.5, 2))     # 1.5 s before the first bump, 1 s after
    path = write_phase_circuit(run, "training", tmp_path / "c.nir", start_s=start)
    circuit = map_circuit(parse_nir(nir.read(str(path))))
    learners = [d for d in circuit.denses if d.rule is not None]
    assert sum(len(d.entries) for d in learners) == 10 and len(learners) == 2
    si, st, n_steps, _ = phase_inputs(run, "training", circuit, start, 2.5)
    mine = replay(circuit, input_raster(circuit, si, st, n_steps), rng_seed=0)
    lava = run_bridge(path, si, st, n_steps, seed=0)
    for name, steps in mine["spikes"].items():
        assert np.array_equal(lava["spikes"][name], steps), name
    assert mine["spikes"]["motion"].size >= 3                          # the bump fired the motion neuron
    assert sum(mine["spikes"][f"place_{k}"].size for k in range(8)) >= 3
    for d in learners:
        assert np.array_equal(lava["weights"][d.name], mine["weights"][d.name]), d.name
    w = mine["weights"]["place_to_motion"]
    assert np.any(w[-1] > w[0])                                         # a place learned the bump


@pytest.mark.parametrize("decay", [0.0, 1.2])
def test_preset_and_lava_agree_step_for_step_on_the_error_rule(tmp_path, decay):
    """The error rule (a Loihi3FLearningRule, the teacher's spikes into the post neuron's
    third-factor input; with a decay, its ``C x0 y3 w`` term and the post neuron's constant
    y3): cs plastic onto cr, us the teacher, 6 s of the preset's own closed-loop spikes of
    cs and us replayed in Lava and in the preset; every spike at the same step, the
    integer weight the same after every step, and it both rises and falls."""
    from snn_rat.backends.fixed_point import parse_nir
    from snn_rat.backends.lava_env import run_bridge
    from snn_rat.backends.loihi2 import Loihi2Backend, input_raster, map_circuit, replay
    from snn_rat.core.config import build
    from snn_rat.export.nir import roundtrip
    from snn_rat.model.circuit import CircuitSpec

    rule = {"rule": "error", "teacher": "us", "eta": 0.002, "w_min": 0.0, "w_max": 3.0, "decay": decay}
    spec = build(CircuitSpec, {"name": "t", "dt_s": 0.001, "neurons": [{"name": "cs"}, {"name": "us"}, {"name": "cr"}],
                               "synapses": [{"pre": "cs", "post": "cr", "weight": 0.3}],
                               "plastic": [{"pre": "cs", "post": "cr", **rule}]}, "test circuit")
    path = tmp_path / "c.nir"
    graph = roundtrip(spec, path=path)
    b = Loihi2Backend(spec, graph=graph, tick_period_s=0.05, seed=0)
    b.reset(learning=True)
    ii, tt = [], []
    for s in range(6):                     # cs at ~100 Hz; us at ~40 Hz in the first second of every four
        sp = b.run(1.0, lambda t: b.set_drives(np.array([3.0, 1.5 if s % 4 == 0 else 0.0, 0.0])))
        ii.append(sp.i)
        tt.append(sp.t + s)
    i, t = np.concatenate(ii), np.concatenate(tt)
    si, st = i[i != 2], t[i != 2]
    circuit = map_circuit(parse_nir(graph))
    mine = replay(circuit, input_raster(circuit, si, st, 6000), rng_seed=3)
    lava = run_bridge(path, si, st, 6000, seed=3)
    assert mine["spikes"]["cr"].size >= 20
    assert np.array_equal(lava["spikes"]["cr"], mine["spikes"]["cr"])
    w_mine, w_lava = mine["weights"]["cs_to_cr"], lava["weights"]["cs_to_cr"]
    assert np.array_equal(w_lava, w_mine)
    rule = next(d.rule for d in circuit.denses if d.rule is not None)
    assert ("* y3 * w" in rule.dw) == (decay > 0) and circuit.lif("cr").y3 == rule.y3
    w = w_mine[:, 0, 0]
    # the teacher in seconds 0 and 4: learned, unlearned, learned again, unlearned again
    assert w[999] > 2 * w[0] and w[3999] < w[0] and w[4999] > w[3999] + 20 and w[5999] < w[4999]
