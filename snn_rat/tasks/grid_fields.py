"""The paper's grid-cell figure as an experiment (``kind = "grid_cell_fields"``).

Pure numpy: a rat-like random walk in the 1.3 m radius arena with the paper's grid cell
``G = [1.0, pi/4, 0.5, 0]``, ideal rate maps for a sweep of scale, orientation, ``kappa``
and ``zeta``, the rate along the two grid-frame directions, several cells of different
spacing, orientation and phase, the interference model beside the distance model, and a
place cell built from grid cells.  :func:`compute` returns arrays and a summary that
:mod:`snn_rat.results.store` saves; the figures are drawn from the saved run by
:mod:`snn_rat.plots.spatial`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..analysis import (field_fraction, grid_stats, ideal_rate_map, peak_to_mean, place_fields,
                        rate_map, skaggs_information, square_edges)
from ..core import seeding
from ..spatial import (GridCell, RandomWalkSpec, firing_centres, path_stats, place_cell_at,
                       random_walk)
from .base import Task

KIND = "grid_cell_fields"


@dataclass(frozen=True)
class GridSection:
    """The reference grid cell: ``G = [s, theta, phase_1, phase_2]`` with ``theta`` in degrees."""

    s: float = 1.0
    theta_deg: float = 45.0
    phase: tuple[float, float] = (0.5, 0.0)
    kappa: float = 5.0
    zeta: float = 0.3
    r_max_hz: float = 10.0

    def validate(self, check) -> None:
        check.positive(self, "s", "kappa", "r_max_hz")
        check.in_range(self, "zeta", 0.0, 1 / math.sqrt(3))

    def cell(self, **changes) -> GridCell:
        kw = dict(s=self.s, theta=math.radians(self.theta_deg), phase=tuple(self.phase),
                  kappa=self.kappa, zeta=self.zeta, r_max=self.r_max_hz)
        kw.update(changes)
        return GridCell(**kw)


@dataclass(frozen=True)
class WalkSection:
    duration_s: float = 600.0
    dt_s: float = 0.02
    motion: RandomWalkSpec = field(default_factory=RandomWalkSpec)

    def validate(self, check) -> None:
        check.positive(self, "duration_s", "dt_s")
        check.that(self.dt_s < self.duration_s, "dt_s", "must be shorter than duration_s")


@dataclass(frozen=True)
class MapsSection:
    """Bin sizes (m): ``ideal_bin_m`` for maps evaluated on a lattice of points,
    ``walk_bin_m`` for maps estimated from the walk; smoothing in bins."""

    ideal_bin_m: float = 0.02
    walk_bin_m: float = 0.08
    walk_smoothing_bins: float = 1.0

    def validate(self, check) -> None:
        check.positive(self, "ideal_bin_m", "walk_bin_m")
        check.non_negative(self, "walk_smoothing_bins")


@dataclass(frozen=True)
class PanelsSection:
    """Values swept, one row each, the others held at the reference cell's."""

    s: tuple[float, ...] = (0.8, 1.0, 1.5, 2.0)
    theta_deg: tuple[float, ...] = (0.0, 15.0, 30.0, 45.0)
    kappa: tuple[float, ...] = (1.0, 2.0, 5.0, 10.0, 20.0)
    zeta: tuple[float, ...] = (0.1, 0.2, 0.3, 0.4, 0.5)
    kappa_at_zeta: float = 0.2

    def validate(self, check) -> None:
        for name in ("s", "theta_deg", "kappa", "zeta"):
            check.that(len(getattr(self, name)) >= 1, name, "must list at least one value")
        check.that(all(v > 0 for v in self.s), "s", "values must be > 0")
        check.that(all(v > 0 for v in self.kappa), "kappa", "values must be > 0")
        check.that(all(0 <= v <= 1 / math.sqrt(3) for v in self.zeta), "zeta",
                   "values must be in [0, 1/sqrt(3)]")


@dataclass(frozen=True)
class MultiSection:
    """Several cells ``[s, theta_deg, phase_1, phase_2]`` of different spacing, orientation, phase."""

    cells: tuple[tuple[float, float, float, float], ...] = (
        (1.0, 45.0, 0.5, 0.0), (1.6, 45.0, 0.5, 0.0), (1.0, 20.0, 0.5, 0.0), (1.0, 45.0, 0.0, 0.3))

    def validate(self, check) -> None:
        check.that(len(self.cells) >= 1, "cells", "must list at least one cell")
        for i, c in enumerate(self.cells):
            check.that(c[0] > 0, f"cells[{i}][0]", f"s must be > 0 (got {c[0]})")


@dataclass(frozen=True)
class PlaceSection:
    """A place cell at ``centre_m`` from grid cells sharing a firing centre there (eq. 7)."""

    centre_m: tuple[float, float] = (0.3, 0.2)
    s: tuple[float, ...] = (1.2, 1.53, 1.94, 2.47, 3.14, 4.0)
    theta_deg: tuple[float, ...] = (0.0, 10.0, 20.0, 30.0, 40.0, 50.0)
    threshold: float = 0.7

    def validate(self, check) -> None:
        check.that(len(self.s) == len(self.theta_deg) and len(self.s) > 0, "theta_deg",
                   f"must have one value per s ({len(self.s)})")
        check.that(all(v > 0 for v in self.s), "s", "values must be > 0")
        check.that(0 < self.threshold <= 1, "threshold", f"must be in (0, 1] (got {self.threshold})")


@dataclass(frozen=True)
class GridFieldsExperiment:
    kind: str
    name: str = "grid_cell_fields"
    description: str = ""
    seed: int = 0
    grid: GridSection = field(default_factory=GridSection)
    walk: WalkSection = field(default_factory=WalkSection)
    maps: MapsSection = field(default_factory=MapsSection)
    panels: PanelsSection = field(default_factory=PanelsSection)
    multi: MultiSection = field(default_factory=MultiSection)
    place: PlaceSection = field(default_factory=PlaceSection)

    def validate(self, check) -> None:
        check.that(self.kind == KIND, "kind", f"must be {KIND!r} for this experiment")
        check.that(self.seed >= 0, "seed", f"must be >= 0 (got {self.seed})")
        r = self.walk.motion.arena_radius_m
        c = self.place.centre_m
        check.that(math.hypot(*c) < r, "place.centre_m", f"must lie inside the arena (radius {r} m)")


def _panel(rm, cell: GridCell | None) -> dict:
    st = grid_stats(rm)
    out = {"gridness": st.gridness, "spacing_m": st.spacing_m,
           "orientation_deg": math.degrees(st.orientation_rad) if math.isfinite(st.orientation_rad) else math.nan,
           "field_fraction": field_fraction(rm, 0.5), "peak_to_mean": peak_to_mean(rm)}
    if cell is not None:
        out.update(expected_spacing_m=cell.spacing_m,
                   expected_orientation_deg=math.degrees(cell.orientation_rad),
                   s=cell.s, theta_deg=math.degrees(cell.theta), kappa=cell.kappa, zeta=cell.zeta,
                   phase=list(cell.phase))
    return out


def compute(exp: GridFieldsExperiment, seed: int) -> tuple[dict[str, np.ndarray], dict]:
    """Every array and every summary number of the figure, for ``seed``."""
    radius = exp.walk.motion.arena_radius_m
    ref = exp.grid.cell()
    edges = square_edges(radius, exp.maps.ideal_bin_m)
    arrays: dict[str, np.ndarray] = {"edges_x": edges[0], "edges_y": edges[1],
                                     "arena_radius_m": np.array(radius)}
    summary: dict = {"reference": {}, "panels": {}, "multi": [], "place": {}, "walk": {}}
    traj, rate = _walk(exp, seed, ref, radius, arrays, summary)
    _reference(ref, edges, radius, arrays, summary)
    _panels(exp, ref, edges, radius, arrays, summary)
    _place(exp, seed, ref, edges, radius, traj, rate, arrays, summary)
    return arrays, summary


def _walk(exp: GridFieldsExperiment, seed: int, ref, radius: float, arrays: dict, summary: dict):
    """The random walk and the reference cell's spikes along it (a Bernoulli draw per
    step) with their rate map; returns the walk and the cell's rate along it."""
    rng = seeding.rng(seed, "walk")
    traj = random_walk(exp.walk.motion, exp.walk.duration_s, exp.walk.dt_s, rng)
    rate = ref.rate(traj.xy)
    spikes = seeding.rng(seed, "spikes").random(rate.shape) < rate * exp.walk.dt_s  # Bernoulli per step
    wedges = square_edges(radius, exp.maps.walk_bin_m)
    wmap = rate_map(traj.xy, exp.walk.dt_s, wedges, spikes_xy=traj.xy[spikes],
                    sigma_bins=exp.maps.walk_smoothing_bins)
    cx, cy = wmap.centres
    X, Y = np.meshgrid(cx, cy, indexing="ij")
    inside = np.hypot(X, Y) < radius
    wmap.rate[~inside] = np.nan
    arrays.update(walk_t=traj.t, walk_xy=traj.xy, walk_rate=rate, walk_spikes=np.flatnonzero(spikes),
                  walk_map=wmap.rate, walk_edges_x=wedges[0], walk_edges_y=wedges[1])
    summary["walk"] = {**path_stats(traj), "duration_s": exp.walk.duration_s,
                       "coverage": float((wmap.occupancy[inside] > 0).mean()),
                       "max_radius_m": float(np.hypot(*traj.xy.T).max()),
                       "spikes": int(spikes.sum()), **{f"map_{k}": v for k, v in _panel(wmap, None).items()}}
    return traj, rate


def _reference(ref, edges, radius: float, arrays: dict, summary: dict) -> None:
    """The reference cell in both models, and its rate along the two grid-frame directions
    and the one between them, through its firing centre nearest the arena's."""
    ideal = ideal_rate_map(ref.rate, edges, radius)
    arrays["reference_map"] = ideal.rate
    interference = ideal_rate_map(ref.interference, edges, radius)
    arrays["reference_interference_map"] = interference.rate
    arrays["reference_centres"] = firing_centres(ref, radius)
    summary["reference"] = _panel(ideal, ref)
    summary["reference_interference"] = _panel(interference, ref)
    c0 = firing_centres(ref, 0.8 * ref.spacing_m)
    c0 = c0[np.argmin(np.hypot(*c0.T))] if len(c0) else np.zeros(2)
    # the model is defined beyond the arena: show enough of each line to see the period
    reach = max(radius, 2.5 * 2 / ref.s)
    dist = np.linspace(-reach, reach, 1601)
    for k, ang in enumerate((ref.theta, ref.theta + math.pi / 3, ref.theta - math.pi / 6)):
        pts = c0 + dist[:, None] * np.array([math.cos(ang), math.sin(ang)])
        arrays[f"profile_e{k + 1}"] = ref.rate(pts)
    arrays["profile_distance_m"] = dist
    arrays["profile_origin_m"] = c0


def _panels(exp: GridFieldsExperiment, ref, edges, radius: float, arrays: dict, summary: dict) -> None:
    """The panel grid (one row per parameter, the others at the reference's) and the
    several cells of ``[multi]``."""
    rows = {"s": [replace(ref, s=v) for v in exp.panels.s],
            "theta_deg": [replace(ref, theta=math.radians(v)) for v in exp.panels.theta_deg],
            "kappa": [replace(ref, kappa=v, zeta=exp.panels.kappa_at_zeta) for v in exp.panels.kappa],
            "zeta": [replace(ref, zeta=v) for v in exp.panels.zeta]}
    for row, cells in rows.items():
        maps = []
        summary["panels"][row] = []
        for cell in cells:
            rm = ideal_rate_map(cell.rate, edges, radius)
            maps.append(rm.rate)
            summary["panels"][row].append(_panel(rm, cell))
        arrays[f"panel_{row}"] = np.stack(maps)
        arrays[f"panel_{row}_values"] = np.array(getattr(exp.panels, row), dtype=float)
    maps = []
    for s, th, p1, p2 in exp.multi.cells:
        cell = exp.grid.cell(s=s, theta=math.radians(th), phase=(p1, p2))
        rm = ideal_rate_map(cell.rate, edges, radius)
        maps.append(rm.rate)
        summary["multi"].append(_panel(rm, cell))
    arrays["multi_maps"] = np.stack(maps)
    arrays["multi_cells"] = np.array(exp.multi.cells, dtype=float)


def _place(exp: GridFieldsExperiment, seed: int, ref, edges, radius: float, traj, rate,
           arrays: dict, summary: dict) -> None:
    """A place cell from grid cells sharing a firing centre: its map, drive, fields,
    information, and its spikes along the walk."""
    pc = place_cell_at(exp.place.centre_m, exp.place.s, np.radians(exp.place.theta_deg),
                       threshold=exp.place.threshold, kappa=ref.kappa, zeta=ref.zeta, r_max=ref.r_max)
    prm = ideal_rate_map(pc.rate, edges, radius)
    drive = ideal_rate_map(pc.drive, edges, radius)
    arrays["place_map"] = prm.rate
    arrays["place_drive"] = drive.rate
    arrays["place_grid_maps"] = np.stack([ideal_rate_map(g.rate, edges, radius).rate for g in pc.grid_cells])
    fields = place_fields(prm, level=0.5, min_bins=1)
    summary["place"] = {**_panel(prm, None), "n_fields": len(fields),
                        "fields": [{"area_m2": f.area_m2, "centroid_m": list(f.centroid_m)} for f in fields[:5]],
                        "centre_m": list(exp.place.centre_m), "threshold": exp.place.threshold,
                        "skaggs_bits_per_spike": skaggs_information(prm)}
    place_rate_walk = pc.rate(traj.xy)
    pspikes = seeding.rng(seed, "place_spikes").random(rate.shape) < place_rate_walk * exp.walk.dt_s
    arrays["place_walk_spikes"] = np.flatnonzero(pspikes)


def run(exp: GridFieldsExperiment, seed: int, run_dir, progress=None, overrides=(), stop=None, files=None) -> None:
    """Compute the figure's data and save it into ``run_dir`` (``grid_fields.npz``, ``summary.json``).
    Seconds of numpy: ``stop`` is not polled, a signal ends the run after it."""
    from ..results import store as record

    arrays, summary = compute(exp, seed)
    record.write_arrays(run_dir / "grid_fields.npz", arrays)
    record.write_json(run_dir / "summary.json", summary)


def figures(run):
    from ..plots.spatial import save_grid_figures

    return save_grid_figures(run)


TASK = Task(kind=KIND, config=GridFieldsExperiment, run=run, figures=figures)
