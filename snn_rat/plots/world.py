"""Figures, drawn from saved runs only (never by re-running a simulation).

Each ``plot_*`` function takes a loaded :class:`~snn_rat.record.Run` and an optional
matplotlib ``Axes`` (or ``Figure`` for multi-panel plots) and returns what it drew on.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # figures are written to files; no display is needed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from ..core.config import build  # noqa: E402
from ..results.store import Run  # noqa: E402
from ..worlds.spec import COLORS_RGBA, ArenaSpec  # noqa: E402


def run_arena(run: Run) -> ArenaSpec:
    """The arena the run used, from its resolved config."""
    return build(ArenaSpec, run.config["arena"], str(run.path / "config.json"), "arena")


def vibration_threshold(run: Run) -> float | None:
    """The vibration input's threshold (m/s^2) the run used, from its resolved bindings."""
    for b in run.config.get("bindings", {}).get("inputs", {}).values():
        if b.get("channel") == "vibration":
            return float(b["threshold_m_s2"])
    return None


def color_rgb(name: str):
    """RGB of a named arena colour for a figure."""
    r, g, b, _ = COLORS_RGBA[name]
    # white walls would vanish on a white page: draw them dark grey
    return (0.35, 0.35, 0.35) if name == "white" else (r, g, b)


def draw_arena(ax, arena: ArenaSpec, bumpers: bool = True, start: tuple[float, float, float] | None = None) -> None:
    """Walls in their colours, bumper bars, the start pose (the arena's, or ``start``:
    ``(x, y, yaw)`` in m, m, rad)."""
    n = arena.segments
    segs, cols = [], []
    for k, color in enumerate(arena.segment_colors()):
        a = np.linspace(k, k + 1, 4) * 2 * math.pi / n
        segs.append(np.c_[arena.radius_m * np.cos(a), arena.radius_m * np.sin(a)])
        cols.append(color_rgb(color))
    ax.add_collection(LineCollection(segs, colors=cols, linewidths=4, zorder=1))
    if bumpers and arena.bumpers_enabled:
        for i, bf in enumerate(arena.bumpers):
            c = bf.corners()
            for j in range(bf.count):
                quad = [c[4 * j], c[4 * j + 1], c[4 * j + 3], c[4 * j + 2]]
                ax.add_patch(Polygon(quad, closed=True, facecolor=COLORS_RGBA["yellow"][:3],
                                     edgecolor="k", lw=0.5, zorder=2,
                                     label="road bumpers" if i == 0 and j == 0 else None))
    s = arena.start
    x0, y0, yaw0 = (s.x_m, s.y_m, s.yaw_deg) if start is None else (start[0], start[1], math.degrees(start[2]))
    ax.plot(x0, y0, marker=(3, 0, yaw0 - 90), ms=11, color="k", ls="none", label="start", zorder=5)
    lim = arena.radius_m * 1.08
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def plot_world_top(run: Run, ax=None):
    """Top view of the arena with the true and the odometry path."""
    ax = ax or plt.subplots(figsize=(6, 6))[1]
    d = run["world"]
    draw_arena(ax, run_arena(run))
    ax.plot(d["tick_x"], d["tick_y"], color="tab:blue", lw=1.5, label="true path", zorder=3)
    ax.plot(d["tick_odom_x"], d["tick_odom_y"], color="tab:green", lw=1.2, ls="--",
            label="odometry", zorder=4)
    err = math.hypot(d["tick_x"][-1] - d["tick_odom_x"][-1], d["tick_y"][-1] - d["tick_odom_y"][-1])
    dist = float(np.sum(np.hypot(np.diff(d["tick_x"]), np.diff(d["tick_y"]))))
    ax.set_title(f"Open field, scripted drive: {dist:.1f} m driven, odometry off by {100 * err:.1f} cm")
    ax.legend(loc="lower left", fontsize=8)
    return ax


def plot_lidar_views(run: Run, fig=None, moments: int = 4):
    """LiDAR scans (red points) and the odometry path (green) at a few moments, as in Rviz."""
    d = run["world"]
    fig = fig or plt.figure(figsize=(3.4 * moments, 3.6))
    arena = run_arena(run)
    t_scan = d["lidar_t"]
    idx = np.linspace(0, len(t_scan) - 1, moments).round().astype(int)
    ang = d["lidar_angles"]
    for k, i in enumerate(idx):
        ax = fig.add_subplot(1, moments, k + 1)
        t = t_scan[i]
        j = int(np.searchsorted(d["tick_t"], t - 1e-9))
        x, y, yaw = d["tick_odom_x"][j], d["tick_odom_y"][j], d["tick_odom_yaw"][j]
        r = d["lidar_ranges"][i]
        ok = np.isfinite(r)
        px, py = x + r[ok] * np.cos(yaw + ang[ok]), y + r[ok] * np.sin(yaw + ang[ok])
        circle = np.linspace(0, 2 * math.pi, 200)
        ax.plot(arena.radius_m * np.cos(circle), arena.radius_m * np.sin(circle), color="0.85", lw=1)
        ax.plot(d["tick_odom_x"][: j + 1], d["tick_odom_y"][: j + 1], color="tab:green", lw=1.5)
        ax.scatter(px, py, s=3, color="red", zorder=3)
        ax.plot(x, y, marker=(3, 0, math.degrees(yaw) - 90), ms=8, color="k")
        lim = arena.radius_m * 1.1
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"t = {t:.1f} s ({ok.sum()} returns)", fontsize=9)
    fig.suptitle("LiDAR (270 deg, red) and odometry path (green)")
    fig.tight_layout()
    return fig


def _spans(t: np.ndarray, flag: np.ndarray, dt: float):
    """(start, end) times of runs of True in a per-tick flag (each tick covers (t - dt, t])."""
    flag = flag.astype(bool)
    edges = np.flatnonzero(np.diff(np.r_[0, flag.astype(int), 0]))
    return [(t[a] - dt, t[b - 1]) for a, b in zip(edges[::2], edges[1::2])]


def plot_vibration(run: Run, ax=None):
    """The vibration trace with the paper's threshold and the contacts marked."""
    ax = ax or plt.subplots(figsize=(10, 3.4))[1]
    d = run["world"]
    t = d["tick_t"]
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.05
    for k, (a, b) in enumerate(_spans(t, d["tick_bumper_contact"], dt)):
        ax.axvspan(a, b, color="gold", alpha=0.35, lw=0, label="bumper contact" if k == 0 else None)
    for k, (a, b) in enumerate(_spans(t, d["tick_wall_contact"], dt)):
        ax.axvspan(a, b, color="tab:purple", alpha=0.25, lw=0, label="wall contact" if k == 0 else None)
    ax.plot(d["imu_t"], d["imu_vibration"], color="tab:blue", lw=0.8,
            label=r"$a=\sqrt{x^2+y^2+(z-g)^2}$")
    thr = vibration_threshold(run)
    if thr is not None:
        ax.axhline(thr, color="red", ls="--", lw=1, label=f"threshold {thr:g}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("vibration (m/s$^2$)")
    ax.set_yscale("symlog", linthresh=1.0)
    peak = float(np.max(d["imu_vibration"])) if len(d["imu_vibration"]) else 0.0
    ax.set_ylim(0.0, max(2 * thr if thr else 1.0, 1.6 * peak))
    ax.set_title("Acceleration collected by the robot: bumper crossings exceed the threshold")
    ax.legend(loc="upper right", fontsize=8, ncol=2)
    return ax


def plot_camera_frames(run: Run, fig=None, count: int = 6, color: str = "red"):
    """Camera frames (top row) and the detected colour mask over them (bottom row)."""
    d = run["world"]
    frames, masks, times = d["camera_frames"], d[f"camera_mask_{color}"], d["camera_t"]
    pick = np.unique(np.linspace(0, len(frames) - 1, count).round().astype(int))
    fig = fig or plt.figure(figsize=(2.1 * len(pick), 3.6))
    for k, i in enumerate(pick):
        ax = fig.add_subplot(2, len(pick), k + 1)
        ax.imshow(frames[i], interpolation="nearest")
        ax.set_title(f"t = {times[i]:.0f} s", fontsize=9)
        ax.axis("off")
        ax = fig.add_subplot(2, len(pick), len(pick) + k + 1)
        shown = (frames[i] * 0.35).astype(np.uint8)
        shown[masks[i]] = (255, 40, 40)
        ax.imshow(shown, interpolation="nearest")
        ax.set_title(f"{color} {100 * masks[i].mean():.0f}%", fontsize=9)
        ax.axis("off")
    fig.suptitle(f"Camera frames and the {color} mask found with OpenCV (HSV)")
    fig.tight_layout()
    return fig


WORLD_FIGURES = {
    "world_top.png": plot_world_top,
    "lidar_views.png": plot_lidar_views,
    "vibration.png": plot_vibration,
    "camera_frames.png": plot_camera_frames,
}


def save_world_figures(run: Run, out: Path | None = None) -> list[Path]:
    """Draw every world-demo figure into ``out`` (default ``RUN/figures``)."""
    out = Path(out or run.path / "figures")
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fn in WORLD_FIGURES.items():
        result = fn(run)
        fig = result if isinstance(result, plt.Figure) else result.figure
        fig.savefig(out / name, dpi=120, bbox_inches="tight")
        plt.close(fig)
        paths.append(out / name)
    return paths
