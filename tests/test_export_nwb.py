"""The NWB export, read back with pynwb and checked with nwbinspector."""

import json

import numpy as np
import pytest

pynwb = pytest.importorskip("pynwb")


@pytest.fixture(scope="module")
def nwb_file(export_run, tmp_path_factory):
    from snn_rat.export.nwb import write

    return write(export_run, tmp_path_factory.mktemp("nwb") / "run.nwb")


def test_nwbinspector_finds_nothing_critical_or_against_best_practice(nwb_file):
    from nwbinspector import Importance, inspect_nwbfile

    messages = list(inspect_nwbfile(nwbfile_path=str(nwb_file)))
    bad = [m for m in messages if m.importance in (Importance.CRITICAL, Importance.BEST_PRACTICE_VIOLATION)]
    assert not bad, [(m.check_function_name, m.message) for m in bad]


def test_spikes_positions_epochs_and_events_read_back_as_the_run(export_run, nwb_file):
    run = export_run
    offsets = run.phase_offsets()
    with pynwb.NWBHDF5IO(str(nwb_file), mode="r") as io:
        nwb = io.read()
        units = nwb.units.to_dataframe()
        names = run.phase(run.phases[0]).names
        assert list(units["neuron"]) == names
        assert units["population"].tolist()[names.index("place_1")] == "place"
        for k, name in enumerate(names):
            want = np.concatenate([run.spikes(p)[name] + offsets[p] for p in run.phases])
            got = np.asarray(units["spike_times"].iloc[k])
            assert len(got) == len(want)
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
        assert sum(len(s) for s in units["spike_times"]) == sum(len(run.phase(p)["spike_t"]) for p in run.phases)

        behavior = nwb.processing["behavior"]
        pos = behavior["Position"]
        for series, (sx, sy) in (("true_pose", ("x", "y")), ("estimated_pose", ("pose_x", "pose_y")),
                                 ("odometry", ("odom_x", "odom_y"))):
            data = pos[series].data[:]
            assert np.array_equal(data[:, 0], run.timeline(sx)[1])
            assert np.array_equal(data[:, 1], run.timeline(sy)[1])
            assert pos[series].rate == pytest.approx(20.0)
        t, _ = run.timeline("t")
        assert np.allclose(pos["true_pose"].get_timestamps(), t, atol=1e-9)

        epochs = nwb.epochs.to_dataframe()
        assert list(epochs["phase"]) == run.phases
        assert epochs["start_time"].tolist() == pytest.approx([offsets[p] for p in run.phases])
        assert epochs["plasticity"].tolist() == [True, False, False]

        avoid = behavior["avoidances"].to_dataframe()
        assert len(run.events) >= 1 and len(avoid) == len(run.events)
        assert avoid["cause"].tolist() == [e["cause"] for e in run.events]
        assert (avoid["stop_time"] > avoid["start_time"]).all()

        vib = nwb.acquisition["imu_vibration"]
        assert vib.unit == "m/s^2" and len(vib.data) == sum(len(run.phase(p)["imu_t"]) for p in run.phases)
        imu_t = np.concatenate([run.phase(p)["imu_t"] + offsets[p] for p in run.phases])
        np.testing.assert_allclose(vib.get_timestamps(), imu_t, rtol=0, atol=1e-9)
        w = nwb.processing["plasticity"]["weight_color_to_motion"].data[:]
        assert np.array_equal(w, run.timeline("plastic_weights", "color->motion")[1])
        assert np.array_equal(nwb.processing["perception"]["red_fraction"].data[:], run.timeline("red_fraction")[1])
        assert json.loads(nwb.protocol) == json.loads(json.dumps(run.config))
        assert "robot" in nwb.subject.description and nwb.subject.species == "Rattus norvegicus"


def test_same_run_same_bytes(export_run, nwb_file, tmp_path):
    from snn_rat.export.nwb import write

    again = write(export_run, tmp_path / "again.nwb")
    assert again.read_bytes() == nwb_file.read_bytes()
