"""Figures of a ``grid_cell_fields`` run (the paper's grid-cell figure), from saved data."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Circle

from ..analysis import autocorrelogram
from ..results.store import Run
from .common import save_all

CMAP = "jet"  # the colour map grid-cell papers use for rate maps


def _extent(d, prefix=""):
    ex, ey = d[f"{prefix}edges_x"], d[f"{prefix}edges_y"]
    return (ex[0], ex[-1], ey[0], ey[-1])


def _ring(ax, radius):
    ax.add_patch(Circle((0, 0), radius, fill=False, color="k", lw=1.0))
    ax.set_xlim(-radius * 1.03, radius * 1.03)
    ax.set_ylim(-radius * 1.03, radius * 1.03)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def show_map(ax, rate, d, prefix="", vmax=None, radius=None):
    """A rate map (``rate[i, j]``: x index i, y index j) over the arena, unvisited bins white."""
    im = ax.imshow(np.ma.masked_invalid(rate).T, origin="lower", extent=_extent(d, prefix),
                   cmap=CMAP, vmin=0, vmax=vmax, interpolation="nearest")
    _ring(ax, float(d["arena_radius_m"]) if radius is None else radius)
    return im


def plot_walk(run: Run, fig=None):
    """The random walk with spikes, the rate map estimated from it, the ideal map and its
    autocorrelogram."""
    d, s = run["grid_fields"], run.summary
    fig = fig or plt.figure(figsize=(14, 3.8))
    axs = fig.subplots(1, 4)
    r = float(d["arena_radius_m"])
    xy, spk = d["walk_xy"], d["walk_spikes"]
    axs[0].plot(xy[:, 0], xy[:, 1], color="0.6", lw=0.3)
    axs[0].scatter(xy[spk, 0], xy[spk, 1], s=3, color="red", zorder=3)
    _ring(axs[0], r)
    w = s["walk"]
    axs[0].set_title(f"random walk, {w['duration_s'] / 60:.0f} min, {w['spikes']} spikes\n"
                     f"mean speed {100 * w['mean_speed_m_s']:.0f} cm/s, coverage {100 * w['coverage']:.0f}%",
                     fontsize=9)
    im = show_map(axs[1], d["walk_map"], d, "walk_")
    fig.colorbar(im, ax=axs[1], fraction=0.046, label="Hz")
    axs[1].set_title(f"rate map from the walk\ngridness {w['map_gridness']:.2f}", fontsize=9)
    im = show_map(axs[2], d["reference_map"], d)
    c = d["reference_centres"]
    axs[2].plot(c[:, 0], c[:, 1], "w+", ms=6)
    fig.colorbar(im, ax=axs[2], fraction=0.046, label="Hz")
    ref = s["reference"]
    axs[2].set_title(f"G = [{ref['s']:g}, {ref['theta_deg']:g} deg, {ref['phase'][0]:g}, {ref['phase'][1]:g}]"
                     f"\nkappa {ref['kappa']:g}, zeta {ref['zeta']:g} (+ firing centres)", fontsize=9)
    ac = autocorrelogram(d["reference_map"])
    b = float(d["edges_x"][1] - d["edges_x"][0])
    h = (ac.shape[0] - 1) / 2 * b
    axs[3].imshow(np.ma.masked_invalid(ac).T, origin="lower", extent=(-h, h, -h, h), cmap=CMAP,
                  vmin=-1, vmax=1)
    axs[3].set_aspect("equal")
    axs[3].set_title(f"autocorrelogram: gridness {ref['gridness']:.2f}\nspacing {ref['spacing_m']:.3f} m, "
                     f"orientation {ref['orientation_deg']:.1f} deg", fontsize=9)
    axs[3].set_xlabel("lag x (m)")
    fig.suptitle("Grid cell in the 1.3 m radius arena (paper eq. 1-3)")
    fig.tight_layout()
    return fig


ROW_LABEL = {"s": "scale s", "theta_deg": "orientation (deg)", "kappa": "kappa", "zeta": "zeta"}


def plot_panels(run: Run, fig=None):
    """The panel grid: one row per parameter swept (scale, orientation, kappa, zeta)."""
    d, s = run["grid_fields"], run.summary
    rows = [k for k in ("s", "theta_deg", "kappa", "zeta") if f"panel_{k}" in d]
    ncol = max(len(d[f"panel_{k}_values"]) for k in rows)
    fig = fig or plt.figure(figsize=(2.6 * ncol, 2.75 * len(rows)))
    axs = np.atleast_2d(fig.subplots(len(rows), ncol))
    vmax = max(float(np.nanmax(d[f"panel_{k}"])) for k in rows)
    for i, k in enumerate(rows):
        values = d[f"panel_{k}_values"]
        for j in range(ncol):
            ax = axs[i, j]
            if j >= len(values):
                ax.axis("off")
                continue
            show_map(ax, d[f"panel_{k}"][j], d, vmax=vmax)
            p = s["panels"][k][j]
            ax.set_title(f"{ROW_LABEL[k]} = {values[j]:g}\ngridness {p['gridness']:.2f}, "
                         f"field {100 * p['field_fraction']:.0f}%", fontsize=8)
        axs[i, 0].set_ylabel(ROW_LABEL[k])
    z = s["panels"]["kappa"][0]["zeta"] if "kappa" in rows else None
    fig.suptitle("Grid-cell firing under varying scale, orientation, kappa"
                 + (f" (at zeta = {z:g})" if z is not None else "") + " and zeta")
    fig.tight_layout()
    return fig


def plot_profiles(run: Run, fig=None):
    """The rate along the two grid-frame directions through a firing centre."""
    d, s = run["grid_fields"], run.summary
    fig = fig or plt.figure(figsize=(11, 3.6))
    ax_map, ax = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 2.2]})
    show_map(ax_map, d["reference_map"], d)
    th = math.radians(s["reference"]["theta_deg"])
    o, dist = d["profile_origin_m"], d["profile_distance_m"]
    r = float(d["arena_radius_m"])
    lines = ((th, "white", "-", "along e1 (theta)"), (th + math.pi / 3, "magenta", "--", "along e2 (theta + 60)"),
             (th - math.pi / 6, "tab:green", "-", "along a lattice vector (theta - 30)"))
    for k, (ang, col, ls, name) in enumerate(lines):
        e = np.array([math.cos(ang), math.sin(ang)])
        pts = o + dist[:, None] * e
        inside = np.hypot(*pts.T) <= r
        ax_map.plot(pts[inside, 0], pts[inside, 1], color=col, lw=1.2, ls=ls)
        ax.plot(dist, d[f"profile_e{k + 1}"], color="k" if k == 0 else col, ls=ls,
                label=f"{name}: {math.degrees(ang):.0f} deg")
        if k == 0:
            lo, hi = dist[inside].min(), dist[inside].max()
            ax.axvspan(lo, hi, color="0.92", zorder=0, label="inside the arena (e1 line)")
    period = 2 / s["reference"]["s"]
    ax.set_xlabel("distance from a firing centre (m)")
    ax.set_ylabel("rate (Hz)")
    ax.set_title(f"centres every 2/s = {period:.2f} m along e1 and e2, every L = {s['reference']['expected_spacing_m']:.2f} m "
                 "along a lattice vector", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_multi(run: Run, fig=None):
    """Cells of different spacing, orientation and phase."""
    d, s = run["grid_fields"], run.summary
    maps, cells = d["multi_maps"], d["multi_cells"]
    fig = fig or plt.figure(figsize=(2.9 * len(maps), 3.2))
    axs = np.atleast_1d(fig.subplots(1, len(maps)))
    for ax, m, c, p in zip(axs, maps, cells, s["multi"]):
        show_map(ax, m, d)
        ax.set_title(f"G = [{c[0]:g}, {c[1]:g} deg, {c[2]:g}, {c[3]:g}]\nspacing {p['spacing_m']:.2f} m, "
                     f"orient. {p['orientation_deg']:.0f} deg", fontsize=8)
    fig.suptitle("Spacing, orientation and phase scale, rotate and shift the firing fields")
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    return fig


def plot_place(run: Run, fig=None):
    """A place cell (eq. 7) from grid cells sharing a firing centre."""
    d, s = run["grid_fields"], run.summary
    grids = d["place_grid_maps"]
    fig = fig or plt.figure(figsize=(13, 5.6))
    gs = fig.add_gridspec(2, max(len(grids), 3) + 0)
    n = len(grids)
    for k in range(n):
        ax = fig.add_subplot(gs[0, k])
        show_map(ax, grids[k], d)
        ax.set_title(f"grid cell {k}", fontsize=8)
    third = max(n, 3) // 3
    ax = fig.add_subplot(gs[1, 0:third])
    im = show_map(ax, d["place_drive"], d)
    ax.contour(*np.meshgrid((d["edges_x"][:-1] + d["edges_x"][1:]) / 2,
                            (d["edges_y"][:-1] + d["edges_y"][1:]) / 2, indexing="ij"),
               d["place_drive"], levels=[s["place"]["threshold"]], colors="w", linewidths=0.8)
    fig.colorbar(im, ax=ax, fraction=0.046)
    ax.set_title(f"summed grid input / max (threshold {s['place']['threshold']:g})", fontsize=8)
    ax = fig.add_subplot(gs[1, third:2 * third])
    show_map(ax, d["place_map"], d)
    p = s["place"]
    ax.set_title(f"place cell: {p['n_fields']} field(s), gridness {p['gridness']:.2f}\n"
                 f"{p['skaggs_bits_per_spike']:.1f} bits/spike", fontsize=8)
    ax = fig.add_subplot(gs[1, 2 * third:])
    xy, spk = d["walk_xy"], d["place_walk_spikes"]
    ax.plot(xy[:, 0], xy[:, 1], color="0.6", lw=0.3)
    ax.scatter(xy[spk, 0], xy[spk, 1], s=3, color="red", zorder=3)
    _ring(ax, float(d["arena_radius_m"]))
    ax.set_title(f"place-cell spikes on the walk ({len(spk)})", fontsize=8)
    fig.suptitle("Place cell = step function of summed grid-cell input (paper eq. 7)")
    fig.tight_layout()
    return fig


def plot_models(run: Run, fig=None):
    """The bounded distance model (eq. 3) beside the three-grating interference model."""
    d, s = run["grid_fields"], run.summary
    fig = fig or plt.figure(figsize=(8, 3.8))
    axs = fig.subplots(1, 2)
    for ax, key, name, summ in ((axs[0], "reference_map", "distance model (eq. 3, bounded)", s["reference"]),
                                (axs[1], "reference_interference_map", "three-grating interference",
                                 s["reference_interference"])):
        im = show_map(ax, d[key], d)
        ax.set_title(f"{name}\ngridness {summ['gridness']:.2f}, spacing {summ['spacing_m']:.3f} m", fontsize=9)
    fig.colorbar(im, ax=axs, fraction=0.03, label="Hz")
    return fig


FIGURES = {"grid_walk": plot_walk, "grid_panels": plot_panels, "grid_profiles": plot_profiles,
           "grid_multi": plot_multi, "place_cell": plot_place, "grid_models": plot_models}


def save_grid_figures(run: Run) -> list[Path]:
    return save_all(run, FIGURES)
