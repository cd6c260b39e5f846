"""The pose the grid cells read: the wall fit, the arc's ends, finding the robot from
nothing, and the estimate in the real closed loop (real Brian2, real pybullet), where the
road bumpers throw odometry off."""

import math

import numpy as np
import pytest

from snn_rat.perception.color import detect_colors
from snn_rat.perception.localisation import ArenaMap, Localiser, LocaliserSpec, fit_wall
from snn_rat.worlds.observation import Pose


def scan_from(pose, radius=1.3, n=270, noise=0.003, rng=None):
    """A LiDAR scan of a circular wall from ``pose`` (robot frame), 270 deg field."""
    rng = rng or np.random.default_rng(0)
    a = np.radians(np.linspace(-135, 134, n))
    x, y, yaw = pose
    d = np.stack([np.cos(a + yaw), np.sin(a + yaw)], 1)
    p = np.array([x, y])
    b = d @ p
    r = -b + np.sqrt(b * b - (p @ p - radius ** 2))
    return a, r + noise * rng.standard_normal(n)


def test_the_wall_fit_finds_the_centre_despite_floor_hits():
    a, r = scan_from((0.4, -0.3, 0.7))
    r[:40] = 0.5  # a tilted robot's rays hitting the floor
    fix = fit_wall(a, r, 1.3)
    want = np.array([[math.cos(-0.7), -math.sin(-0.7)], [math.sin(-0.7), math.cos(-0.7)]]) @ np.array([-0.4, 0.3])
    assert np.allclose(fix.centre, want, atol=0.003)
    assert fix.inliers >= 225


def test_the_arc_ends_are_the_colour_runs_boundaries():
    img = np.full((48, 64, 3), 200, np.uint8)
    img[:, 20:40] = (220, 20, 20)
    blob = detect_colors(img, ("red",), 60.0)["red"]
    focal = 32 / math.tan(math.radians(30))
    assert blob.left_rad == pytest.approx(math.atan((32 - 20) / focal))
    assert blob.right_rad == pytest.approx(math.atan((32 - 40) / focal))
    img[:, :40] = (220, 20, 20)  # reaching the left border: that end is not seen
    blob = detect_colors(img, ("red",), 60.0)["red"]
    assert math.isnan(blob.left_rad) and math.isfinite(blob.right_rad)


def _edges_seen(pose, arena: ArenaMap, cam=(0.1, 0.0), hfov=math.radians(60)):
    x, y, yaw = pose
    k = np.array([x, y]) + np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]) @ np.array(cam)
    (e0, e1), = arena.ends("red")
    out = []
    for e in (e1, e0):
        b = math.atan2(e[1] - k[1], e[0] - k[0]) - yaw
        out.append((b + math.pi) % (2 * math.pi) - math.pi)
    return [b if abs(b) < hfov / 2 else math.nan for b in out]


@pytest.mark.parametrize("pose", [(0.2, 0.1, 0.3), (-0.6, 0.4, -0.2), (0.1, -0.8, 0.9)])
def test_a_lost_robot_is_found_from_the_wall_and_one_view_of_the_arc(pose):
    from types import SimpleNamespace

    arena = ArenaMap(1.3, arcs=(("red", math.radians(-30), math.radians(30)),))
    loc = Localiser(LocaliserSpec(), arena, (0.1, 0.0))
    loc.reset(None)
    left, right = _edges_seen(pose, arena)
    assert math.isfinite(left) or math.isfinite(right)
    a, r = scan_from(pose)
    obs = SimpleNamespace(odom_pose=Pose(0, 0, 0), imu=SimpleNamespace(peak=0.0),
                          lidar=SimpleNamespace(t=0.0, angles=a, ranges=r),
                          camera=SimpleNamespace(t=0.0))
    blob = SimpleNamespace(fraction=0.2, left_rad=left, right_rad=right)
    est = loc.update(obs, {"red": blob})
    assert loc.localised
    assert math.hypot(est.x - pose[0], est.y - pose[1]) < 0.02
    assert abs((est.yaw - pose[2] + math.pi) % (2 * math.pi) - math.pi) < math.radians(1.5)


@pytest.fixture(scope="module")
def bumpy_run(tmp_path_factory):
    """90 s of training over the bumpers, then 20 s from a random start, seed 0."""
    from snn_rat.experiment import run_experiment

    out = tmp_path_factory.mktemp("loc") / "run"
    return run_experiment("associative_learning", out=out, figures=False,
                          overrides=("phases.training.duration_s=90", "phases.test.duration_s=20",
                                     "phases.test.start=random", "phases.control.duration_s=5"))


def test_the_estimate_holds_over_the_bumpers_where_odometry_drifts(bumpy_run):
    tr = bumpy_run.summary["phases"]["training"]
    assert tr["bumper_contacts"] >= 2
    loc = tr["localisation"]
    assert loc["position_median_m"] <= 0.03 and loc["position_p95_m"] <= 0.10 and loc["position_max_m"] <= 0.25
    assert loc["heading_median_deg"] <= 3.0
    d = bumpy_run.phase("training")
    odom = np.hypot(d.stream("x") - d.stream("odom_x"), d.stream("y") - d.stream("odom_y"))
    assert np.max(odom) > 3 * loc["position_max_m"]  # the control: raw odometry is thrown off


def test_from_a_random_start_the_robot_is_found_within_ten_seconds(bumpy_run):
    d = bumpy_run.phase("test")
    t = d.t
    err = np.hypot(d.stream("x") - d.stream("pose_x"), d.stream("y") - d.stream("pose_y"))
    start = np.hypot(d.stream("x")[0], d.stream("y")[0])
    assert start > 0.05  # it did not start at the centre
    assert np.all(err[t >= 10.0] < 0.10)
    assert np.all(d.stream("localised")[t >= 10.0] > 0)


def test_odometry_localisation_is_the_control(tmp_path):
    from snn_rat.experiment import run_experiment

    run = run_experiment("associative_learning", out=tmp_path / "odo", figures=False,
                         overrides=("localisation=odometry", "phases.training.duration_s=40",
                                    "phases.test.duration_s=1", "phases.control.duration_s=1"))
    d = run.phase("training")
    assert np.array_equal(d.stream("pose_x"), d.stream("odom_x"))
    assert np.array_equal(d.stream("pose_yaw"), d.stream("odom_yaw"))


def test_the_landmark_weight_is_eq8_for_one_landmark():
    from snn_rat.perception.localisation import landmark_weight
    from snn_rat.spatial.place import landmark_response

    for dd, dth in ((0.0, 0.0), (0.1, 0.2), (-0.3, 3.0), (0.05, -3.1)):
        want = float(landmark_response([0.5 + dd], [dth], [0.5], [0.0], 0.15, math.radians(12)))
        assert landmark_weight(dd, dth, 0.15, math.radians(12)) == pytest.approx(want, rel=1e-12)
