"""The exported NIR graph, read back from disk and run in snnTorch on the recorded sensor
spikes of a closed-loop run, reproduces Brian2's motion spikes.

Needs the ``hardware`` extra (``pip install '.[hardware]'``: snnTorch and a CPU torch);
``.ci/run`` installs it and runs this file.
"""

import pytest

pytest.importorskip("torch", reason="torch is not installed: pip install '.[hardware]' to run the snnTorch replay")
pytest.importorskip("snntorch", reason="snnTorch is not installed: pip install '.[hardware]' to run the replay")

from snn_rat.results import store as record  # noqa: E402
from snn_rat.export.nir import read, run_snapshot, to_nir, write  # noqa: E402
from snn_rat.backends.snntorch_replay import replay_run_phase  # noqa: E402
from snn_rat.experiment import run_experiment  # noqa: E402


def check(result, min_spikes=10):
    m = result["motion"]
    assert m["brian2_spikes"] >= min_spikes
    assert abs(m["replay_spikes"] - m["brian2_spikes"]) <= 0.05 * m["brian2_spikes"], m
    assert m["matched_within_tol"] >= 0.9 and m["tol_s"] == 0.002, m


def test_trained_circuit_replays_a_60_s_test_phase(trained_test_phase, tmp_path):
    run = trained_test_phase
    spec, w, source = run_snapshot(run, "end")
    path = write(tmp_path / "trained.nir", to_nir(spec, w, source=source))
    result = replay_run_phase(read(path), record.load_run(run.path).phase("test"))
    assert result["duration_s"] == pytest.approx(60.0)
    check(result)


def test_vibration_driven_motion_replays_too(tmp_path):
    run = run_experiment("vibration_avoidance", out=tmp_path / "va", seed=0, figures=False,
                         overrides=("phases.avoidance.duration_s=60",))
    spec, w, source = run_snapshot(run, "start")
    path = write(tmp_path / "va.nir", to_nir(spec, w, source=source))
    result = replay_run_phase(read(path), run.phase("avoidance"))
    check(result, min_spikes=30)
    for name in ("place_0", "place_1", "place_2"):
        p = result[name]
        assert abs(p["replay_spikes"] - p["brian2_spikes"]) <= 0.05 * max(p["brian2_spikes"], 20)
