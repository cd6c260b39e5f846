"""`snn-rat run experiments/grid_cell_fields.toml`: the paper's grid-cell figure end to end."""

import json
import math

import numpy as np
import pytest

from snn_rat.results import store as record
from snn_rat.cli import main
from snn_rat.experiment import load_experiment, run_experiment

FIGURES = ("grid_walk", "grid_panels", "grid_profiles", "grid_multi", "place_cell", "grid_models")


@pytest.fixture(scope="module")
def grid_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "grid"
    assert main(["run", "experiments/grid_cell_fields.toml", "--out", str(out)]) == 0
    return out


def test_run_writes_figures_and_a_summary_per_panel(grid_run):
    run = record.load_run(grid_run)
    assert run.kind == "grid_cell_fields" and run.complete
    for name in FIGURES:
        assert (grid_run / "figures" / f"{name}.png").stat().st_size > 10_000
    s = json.loads((grid_run / "summary.json").read_text())
    ref = s["reference"]
    assert ref["s"] == 1.0 and ref["theta_deg"] == 45.0 and ref["phase"] == [0.5, 0.0]
    assert ref["gridness"] > 1.0
    for row in ("s", "theta_deg", "kappa", "zeta"):
        for p in s["panels"][row]:
            assert {"gridness", "spacing_m", "orientation_deg", "field_fraction"} <= set(p)
            assert p["spacing_m"] == pytest.approx(p["expected_spacing_m"], rel=0.03)
    ff = [p["field_fraction"] for p in s["panels"]["zeta"]]
    assert np.all(np.diff(ff) > 0)
    ptm = [p["peak_to_mean"] for p in s["panels"]["kappa"]]
    assert np.all(np.diff(ptm) > 0)
    assert s["place"]["n_fields"] == 1 and s["place"]["gridness"] < 0.3
    w = s["walk"]
    assert w["coverage"] >= 0.9 and w["max_radius_m"] < 1.3
    assert w["map_gridness"] > 0.5  # the grid shows through 10 minutes of spikes


def test_plot_redraws_the_grid_figures(grid_run):
    target = grid_run / "figures" / "grid_panels.png"
    target.unlink()
    assert main(["plot", str(grid_run)]) == 0
    assert target.exists()


def test_same_seed_same_arrays(grid_run, tmp_path):
    again = run_experiment("grid_cell_fields", out=tmp_path / "again", figures=False,
                           overrides=("walk.duration_s=600.0",))
    first = record.load_run(grid_run)["grid_fields"]
    for key in ("walk_xy", "walk_spikes", "walk_map", "reference_map"):
        assert np.array_equal(first[key], again["grid_fields"][key], equal_nan=True), key


def test_overrides_change_the_run(tmp_path):
    run = run_experiment("grid_cell_fields", out=tmp_path / "short", figures=False,
                         overrides=("walk.duration_s=30", "grid.s=2.0"), seed=3)
    assert run.summary["walk"]["duration_s"] == 30.0
    assert run.summary["reference"]["expected_spacing_m"] == pytest.approx(1 / math.sqrt(3))
    assert run.info["seed"] == 3
    assert run.config["experiment"]["grid"]["s"] == 2.0


@pytest.mark.parametrize("override,key", [
    ("grid.no_such=1", "grid.no_such"),
    ("grid.kappa=-1", "grid.kappa"),
    ("walk.motion.tau_speed_s=-0.5", "walk.motion.tau_speed_s"),
    ("place.centre_m=[2.0, 0.0]", "place.centre_m"),
    ("panels.zeta=[0.1, 0.9]", "panels.zeta"),
    ("robot.lidar.noise_std_m=0", "robot.lidar.noise_std_m"),
])
def test_bad_experiment_values_name_the_file_and_key(tmp_path, capsys, override, key):
    out = tmp_path / "never"
    assert main(["run", "experiments/grid_cell_fields.toml", "--out", str(out), "--set", override]) == 2
    err = capsys.readouterr().err
    assert key in err and ("grid_cell_fields.toml" in err or "--set" in err)
    assert not out.exists()


def test_unknown_kind_is_refused(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('kind = "maze_of_doom"\n')
    with pytest.raises(Exception, match="bad.toml: kind must be one of"):
        load_experiment(bad)
