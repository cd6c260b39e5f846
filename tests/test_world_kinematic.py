"""The second world engine (worlds/kinematic): it follows the World protocol, and the
paper's experiment learns and avoids on it with no change but ``world = "kinematic"``:
the circuit, the loop and the controller know no engine."""

import math

import numpy as np
import pytest

from snn_rat.worlds import Pose, check_world, make_world
from snn_rat.worlds.spec import load_arena, load_robot


def world():
    return make_world("kinematic", load_arena(), *load_robot())


def test_the_kinematic_world_follows_the_world_protocol():
    report = check_world(world())
    assert report["lidar_rays"] == 271 and report["camera_shape"] == (48, 64, 3)


def test_it_sees_the_red_arc_ahead_feels_the_bars_and_stops_at_the_wall():
    from snn_rat.perception.color import detect_colors

    w = world()
    obs, _ = w.reset(0, {"start": Pose(0.0, 0.0, 0.0)})        # facing the red arc at 0 deg
    assert detect_colors(obs.camera.image)["red"].fraction > 0.2
    obs, _ = w.reset(0, {"start": Pose(0.0, 0.0, math.pi)})    # facing away
    assert detect_colors(obs.camera.image)["red"].fraction == 0.0
    assert np.nanmin(obs.lidar.ranges) == pytest.approx(1.3 - 0.03, abs=0.05)  # the wall all round
    w.reset(0, {"start": Pose(0.0, 0.0, 0.0)})
    peaks, bumps, walls = [], 0, 0
    for _ in range(120):                                        # 6 s at 0.25 m/s: over the bars, into the wall
        w.start_step(0.25, 0.25)
        obs, info = w.result()
        peaks.append(obs.imu.peak)
        bumps += info.bumper_contact
        walls += info.wall_contact
    assert max(peaks) > 5.0 and bumps > 0 and walls > 0
    assert math.hypot(info.true_pose.x, info.true_pose.y) <= 1.3
    obs, _ = w.reset(0, {"bumpers": False, "start": Pose(0.0, 0.0, 0.0)})
    for _ in range(40):
        w.start_step(0.25, 0.25)
        obs, info = w.result()
        assert obs.imu.peak < 5.0 and not info.bumper_contact


def test_bad_use_is_refused():
    with pytest.raises(ValueError, match="no window"):
        make_world("kinematic", load_arena(), *load_robot(), gui=True)
    with pytest.raises(ValueError, match="unknown reset options"):
        world().reset(0, {"lights": False})
    with pytest.raises(RuntimeError, match="reset"):
        world().step(0.1, 0.1)


def test_the_paper_experiment_learns_and_avoids_red_in_the_kinematic_world(tmp_path):
    from snn_rat.experiment import run_experiment

    run = run_experiment("associative_learning", out=tmp_path / "run", seed=0, figures=False,
                         overrides=("world=kinematic", "record_sensors=false", "phases.training.duration_s=120",
                                    "phases.test.duration_s=60", "phases.control.duration_s=60"))
    s = run.summary
    assert run.config["experiment"]["world"] == "kinematic"
    assert s["weight_start"] < 0.1 and s["weight_end"] > 0.5           # red came to predict a bump
    test, control = s["phases"]["test"], s["phases"]["control"]
    assert test["avoidances"]["color"] >= 1 and control["avoidances"]["color"] == 0
    assert test["red_zone_entries"] < control["red_zone_entries"]
