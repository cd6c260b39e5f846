"""The rat-like random walk: coverage, confinement, independence of the time step, seeding."""

import numpy as np
import pytest

from snn_rat.core import seeding
from snn_rat.analysis import square_edges
from snn_rat.spatial import RandomWalkSpec, path_stats, random_walk

SPEC = RandomWalkSpec()


def coverage(xy, radius, bin_m):
    ex, ey = square_edges(radius, bin_m)
    occ, _, _ = np.histogram2d(xy[:, 0], xy[:, 1], bins=(ex, ey))
    c = (ex[:-1] + ex[1:]) / 2
    X, Y = np.meshgrid(c, c, indexing="ij")
    inside = np.hypot(X, Y) < radius
    return float((occ[inside] > 0).mean())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ten_minutes_cover_the_arena_and_never_leave_it(seed):
    tr = random_walk(SPEC, 600.0, 0.02, seeding.rng(seed, "walk"))
    r = np.hypot(tr.xy[:, 0], tr.xy[:, 1])
    assert r.max() <= SPEC.arena_radius_m - SPEC.margin_m + 1e-12
    assert coverage(tr.xy, SPEC.arena_radius_m, 0.08) >= 0.90  # the experiment's walk bins


def test_walk_hugs_the_wall_a_little():
    tr = random_walk(SPEC, 1200.0, 0.02, seeding.rng(3, "walk"))
    r = np.hypot(tr.xy[:, 0], tr.xy[:, 1])
    ring_area = 1 - ((SPEC.arena_radius_m - 0.2) / SPEC.arena_radius_m) ** 2
    near = float((r > SPEC.arena_radius_m - 0.2).mean())
    assert ring_area < near < 2 * ring_area  # more time by the wall than uniform, not all of it


def test_halving_dt_keeps_speed_and_turning_statistics():
    a = path_stats(random_walk(SPEC, 2400.0, 0.02, seeding.rng(4, "walk")))
    b = path_stats(random_walk(SPEC, 2400.0, 0.01, seeding.rng(5, "walk")))
    for key in ("mean_speed_m_s", "mean_abs_turn_rad_s", "heading_change_std_rad"):
        assert b[key] == pytest.approx(a[key], rel=0.05), key
    assert a["mean_speed_m_s"] == pytest.approx(SPEC.mean_speed_m_s, rel=0.1)


def test_same_generator_same_walk():
    a = random_walk(SPEC, 30.0, 0.02, seeding.rng(7, "walk"))
    b = random_walk(SPEC, 30.0, 0.02, seeding.rng(7, "walk"))
    c = random_walk(SPEC, 30.0, 0.02, seeding.rng(8, "walk"))
    assert np.array_equal(a.xy, b.xy) and np.array_equal(a.heading, b.heading)
    assert not np.array_equal(a.xy, c.xy)


def test_bad_walk_arguments():
    with pytest.raises(ValueError, match="outside"):
        random_walk(SPEC, 1.0, 0.02, seeding.rng(0, "walk"), start=(1.29, 0.0))
    with pytest.raises(ValueError):
        random_walk(SPEC, 1.0, 0.0, seeding.rng(0, "walk"))
