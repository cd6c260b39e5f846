"""Figures of a closed-loop run (``closed_loop`` kind), from the typed run result only."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon

from ..analysis.behaviour import first_scored_onset_s, onsets
from ..results.store import Run
from ..worlds.spec import ArenaSpec
from .common import save_all
from .world import color_rgb, draw_arena, run_arena, vibration_threshold

CAUSE_STYLE = {"vibration": dict(marker="^", color="darkorange", label="avoidance: vibration"),
               "color": dict(marker="o", color="red", label="avoidance: colour"),
               "place": dict(marker="s", color="tab:green", label="avoidance: place"),
               "other": dict(marker="x", color="0.3", label="avoidance: other")}


def _color_inputs(run: Run) -> list[dict]:
    """The colour inputs of the run's bindings (colour name, fraction threshold)."""
    return [b for b in run.config.get("bindings", {}).get("inputs", {}).values() if b.get("channel") == "color"]


ZONE_STYLE = {"red_zone": ("darkred", "red zone (bumper area)"), "blue_zone": ("navy", "blue zone")}


def _zone(ax, arena: ArenaSpec) -> None:
    for zone in arena.zones():
        poly = arena.zone_polygon(zone)
        color, label = ZONE_STYLE.get(zone, ("0.3", zone))
        if poly:
            ax.add_patch(Polygon(poly, closed=True, fill=False, ls="--", lw=1.0, ec=color, label=label))


def plot_trajectory(run: Run, phase: str, ax=None, title: str | None = None):
    """One phase's path over the arena, avoidance onsets marked by cause."""
    ax = ax or plt.subplots(figsize=(5, 5))[1]
    arena = run_arena(run)
    d = run.phase(phase)
    start = None
    if run.phase_config(phase).get("start") == "random" and len(d.t):
        start = (float(d.stream("x")[0]), float(d.stream("y")[0]), float(d.stream("yaw")[0]))
    draw_arena(ax, arena, bumpers=bool(run.phase_config(phase).get("bumpers", True)), start=start)
    _zone(ax, arena)
    t0 = float(run.phase_config(phase).get("cue_off_after_s") or 0.0)
    x, y, t = d.stream("x"), d.stream("y"), d.t
    if t0 > 0:  # the cues seen: faint; from the moment they go off (what the measures count): black
        k = int(np.searchsorted(t, t0 - 1e-9))
        ax.plot(x[:k + 1], y[:k + 1], color="0.65", lw=0.7, label=f"path, cues seen (first {t0:g} s)")
        ax.plot(x[k:], y[k:], color="k", lw=0.7, label="path, cues off (true)")
    else:
        ax.plot(x, y, color="k", lw=0.7, label="path (true)")
    first = first_scored_onset_s(t0, float(t[1] - t[0])) if len(t) > 1 else 0.0  # the onsets the summary counts
    for cause, style in CAUSE_STYLE.items():
        ev = [e for e in run.events if e["phase"] == phase and e["cause"] == cause and e["t"] >= first - 1e-9]
        if ev:
            edge = {} if style["marker"] == "x" else {"edgecolors": "k", "linewidths": 0.5}  # "x" is unfilled
            ax.scatter([e["x"] for e in ev], [e["y"] for e in ev], s=40, zorder=5, marker=style["marker"],
                       color=style["color"], label=f"{style['label']} ({len(ev)})", **edge)
    s = run.summary.get("phases", {}).get(phase, {})
    blue = f", {s['blue_zone_entries']} blue-zone" if "blue_zone_entries" in s else ""
    ax.set_title(title or f"{phase}: {s.get('red_zone_entries', '?')} red-zone entries{blue}, "
                 f"{s.get('bumper_contacts', '?')} bumper contacts", fontsize=9)
    ax.legend(loc="lower left", fontsize=6.5, framealpha=0.85)
    return ax


def plot_trajectories(run: Run, fig=None):
    phases = run.phases
    fig = fig or plt.figure(figsize=(5 * len(phases), 5.2))
    axs = np.atleast_1d(fig.subplots(1, len(phases)))
    for ax, ph in zip(axs, phases):
        plot_trajectory(run, ph, ax)
    fig.suptitle("Trajectory per phase (from the arena's start pose, or a random one where the phase says so)")
    fig.tight_layout()
    return fig


def _window(run: Run, phase: str, length_s: float = 30.0) -> tuple[float, float]:
    d = run.phase(phase)
    t = d.t
    bumps = np.flatnonzero(d.stream("bumper_contact") > 0)
    dur = float(t[-1]) if len(t) else 0.0
    start = max(0.0, float(t[bumps[0]]) - 8.0) if bumps.size else 0.0
    return start, min(dur, start + length_s)


def plot_raster(run: Run, phase: str | None = None, fig=None, window: tuple[float, float] | None = None):
    """Spike raster of every neuron by name, with the vibration and colour-fraction traces
    under it on the same time axis, and the thresholds the run's bindings used."""
    phase = phase or run.phases[0]
    d = run.phase(phase)
    names = d.names
    lo, hi = window or _window(run, phase)
    fig = fig or plt.figure(figsize=(12, 7))
    ax, av, ac = fig.subplots(3, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1, 1]})
    for row, (name, times) in enumerate(d.spike_trains().items()):
        times = times[(times >= lo) & (times <= hi)]
        ax.scatter(times, np.full(times.size, row), marker="|", s=40, lw=0.9, color=_neuron_color(name))
    ax.set_yticks(range(len(names)))
    ax.set_yticklabels(names)
    ax.set_ylim(-0.7, len(names) - 0.3)
    ax.invert_yaxis()
    for e in run.events:
        if e["phase"] == phase and lo <= e["t"] <= hi:
            ax.axvline(e["t"], color=CAUSE_STYLE[e["cause"]]["color"], lw=0.8, alpha=0.6)
    ax.set_title(f"{phase}: spikes of every neuron ({lo:.0f}-{hi:.0f} s); lines: avoidance onsets by cause",
                 fontsize=9)
    m = (d["imu_t"] >= lo) & (d["imu_t"] <= hi)
    av.plot(d["imu_t"][m], d["imu_vibration"][m], lw=0.6, color="tab:blue")
    thr = vibration_threshold(run)
    if thr is not None:
        av.axhline(thr, color="red", ls="--", lw=0.8)
    av.set_ylabel(f"vibration\n({run.unit('imu_vibration') if run.schema else 'm/s^2'})")
    tk = (d.t >= lo) & (d.t <= hi)
    for b in _color_inputs(run):
        c = b["color"]
        ac.plot(d.t[tk], d.stream(f"{c}_fraction")[tk], color=color_rgb(c), lw=0.9, label=f"{c} fraction")
        ac.axhline(b["fraction_min"], color=color_rgb(c), ls="--", lw=0.8, alpha=0.6)
    ac.set_ylabel("colour\nfraction")
    ac.set_ylim(0, 1)
    ac.set_xlabel("time in phase (s)")
    fig.tight_layout()
    return fig


def _neuron_color(name: str):
    for prefix, c in (("grid", "tab:blue"), ("place", "tab:green"), ("vibration", "darkorange"),
                      ("color", "red"), ("motion", "k"), ("turn", "k"), ("escape", "0.3")):
        if name.startswith(prefix):
            return c
    return "0.4"


def plot_weight(run: Run, ax=None):
    """Every plastic weight over time, bumper contacts and colour avoidances marked (on the
    first plastic weight), and place-caused avoidances (on the largest place weight)."""
    ax = ax or plt.subplots(figsize=(11, 3.8))[1]
    offsets = run.phase_offsets()
    labels = [f"{p['pre']}->{p['post']}" for p in run.config.get("circuit", {}).get("plastic", [])]
    styles = ["k", "tab:blue", "tab:green", "tab:purple"] if len(labels) <= 4 else [plt.get_cmap("tab10")(i) for i in range(10)]
    n_place = 0
    for ph in run.phases:
        d = run.phase(ph)
        offset = offsets[ph]
        t = d.t + offset
        w = d.stream("plastic_weights")
        for j, lab in enumerate(labels):
            ax.plot(t, w[:, j], color=styles[j % len(styles)], lw=1.2,
                    label=f"weight {lab}" if ph == run.phases[0] else None)
        low = float(np.nanmin(w)) if w.size else 0.0
        bumps = onsets(d.stream("bumper_contact") > 0)
        ax.plot(t[bumps], np.full(bumps.size, low), "|",
                color="goldenrod", ms=14, mew=1.5, label="bumper contact" if ph == run.phases[0] else None)
        place_cols = [j for j, lab in enumerate(labels) if lab.startswith("place")]
        for e in run.events:
            if e["phase"] != ph or not w.shape[1]:
                continue
            if e["cause"] == "color":
                ax.plot(e["t"] + offset, np.interp(e["t"], d.t, w[:, 0]), "o", color="red", ms=3)
            elif e["cause"] == "place" and place_cols:
                n_place += 1
                ax.plot(e["t"] + offset, np.interp(e["t"], d.t, w[:, place_cols].max(axis=1)), "s",
                        color="tab:green", mec="k", mew=0.4, ms=3.5)
        ax.axvline(offset, color="0.6", lw=0.8)
        ax.annotate(ph if d.complete else f"{ph} (cut short)", (offset, 0.97), xycoords=ax.get_xaxis_transform(),
                    xytext=(3, 0), textcoords="offset points", fontsize=8, va="top", color="0.3")
    ax.set_xlabel("time (s), phases one after another")
    ax.set_ylabel("plastic weight (jump of v)")
    ax.set_title("Plastic synaptic weights (Oja's rule): one step per exposure", fontsize=9)
    ax.plot([], [], "o", color="red", ms=3, label="avoidance: colour")
    if n_place:
        ax.plot([], [], "s", color="tab:green", mec="k", mew=0.4, ms=3.5, label="avoidance: place")
    if len(labels) > 4:  # many synapses: the legend beside the axes, off the traces
        ax.figure.set_size_inches(13.5, ax.figure.get_size_inches()[1])
        ax.figure.subplots_adjust(right=0.8)
        ax.legend(fontsize=7.5, loc="center left", bbox_to_anchor=(1.01, 0.5))
    else:
        ax.legend(fontsize=8, loc="center right")
    return ax


def plot_spatial_firing(run: Run, fig=None, neurons=("grid_0", "grid_3", "place_0"), fractions=(0.25, 0.5, 1.0)):
    """The path (odometry, what the grid cells see) coloured by each neuron's firing rate
    (spikes in a 250 ms window), at increasing amounts of data: all phases one after another."""
    xs, ys, counts = [], [], {n: [] for n in neurons}
    dt = 0.05
    for ph in run.phases:
        d = run.phase(ph)
        if len(d.t) < 2:
            continue
        dt = float(d.t[1] - d.t[0])
        xs.append(d.stream("odom_x"))
        ys.append(d.stream("odom_y"))
        for n in neurons:
            counts[n].append(d.column("counts", n) if n in d.names else np.zeros(len(d.t)))
    if not xs:  # nothing recorded yet (a run stopped in its first tick)
        xs, ys = [np.zeros(0)], [np.zeros(0)]
        counts = {n: [np.zeros(0)] for n in neurons}
    x, y = np.concatenate(xs), np.concatenate(ys)
    arena = run_arena(run)
    fig = fig or plt.figure(figsize=(3.8 * len(fractions), 3.7 * len(neurons)))
    axs = np.atleast_2d(fig.subplots(len(neurons), len(fractions)))
    box = np.ones(5) / 5  # 250 ms window: a 40 Hz cell fires only 2 spikes in one tick
    for i, n in enumerate(neurons):
        c = np.concatenate(counts[n])
        rate = np.convolve(c, box, mode="same")[:len(c)] / dt if len(c) else c
        vmax = max(1.0, float(np.percentile(rate[rate > 0], 95)) if np.any(rate > 0) else 1.0)
        for j, f in enumerate(fractions):
            ax = axs[i, j]
            k = int(f * len(x))
            draw_arena(ax, arena, bumpers=False)
            ax.plot(x[:k], y[:k], color="0.8", lw=0.4, zorder=1)
            on = np.flatnonzero(rate[:k] > 0)
            sc = ax.scatter(x[on], y[on], c=rate[on], s=3, cmap="jet", vmin=0, vmax=vmax, zorder=3)
            ax.set_title(f"{n}: {k * dt / 60:.1f} min of data", fontsize=8)
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_xlabel("")
            ax.set_ylabel("")
            leg = ax.get_legend()
            if leg is not None:
                leg.remove()
        fig.colorbar(sc, ax=axs[i, -1], fraction=0.046, label=f"{n} rate (Hz)")
    fig.suptitle("Path (odometry) coloured by grid- and place-cell firing, at increasing amounts of data")
    return fig


def plot_after_learning(run: Run, fig=None):
    """The trained robot's test trajectory beside the control's (untrained weight)."""
    fig = fig or plt.figure(figsize=(10.5, 5.3))
    axs = fig.subplots(1, 2)
    s = run.summary.get("phases", {})
    for ax, ph, who in zip(axs, ("test", "control"), ("after learning", "control: untrained weight")):
        if ph not in run.phases:
            ax.axis("off")
            continue
        p = s.get(ph, {})
        plot_trajectory(run, ph, ax, title=f"{ph} ({who}): {p.get('red_zone_entries', '?')} red-zone entries,\n"
                        f"{p.get('avoidances', {}).get('color', '?')} colour-triggered avoidances, "
                        f"closest to red {p.get('closest_to_red_wall_m', float('nan')):.2f} m")
    fig.suptitle("No bumpers, no vibration input: the trained robot turns away at the sight of red")
    fig.tight_layout()
    return fig


def plot_test_phases(run: Run, fig=None):
    """Every phase without plasticity side by side: paths, avoidance onsets by cause."""
    phases = [ph for ph in run.phases if not run.phase_config(ph).get("plasticity", True)]
    fig = fig or plt.figure(figsize=(4.6 * len(phases), 5.0))
    axs = np.atleast_1d(fig.subplots(1, len(phases)))
    for ax, ph in zip(axs, phases):
        cfg = run.phase_config(ph)
        what = (f"cues off at {cfg['cue_off_after_s']:g} s" if cfg.get("cue_off_after_s") is not None else "cues seen")
        if cfg.get("lesion"):
            what += ", lesioned " + ", ".join(cfg["lesion"])
        what += ", weights " + str(cfg.get("weight", "initial"))
        s = run.summary.get("phases", {}).get(ph, {})
        blue = f", {s['blue_zone_entries']} blue" if "blue_zone_entries" in s else ""
        plot_trajectory(run, ph, ax, title=f"{ph} ({what})\n{s.get('red_zone_entries', '?')} red-zone entries{blue}")
    fig.suptitle("Test phases (plasticity frozen, no bumpers, no vibration input), avoidance onsets by cause")
    fig.tight_layout()
    return fig


def plot_memory_map(run: Run, ax=None):
    """What the robot remembers of places: each place neuron's field (whole-run rate map on
    the true pose, level 0.2 of its peak) filled in the colour of its learned weight onto
    the motion neuron (the end of the first phase that learns), the zones outlined.  A
    weight >= 1 (the motion neuron's threshold) means that one place spike alone starts an
    avoidance."""
    from matplotlib import colors as mcolors
    from .spatial_loop import neuron_maps

    learn = [ph for ph in run.phases if run.phase_config(ph).get("plasticity", False)]
    plastic = run.config.get("circuit", {}).get("plastic", [])
    rows = {p["pre"]: (j, p) for j, p in enumerate(plastic) if p["pre"].startswith("place")}
    ax = ax or plt.subplots(figsize=(6.4, 5.6))[1]
    arena = run_arena(run)
    draw_arena(ax, arena, bumpers=True)
    _zone(ax, arena)
    if not rows or not learn:
        ax.set_title("no plastic place -> motion synapse in this circuit", fontsize=9)
        return ax
    ends = run.summary.get("phases", {}).get(learn[0], {}).get("weights_end", {})
    labels = [f"{p['pre']}->{p['post']}" for p in plastic]
    w_end = (np.array([ends[k] for k in labels]) if all(k in ends for k in labels)
             else run.phase(learn[0]).stream("plastic_weights")[-1])
    w_top = max(p["w_max"] for _, p in rows.values())
    norm = mcolors.Normalize(0.0, w_top)
    cmap = plt.get_cmap("viridis")
    maps = neuron_maps(run, list(rows))
    for name, (j, p) in rows.items():
        rm = maps.get(name)
        if rm is None or not np.isfinite(rm.rate).any() or np.nanmax(rm.rate) <= 0:
            continue
        peak = np.nanmax(rm.rate)
        cx, cy = rm.centres
        r = np.nan_to_num(rm.rate).T
        ax.contourf(cx, cy, r, levels=[0.2 * peak, np.inf], colors=[cmap(norm(w_end[j]))], alpha=0.75)
        ax.contour(cx, cy, r, levels=[0.2 * peak], colors="k", linewidths=0.6)
        iy, ix = np.unravel_index(np.argmax(r), r.shape)
        ax.annotate(f"{name}\nw={w_end[j]:.2f}", (cx[ix], cy[iy]), ha="center", va="center", fontsize=7,
                    color="w" if norm(w_end[j]) < 0.6 else "k")
    centre = _memory_centre(run, w_end, arena.radius_m)
    if centre is not None:
        ax.plot(*centre, marker="X", ms=11, color="tab:red", mec="w", ls="none",
                label="memory centre: a place avoidance turns away from it")
    sm = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
    ax.figure.colorbar(sm, ax=ax, fraction=0.046, label="learned weight place -> motion (threshold 1)")
    ax.set_title(f"Spatial memory after {learn[0]}: each place field in the colour of its weight onto motion",
                 fontsize=9)
    ax.legend(loc="lower left", fontsize=6.5, framealpha=0.85)
    return ax


def _memory_centre(run: Run, w_end, radius_m: float) -> tuple[float, float] | None:
    """Where the place memory's centre lay after learning, for a run whose place-caused
    avoidances turn away from it (``behaviour.place_turn = "away_from_memory"``), else
    ``None``: :func:`snn_rat.control.avoidance.memory_centre` of the learned weights."""
    if run.config.get("experiment", {}).get("behaviour", {}).get("place_turn") != "away_from_memory":
        return None
    from ..control.avoidance import AvoidanceController, memory_centre
    from ..control.behaviour import BehaviourSpec
    from ..core.config import build
    from ..interface.bindings import Bindings
    from ..interface.encoder import Encoder, place_field_centres
    from ..model.circuit import CircuitSpec

    src = str(run.path / "config.json")
    circuit = build(CircuitSpec, run.config["circuit"], src, "circuit")
    bindings = build(Bindings, run.config["bindings"], src, "bindings")
    ctl = AvoidanceController.for_circuit(circuit, bindings.actuator("avoidance"), {}, spec=BehaviourSpec(),
                                          cruise_m_s=0.0, wheel_separation_m=0.0)
    return memory_centre(place_field_centres(circuit, bindings, Encoder.from_bindings(circuit, bindings), radius_m),
                         ctl.weights_in(np.asarray(w_end, dtype=float)))


def save_loop_figures(run: Run) -> list[Path]:
    from .cost import has_cost, plot_cost
    from .spatial_loop import plot_localisation, plot_place_fields

    figs = {"trajectories": plot_trajectories, "raster": lambda r: plot_raster(r),
            "weight": lambda r: plot_weight(r).figure, "spatial_firing": plot_spatial_firing}
    if run.phases and "tick_pose_x" in run.phase(run.phases[0]):
        figs["localisation"] = plot_localisation
        figs["place_fields"] = plot_place_fields
    if "test" in run.phases and "control" in run.phases:
        figs["after_learning"] = plot_after_learning
    if any(p.get("pre", "").startswith("place") for p in run.config.get("circuit", {}).get("plastic", [])):
        figs["memory_map"] = lambda r: plot_memory_map(r).figure
        figs["test_phases"] = plot_test_phases
    if has_cost(run):
        figs["cost"] = plot_cost
    return save_all(run, figs)
