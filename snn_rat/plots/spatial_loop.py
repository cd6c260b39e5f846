"""Spatial figures of a closed-loop run: where the robot thought it was, and the closed-loop
rate maps of its grid and place neurons (true pose)."""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np

from ..analysis import place_fields, rate_map, spike_ticks, square_edges
from ..analysis.localisation import pose_errors
from ..analysis.behaviour import onsets
from ..results.store import Run
from .world import draw_arena, run_arena

BIN_M = 0.05


def plot_localisation(run: Run, phase: str | None = None, fig=None):
    """True, odometry and estimated paths of a phase (the first with bumpers by default),
    and the position and heading error of both over the run, bumper contacts marked."""
    phases = run.phases
    if phase is None:
        phase = next((p for p in phases if run.phase_config(p).get("bumpers", True)), phases[0] if phases else None)
    fig = fig or plt.figure(figsize=(13, 6.2))
    gs = fig.add_gridspec(2, 2, width_ratios=[1, 1.6])
    ax = fig.add_subplot(gs[:, 0])
    arena = run_arena(run)
    draw_arena(ax, arena, bumpers=bool(run.phase_config(phase).get("bumpers", True)) if phase else False)
    if phase is not None:
        d = run.phase(phase)
        ax.plot(d.stream("x"), d.stream("y"), color="k", lw=0.8, label="true")
        ax.plot(d.stream("odom_x"), d.stream("odom_y"), color="tab:orange", lw=0.8, label="odometry")
        ax.plot(d.stream("pose_x"), d.stream("pose_y"), color="tab:blue", lw=0.8, ls="--", label="estimate")
        ax.set_title(f"{phase}: paths (true, odometry, landmark estimate)", fontsize=9)
        ax.legend(fontsize=8, loc="lower left")
    ep, eh = fig.add_subplot(gs[0, 1]), fig.add_subplot(gs[1, 1])
    offsets = run.phase_offsets()
    for p in phases:
        d = run.phase(p)
        t = d.t + offsets[p]
        for src, color, label in (("odom", "tab:orange", "odometry"), ("pose", "tab:blue", "estimate")):
            pos, head = pose_errors(d.stream("x"), d.stream("y"), d.stream("yaw"), d.stream(f"{src}_x"),
                                    d.stream(f"{src}_y"), d.stream(f"{src}_yaw"))
            first = p == phases[0]
            ep.plot(t, pos * 100, color=color, lw=0.8, label=label if first else None)
            eh.plot(t, np.degrees(head), color=color, lw=0.8, label=label if first else None)
        b = onsets(d.stream("bumper_contact") > 0)
        ep.plot(t[b], np.zeros(b.size), "|", color="goldenrod", ms=10, label="bumper contact" if p == phases[0] else None)
        for a in (ep, eh):
            a.axvline(offsets[p], color="0.6", lw=0.8)
        ep.annotate(p, (offsets[p], 1.0), xycoords=ep.get_xaxis_transform(), xytext=(3, -3),
                    textcoords="offset points", fontsize=8, va="top", color="0.3")
    ep.set_yscale("symlog", linthresh=5)
    ep.set_ylabel("position error (cm)")
    ep.legend(fontsize=8, loc="upper right")
    eh.set_ylabel("heading error (deg)")
    eh.set_xlabel("time (s), phases one after another")
    eh.set_yscale("symlog", linthresh=5)
    fig.suptitle("Localisation: path integration corrected by the wall (LiDAR) and the arc's ends (camera)")
    fig.tight_layout()
    return fig


def neuron_maps(run: Run, names: list[str], phases: list[str] | None = None, bin_m: float = BIN_M,
                sigma_bins: float = 1.0):
    """Whole-run rate maps (true pose, smoothed by ``sigma_bins``) of ``names``: name -> RateMap."""
    arena = run_arena(run)
    edges = square_edges(arena.radius_m, bin_m)
    xys, spikes = [], {n: [] for n in names}
    for p in phases or run.phases:
        d = run.phase(p)
        if len(d.t) < 2:
            continue
        xy = np.stack([d.stream("x"), d.stream("y")], axis=1)
        trains = d.spike_trains()
        for n in names:
            spikes[n].append(xy[spike_ticks(trains[n], float(d.t[1] - d.t[0]), len(xy))])
        xys.append(xy)
    if not xys:
        return {}
    xy = np.concatenate(xys)
    return {n: rate_map(xy, float(run.phase(run.phases[0]).t[1] - run.phase(run.phases[0]).t[0]), edges,
                        spikes_xy=np.concatenate(spikes[n]), sigma_bins=sigma_bins) for n in names}


def plot_place_fields(run: Run, fig=None):
    """Closed-loop rate maps of every grid and place neuron over the whole run (true pose,
    5 cm bins smoothed by one), place-field outlines (level 0.2 of the peak, >= 4 bins) and
    bits/spike."""
    d0 = run.phase(run.phases[0]) if run.phases else None
    names = [n for n in (d0.names if d0 is not None else []) if n.rsplit("_", 1)[0] in ("grid", "place")]
    maps = neuron_maps(run, names)
    cols = 5
    rows = max(1, math.ceil(len(names) / cols))
    fig = fig or plt.figure(figsize=(3.0 * cols, 3.0 * rows))
    axs = np.atleast_1d(fig.subplots(rows, cols)).ravel()
    arena = run_arena(run)
    stats = run.summary.get("place_cells", {})
    for ax, n in zip(axs, names if maps else []):
        rm = maps[n]
        im = ax.imshow(rm.rate.T, origin="lower", extent=rm.extent, cmap="jet", interpolation="nearest",
                       vmin=0, vmax=np.nanpercentile(rm.rate, 99) if np.isfinite(rm.rate).any() else 1)
        theta = np.linspace(0, 2 * np.pi, 200)
        ax.plot(arena.radius_m * np.cos(theta), arena.radius_m * np.sin(theta), color="0.3", lw=0.8)
        fields = place_fields(rm, 0.2, 4)
        if np.isfinite(rm.rate).any():
            peak = np.nanmax(rm.rate)
            cx, cy = rm.centres
            ax.contour(cx, cy, np.nan_to_num(rm.rate).T, levels=[0.2 * peak], colors="w", linewidths=0.8)
        s = stats.get(n)
        info = f", {s['information_bits']:.1f} bits/spike" if s else ""
        ax.set_title(f"{n}: {len(fields)} field{'s' if len(fields) != 1 else ''}{info}", fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
        fig.colorbar(im, ax=ax, fraction=0.046, label="Hz")
    for ax in axs[len(names):]:
        ax.axis("off")
    fig.suptitle("Closed-loop rate maps on the true pose (whole run, 5 cm bins, 5 cm smoothing); white: fields at 0.2 of the peak")
    fig.tight_layout()
    return fig
