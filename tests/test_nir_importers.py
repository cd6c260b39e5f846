"""The default NIR export in the toolchains' own importers: snnTorch's ``import_from_nir``
and Norse's ``from_nir`` load it without a hang and run the recorded sensor spikes of a
closed-loop test phase; what they give back is measured against Brian2's spikes, and the
conventions that make them differ (``snn_rat.backends.nir_importers``, docs/PORTING.md)
are checked as they are.

Needs the ``hardware`` extra (``pip install '.[hardware]'``); ``.ci/run`` installs it and
runs this file.
"""

import numpy as np
import pytest

pytest.importorskip("torch", reason="torch is not installed: pip install '.[hardware]'")
pytest.importorskip("snntorch", reason="snnTorch is not installed: pip install '.[hardware]'")
pytest.importorskip("nirtorch", reason="nirtorch is not installed: pip install '.[hardware]'")
pytest.importorskip("norse", reason="Norse is not installed: pip install '.[hardware]'")

from snn_rat.backends import nir_importers as ni  # noqa: E402
from snn_rat.export.nir import read, run_snapshot, to_nir, write  # noqa: E402


@pytest.fixture(scope="module")
def trained(trained_test_phase, tmp_path_factory):
    """The export of the end weight of ``trained_test_phase`` (conftest), written to disk
    and read back."""
    run = trained_test_phase
    spec, w, source = run_snapshot(run, "end")
    return run, read(write(tmp_path_factory.mktemp("importers") / "trained.nir", to_nir(spec, w, source=source)))


def test_the_populations_layout_is_refused_with_the_layout_that_works(trained):
    run, _ = trained
    spec, w, _ = run_snapshot(run, "end")
    with pytest.raises(ValueError, match="layout 'single'"):
        ni.load_norse(to_nir(spec, w, layout="populations"), 1e-3)


def test_norse_loads_the_default_export_and_runs_the_test_phase_close_to_brian2(trained):
    run, g = trained
    res = ni.run_importer(g, run.phase("test"), "norse")
    # the only message is nirtorch's notice that Norse calls its older loader
    assert all("nirtorch.load is being deprecated" in m for m in res["messages"]), res["messages"]
    m = res["motion"]
    assert res["duration_s"] == pytest.approx(60.0) and m["brian2_spikes"] >= 20
    # Norse steps by forward Euler and lets a spike's jump reach the threshold in the step
    # it arrives; Brian2 decays it once first: motion fires more often (measured +23%,
    # half its spikes within 2 ms), never less, never wildly more
    assert 1.0 <= m["count_ratio"] <= 1.5, m
    assert m["matched_within_tol"] >= 0.4, m
    for name in ("place_1", "place_2"):
        p = res[name]
        assert abs(p["count_ratio"] - 1.0) <= 0.15, (name, p)


def test_snntorch_loads_the_default_export_without_a_hang_but_fixes_its_own_time_step(trained):
    run, g = trained
    module, messages = ni.load_snntorch(g)
    assert any("dt: 0.0001" in m for m in messages), messages
    # one threshold scaling for the whole LIF node, from its first time constant (100 ms):
    # motion (20 ms) needs 1 / (1e-4 / 0.02) = 200 and gets 1000
    assert np.allclose(module.neurons.threshold.detach().numpy(), 1000.0)
    # stepped at its 0.1 ms as it asks (the first 3 s of the phase: 30,000 steps), motion is silent
    res = ni.run_importer(g, run.phase("test"), "snntorch", seconds=3.0)
    assert res["motion"]["replay_spikes"] == 0 and res["motion"]["brian2_spikes"] >= 5, res["motion"]


def test_snntorch_with_the_circuit_time_step_set_after_import_runs_like_norse(trained):
    run, g = trained
    res = ni.run_importer(g, run.phase("test"), "snntorch", patched=True, seconds=30.0)
    m = res["motion"]
    assert 1.0 <= m["count_ratio"] <= 1.5 and m["matched_within_tol"] >= 0.3, m
