"""The `snn-rat world` demo end to end, run folders, and their failure modes."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from snn_rat.results import store as record
from snn_rat.cli import main


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "demo"
    assert main(["world", "--out", str(out), "--seed", "0"]) == 0
    return out


def test_world_demo_writes_a_complete_run_with_figures(demo_run):
    run = record.load_run(demo_run)
    assert run.kind == "world_demo" and run.complete
    for name in ("world_top", "lidar_views", "vibration", "camera_frames"):
        assert (demo_run / "figures" / f"{name}.png").stat().st_size > 10_000
    s = run.summary
    assert s["bumper_span_peaks_m_s2"][0] > 5.0
    assert s["flat_driving_max_vibration_m_s2"] < 1.0
    assert 0 < s["odometry_error_fraction"] < 0.1
    assert s["distance_m"] > 3.0
    d = run["world"]
    # the path crossed the bumpers, reached the wall and came back near the centre
    assert d["tick_x"].max() > 1.0 and d["tick_bumper_contact"].any()
    assert math.hypot(d["tick_x"][-1], d["tick_y"][-1]) < 0.3
    assert d["camera_frames"].dtype == np.uint8 and d["camera_mask_red"].any()
    assert run.config["arena"]["radius_m"] == 1.3  # resolved config saved with the run


def test_plot_redraws_from_the_saved_run(demo_run):
    fig = demo_run / "figures" / "vibration.png"
    fig.unlink()
    assert main(["plot", str(demo_run)]) == 0
    assert fig.exists()


def test_existing_run_is_never_overwritten(demo_run, capsys):
    before = (demo_run / "world.npz").read_bytes()
    assert main(["world", "--out", str(demo_run)]) == 2
    assert "not empty" in capsys.readouterr().err
    assert (demo_run / "world.npz").read_bytes() == before


def test_bad_config_fails_before_anything_is_simulated(tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["world", "--out", str(out), "--set", "arena.bumpers[0].height_m=-0.01"]) == 2
    err = capsys.readouterr().err
    assert "open_field.toml" in err and "arena.bumpers[0].height_m must be > 0" in err
    assert not out.exists()


def test_same_seed_same_run(demo_run, tmp_path):
    again = tmp_path / "again"
    assert main(["world", "--out", str(again), "--seed", "0"]) == 0
    a, b = record.load_run(demo_run)["world"], record.load_run(again)["world"]
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k]), k


def test_load_run_reports_corrupt_folders(tmp_path):
    with pytest.raises(record.RunError, match="not a folder"):
        record.load_run(tmp_path / "missing")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(record.RunError, match="run.json: missing"):
        record.load_run(empty)
    run = record.create_run_dir(tmp_path / "r", "test", 0, {"a": 1})
    (run / "run.json").write_text("{not json")
    with pytest.raises(record.RunError, match="corrupt JSON"):
        record.load_run(run)
    run2 = record.create_run_dir(tmp_path / "r2", "test", 0, {"a": 1})
    (run2 / "data.npz").write_bytes(b"PK\x03\x04garbage")
    with pytest.raises(record.RunError, match="data.npz: corrupt array file"):
        record.load_run(run2)


def test_interrupted_run_is_loadable_and_marked(tmp_path):
    run = record.create_run_dir(tmp_path / "r", "test", 7, {"k": 1})
    record.write_arrays(run / "part.npz", {"x": np.arange(3)})
    record.mark(run, "interrupted")
    loaded = record.load_run(run)
    assert not loaded.complete and loaded.info["status"] == "interrupted"
    assert loaded["part"]["x"].tolist() == [0, 1, 2]
    assert json.loads((run / "config.json").read_text()) == {"k": 1}


def test_atomic_write_leaves_no_temp_files(tmp_path):
    record.write_json(tmp_path / "a.json", {"x": np.float64(1.5), "y": np.arange(2)})
    assert json.loads((tmp_path / "a.json").read_text()) == {"x": 1.5, "y": [0, 1]}
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]


def test_seed_lists_and_a_sweep_refuses_a_used_folder(tmp_path, capsys):
    from snn_rat.core.config import ConfigError
    from snn_rat.sweeps import parse_seeds

    assert parse_seeds("0-4") == [0, 1, 2, 3, 4]
    assert parse_seeds("0,2,5") == [0, 2, 5]
    assert parse_seeds("1-2,7") == [1, 2, 7]
    for bad in ("", "x", "4-1", "-3", "1.5"):
        with pytest.raises(ConfigError, match="seeds"):
            parse_seeds(bad)
    used = tmp_path / "sweep"
    used.mkdir()
    (used / "keep.txt").write_text("mine")
    assert main(["sweep", "--seeds", "0", "--out", str(used), "--quiet"]) == 2
    assert "not empty and holds no sweep" in capsys.readouterr().err
    assert (used / "keep.txt").read_text() == "mine" and len(list(used.iterdir())) == 1


@pytest.mark.parametrize("argv, words", [
    (["run", "--set", "phases.training.duration_s=1e12"], ["phases.training.duration_s", "PB of memory",
                                                          "associative_learning.toml"]),
    (["run", "--seed", "-3"], ["--seed", ">= 0", "-3"]),
    (["seeds", "--seeds", "x"], ["--seeds", "0-4", "'x'"]),
    (["sweep", "--seeds", "0", "--vary", "circuit.plastic[0].eta"], ["--vary", "KEY=V1,V2"]),
    (["sweep", "--seeds", "0", "--vary", "circuit.plasticity.eta=1e-4,3e-4"], ["plasticity"]),
    (["export", "nir", "--weight-bits", "99"], ["--weight-bits", "2 to 16", "99"]),
])
def test_bad_command_lines_fail_cleanly_and_write_nothing(argv, words, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    tail = ["-o", str(out / "c.nir")] if argv[0] == "export" else ["--out", str(out)]
    assert main(argv + tail) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "invalid literal" not in err
    for w in words:
        assert w in err, (w, err)
    assert not out.exists() and not (tmp_path / "runs").exists()


_READS: dict | None = None


def _count_reads(event, args):
    if _READS is not None and event == "open" and isinstance(args[0], (str, Path)):
        path, mode = str(args[0]), str(args[1] if len(args) > 1 else "r")
        if path.endswith((".toml", ".urdf")) and "w" not in mode and "a" not in mode:
            key = str(Path(path).resolve())
            _READS[key] = _READS.get(key, 0) + 1


def test_snn_rat_run_reads_every_file_of_its_experiment_once(tmp_path):
    """The experiment file, its arena, robot, circuit and bindings and the robot's URDF are
    each read once by the package's own Python per ``snn-rat run`` (counted with an audit
    hook on ``open``; pybullet opening the URDF in its C code is not counted)."""
    import sys

    global _READS
    sys.addaudithook(_count_reads)  # stays for the process; counts only while _READS is a dict
    _READS = {}
    try:
        rc = main(["run", "--out", str(tmp_path / "run"), "--quiet", "--set", "parallel=false",
                   "--set", "phases.training.duration_s=1", "--set", "phases.test.duration_s=1",
                   "--set", "phases.control.duration_s=1"])
        reads = dict(_READS)
    finally:
        _READS = None
    assert rc == 0
    names = {Path(p).relative_to(Path(p).parents[1]).as_posix() if "bindings" in p else Path(p).name: n
             for p, n in reads.items()}
    assert {"associative_learning.toml", "open_field.toml", "rat_bot.toml", "bindings/associative.toml",
            "associative.toml", "rat_bot.urdf"} <= set(names), names
    assert all(n == 1 for n in reads.values()), reads
