"""Spatial cells against closed-form values (pure numpy, fast)."""

import math

import numpy as np
import pytest

from snn_rat.spatial import (GridCell, firing_centres, grid_rate, interference_rate,
                             landmark_response, nearest_centre_distance, observe_landmarks,
                             phase_shift_vector, place_cell_at, remapped_rate, rotation,
                             spacing_m, to_global, to_grid_frame, to_local)
from snn_rat.core.angles import wrap_angle
from snn_rat.spatial.grid import U_CENTRE, basis

PAPER_SIM = GridCell.from_vector([1.0, math.pi / 4, 0.5, 0.0], kappa=5.0, zeta=0.3, r_max=10.0)
PAPER_ROBOT = GridCell.from_vector([8.8, math.pi / 4, 0.5, 1.2], kappa=5.0, zeta=0.3)


def triangle_centres(cell, radius):
    """Centroids of the lattice triangles: the points farthest from every firing centre."""
    a = np.linalg.inv(basis(cell.s, cell.theta).T)
    v = firing_centres(cell, radius)
    return np.concatenate([v + (a[:, 0] + (a[:, 0] + a[:, 1])) / 3,
                           v + (a[:, 1] + (a[:, 0] + a[:, 1])) / 3])


@pytest.mark.parametrize("cell", [PAPER_SIM, PAPER_ROBOT, GridCell(2.3, 0.3, (0.1, 0.7), kappa=2, zeta=0.45)])
def test_rate_is_rmax_at_every_vertex_and_zero_at_triangle_centres(cell):
    v = firing_centres(cell, 1.3)
    assert len(v) >= 3
    g = to_grid_frame(v, cell)
    assert np.allclose(g, np.round(g), atol=1e-9)  # centres are the integer points of eq. 2
    assert np.allclose(grid_rate(v, cell), cell.r_max, atol=1e-9)
    c = triangle_centres(cell, 1.3)
    assert np.allclose(nearest_centre_distance(c, cell), U_CENTRE * cell.spacing_m, atol=1e-9)
    assert np.allclose(grid_rate(c, cell), 0.0, atol=1e-9)
    assert np.allclose(interference_rate(v, cell), cell.r_max, atol=1e-9)
    assert np.allclose(interference_rate(c, cell), 0.0, atol=1e-9)


def test_rate_is_bounded_and_peaks_only_at_centres():
    p = np.random.default_rng(0).uniform(-1.3, 1.3, (20000, 2))
    r = grid_rate(p, PAPER_SIM)
    assert r.min() >= 0 and r.max() <= PAPER_SIM.r_max
    d = nearest_centre_distance(p, PAPER_SIM)
    order = np.argsort(d)
    assert np.all(np.diff(r[order]) <= 1e-12)  # monotonic in the distance to the nearest centre


def test_nearest_distance_matches_brute_force():
    cell = GridCell(1.7, 0.4, (0.3, 0.8))
    p = np.random.default_rng(1).uniform(-1.0, 1.0, (500, 2))
    v = firing_centres(cell, 3.0)
    brute = np.min(np.linalg.norm(p[:, None] - v[None], axis=2), axis=1)
    assert np.allclose(nearest_centre_distance(p, cell), brute, atol=1e-12)


def test_both_paper_vectors_give_visible_fields_in_their_arenas():
    # G = [1.0, pi/4, 0.5, 0] in the 1.3 m radius arena; G = [8.8, pi/4, 0.5, 1.2] in the 2.6 m one
    assert spacing_m(1.0) == pytest.approx(2 / math.sqrt(3))
    assert 3 <= len(firing_centres(PAPER_SIM, 1.3)) <= 12
    assert len(firing_centres(PAPER_ROBOT, 1.3)) > 100
    assert PAPER_ROBOT.spacing_m > 0.1  # larger than the bins a rate map of the robot would use
    # phase 1.2 cycles is the same cell as 0.2
    same = GridCell.from_vector([8.8, math.pi / 4, 0.5, 0.2])
    p = np.random.default_rng(2).uniform(-1, 1, (100, 2))
    assert np.allclose(grid_rate(p, PAPER_ROBOT), grid_rate(p, same), atol=1e-9)


def test_phase_shift_translates_the_map_by_the_expected_vector():
    dphi = np.array([0.23, -0.41])
    shifted = GridCell(PAPER_SIM.s, PAPER_SIM.theta, tuple(np.add(PAPER_SIM.phase, dphi)))
    t = phase_shift_vector(PAPER_SIM, dphi)
    assert np.allclose(basis(PAPER_SIM.s, PAPER_SIM.theta).T @ t, dphi)
    p = np.random.default_rng(3).uniform(-1.3, 1.3, (2000, 2))
    base = GridCell(PAPER_SIM.s, PAPER_SIM.theta, PAPER_SIM.phase)
    assert np.allclose(grid_rate(p + t, shifted), grid_rate(p, base), atol=1e-12)


def test_orientation_rotates_the_map():
    a = GridCell(1.3, 0.2)
    b = GridCell(1.3, 0.2 + 0.5)
    p = np.random.default_rng(4).uniform(-1, 1, (1000, 2))
    c, s = math.cos(0.5), math.sin(0.5)
    assert np.allclose(grid_rate(p @ np.array([[c, s], [-s, c]]), b), grid_rate(p, a), atol=1e-12)


def test_frame_rotation_and_translation_round_trip():
    rng = np.random.default_rng(5)
    p = rng.uniform(-2, 2, (1000, 2))
    for phi in (0.0, 0.7, -2.9, math.pi):
        w = rng.uniform(-1, 1, 2)
        assert np.max(np.abs(to_local(to_global(p, phi, w), phi, w) - p)) < 1e-12
        assert np.max(np.abs(to_global(to_local(p, phi, w), phi, w) - p)) < 1e-12


def test_rotation_is_the_transpose_the_paper_describes():
    r = rotation(math.pi / 2)
    assert np.allclose(r, [[0, 1], [-1, 0]])  # [[cos, -sin], [sin, cos]]^T at 90 deg
    assert np.allclose(to_global([1.0, 0.0], math.pi / 2, [0, 0]), [0.0, -1.0])


def test_remapping_evaluates_a_local_cell_in_the_global_frame():
    cell = GridCell(1.5, 0.1, (0.2, 0.6))
    phi, w = 0.6, np.array([0.4, -0.2])
    local = np.random.default_rng(6).uniform(-1, 1, (500, 2))
    assert np.allclose(remapped_rate(to_global(local, phi, w), cell, phi, w), grid_rate(local, cell), atol=1e-12)


def test_bearings_wrap_across_pi():
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    # 179 deg and -179 deg are 2 deg apart: the landmark response is nearly maximal
    near = landmark_response([[1.0]], [[math.radians(179)]], [1.0], [math.radians(-179)], 0.2, 0.3)
    far = landmark_response([[1.0]], [[math.radians(179)]], [1.0], [math.radians(0)], 0.2, 0.3)
    assert near[0] == pytest.approx(math.exp(-math.radians(2) ** 2 / 0.09))
    assert far[0] < 1e-10
    # a landmark straight behind a robot heading +x, seen from either side of the axis
    _, b = observe_landmarks(np.array([[0.0, 1e-9], [0.0, -1e-9]]), np.zeros(2), [[-1.0, 0.0]])
    assert abs(abs(b[0, 0]) - math.pi) < 1e-6 and abs(abs(b[1, 0]) - math.pi) < 1e-6


def test_landmark_response_is_a_sum_of_gaussians():
    d = np.array([1.0, 2.0])
    th = np.array([0.1, -0.5])
    assert landmark_response(d, th, d, th, 0.3, 0.4) == pytest.approx(2.0)
    out = landmark_response(d + [0.3, 0.0], th + [0.0, 0.4], d, th, 0.3, 0.4)
    assert out == pytest.approx(2 * math.exp(-1.0))
    with pytest.raises(ValueError):
        landmark_response(d, th, d, th, 0.0, 0.4)


def test_place_cell_fires_at_its_centre_only():
    pc = place_cell_at((0.3, 0.2), [1.2, 1.53, 1.94, 2.47, 3.14, 4.0], np.radians([0, 10, 20, 30, 40, 50]))
    assert pc.rate(np.array([0.3, 0.2])) == pc.r_max
    assert pc.drive(np.array([0.3, 0.2])) == pytest.approx(1.0)
    for g in pc.grid_cells:
        assert grid_rate(np.array([0.3, 0.2]), g) == pytest.approx(g.r_max)


def test_bad_grid_parameters_are_refused():
    with pytest.raises(ValueError, match="s must be"):
        GridCell(-1.0, 0.0)
    with pytest.raises(ValueError, match="zeta"):
        GridCell(1.0, 0.0, zeta=0.9)
    with pytest.raises(ValueError, match="kappa"):
        GridCell(1.0, 0.0, kappa=0.0)
