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
