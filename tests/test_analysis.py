"""Rate maps, gridness, spacing, orientation and spatial information, as the field measures them."""

import math

import numpy as np
import pytest

from snn_rat.analysis import (autocorrelogram, field_fraction, gaussian_field_information,
                              grid_stats, ideal_rate_map, peak_to_mean, place_fields, rate_map,
                              skaggs_information, square_edges)
from snn_rat.spatial import GridCell, place_cell_at

EDGES = square_edges(1.3, 0.02)


def circ_diff_deg(a, b, period=60.0):
    return abs((a - b + period / 2) % period - period / 2)


@pytest.mark.parametrize("s,theta_deg", [(1.0, 45.0), (1.5, 0.0), (2.0, 17.0), (0.8, 33.0), (8.8, 45.0)])
def test_measured_spacing_and_orientation_match_the_set_values(s, theta_deg):
    cell = GridCell(s, math.radians(theta_deg), (0.5, 0.0), kappa=5.0, zeta=0.3)
    edges = square_edges(1.3, 0.01) if s > 4 else EDGES
    st = grid_stats(ideal_rate_map(cell.rate, edges, 1.3))
    assert st.spacing_m == pytest.approx(cell.spacing_m, rel=0.03)
    assert circ_diff_deg(math.degrees(st.orientation_rad), math.degrees(cell.orientation_rad)) < 2.0


def test_default_grid_cell_is_gridlike_and_place_cell_is_not():
    ref = GridCell.from_vector([1.0, math.pi / 4, 0.5, 0.0], kappa=5.0, zeta=0.3)
    assert grid_stats(ideal_rate_map(ref.rate, EDGES, 1.3)).gridness > 1.0
    assert grid_stats(ideal_rate_map(ref.interference, EDGES, 1.3)).gridness > 1.0
    pc = place_cell_at((0.3, 0.2), [1.2, 1.53, 1.94, 2.47, 3.14, 4.0], np.radians([0, 10, 20, 30, 40, 50]))
    prm = ideal_rate_map(pc.rate, EDGES, 1.3)
    assert grid_stats(prm).gridness < 0.3
    fields = place_fields(prm, level=0.5, min_bins=1)
    assert len(fields) == 1
    assert np.allclose(fields[0].centroid_m, (0.3, 0.2), atol=0.02)


def test_a_square_lattice_is_not_gridlike():
    square = ideal_rate_map(lambda p: np.cos(2 * np.pi * p[..., 0] / 0.5)
                            + np.cos(2 * np.pi * p[..., 1] / 0.5) + 2, EDGES)
    assert grid_stats(square).gridness < 0


def test_zeta_widens_fields_and_kappa_sharpens_them():
    zetas = [0.1, 0.2, 0.3, 0.4, 0.5]
    frac = [field_fraction(ideal_rate_map(GridCell(1.0, math.pi / 4, (0.5, 0), kappa=5.0, zeta=z).rate,
                                          EDGES, 1.3)) for z in zetas]
    assert np.all(np.diff(frac) > 0), frac
    kappas = [1.0, 2.0, 5.0, 10.0, 20.0]
    ptm = [peak_to_mean(ideal_rate_map(GridCell(1.0, math.pi / 4, (0.5, 0), kappa=k, zeta=0.2).rate,
                                       EDGES, 1.3)) for k in kappas]
    assert np.all(np.diff(ptm) > 0), ptm


def test_autocorrelogram_centre_is_one_and_symmetric():
    rng = np.random.default_rng(0)
    m = rng.random((30, 25))
    m[3:6, 4:9] = np.nan
    ac = autocorrelogram(m)
    assert ac.shape == (59, 49)
    assert ac[29, 24] == pytest.approx(1.0)
    assert np.allclose(np.nan_to_num(ac), np.nan_to_num(ac[::-1, ::-1]), atol=1e-9)
    # a single lag computed by hand
    a, b = m[:-2, :-1], m[2:, 1:]
    ok = np.isfinite(a) & np.isfinite(b)
    assert ac[29 + 2, 24 + 1] == pytest.approx(np.corrcoef(a[ok], b[ok])[0, 1], abs=1e-9)


def test_skaggs_information_of_a_gaussian_field_matches_the_analytic_value():
    sigma = 0.1
    edges = square_edges(0.5, 0.005, centre=(0.5, 0.5))
    rm = ideal_rate_map(lambda p: 10 * np.exp(-((p[..., 0] - 0.5) ** 2 + (p[..., 1] - 0.5) ** 2) / (2 * sigma ** 2)),
                        edges)
    expected = gaussian_field_information(sigma, 1.0)
    assert expected == pytest.approx(math.log2(1 / (2 * math.pi * sigma ** 2)) - 1 / math.log(2))
    assert skaggs_information(rm) == pytest.approx(expected, rel=0.05)


def test_rate_map_is_occupancy_normalised_and_masks_unvisited_bins():
    edges = (np.linspace(0, 1, 5), np.linspace(0, 1, 5))
    xy = np.array([[0.1, 0.1]] * 30 + [[0.6, 0.6]] * 10)  # 3 s and 1 s at dt = 0.1
    rate = np.r_[np.full(30, 2.0), np.full(10, 8.0)]
    rm = rate_map(xy, 0.1, edges, rate=rate)
    assert rm.rate[0, 0] == pytest.approx(2.0) and rm.rate[2, 2] == pytest.approx(8.0)
    assert rm.occupancy[0, 0] == pytest.approx(3.0)
    assert np.isnan(rm.rate[3, 3])
    spikes = rate_map(xy, 0.1, edges, spikes_xy=np.array([[0.1, 0.1]] * 6 + [[0.6, 0.6]] * 8))
    assert spikes.rate[0, 0] == pytest.approx(2.0) and spikes.rate[2, 2] == pytest.approx(8.0)
    smooth = rate_map(xy, 0.1, edges, rate=rate, sigma_bins=1.0)
    assert np.isnan(smooth.rate[3, 3])  # smoothing never fills unvisited bins
    assert 2.0 < smooth.rate[0, 0] < 8.0
    with pytest.raises(ValueError):
        rate_map(xy, 0.1, edges)


def test_place_fields_counts_separate_regions():
    edges = square_edges(1.0, 0.02)
    two = ideal_rate_map(lambda p: np.exp(-np.sum((p - (0.5, 0)) ** 2, -1) / 0.01)
                         + np.exp(-np.sum((p + (0.5, 0)) ** 2, -1) / 0.02), edges)
    f = place_fields(two, level=0.5)
    assert len(f) == 2
    assert f[0].area_m2 > f[1].area_m2  # the wider one first
    assert f[0].centroid_m[0] == pytest.approx(-0.5, abs=0.02)
