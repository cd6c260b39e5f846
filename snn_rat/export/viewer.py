"""A run as one self-contained HTML page (``snn-rat view RUN [-o FILE.html]``).

Bokeh, with its JavaScript inlined: no server, no network, any browser.  On the left,
plots over the whole run on one time axis (s of robot time, :mod:`snn_rat.export.common`)
that zoom and pan together: the spike raster of every neuron by name, every plastic
weight, the IMU vibration (every sample, m/s^2) with the vibration neuron's threshold,
each colour's fraction of the camera frame with the fraction at which its neuron starts
to fire, and the behaviour mode; the phases are shaded and named in each.  On the right,
the true path over the arena drawing (wall, coloured arcs, bumper bars), coloured by
time; the part of the path inside the time window shown on the left is drawn strong,
the rest faint.

The page is drawn from saved data only; samples are stored as float32 (times to
< 0.1 ms over an hour), which keeps the default run's page under 15 MB.
"""

from __future__ import annotations

import math
import re
import uuid
from pathlib import Path

import numpy as np
from bokeh.embed import file_html
from bokeh.layouts import column, row
from bokeh.models import (BoxAnnotation, ColorBar, ColumnDataSource, CustomJS, FixedTicker, Label, LinearColorMapper,
                          Range1d, Span)
from bokeh.palettes import Category10_10, Viridis256
from bokeh.plotting import figure
from bokeh.resources import INLINE

from ..results.store import Run
from .common import (atomic_path, check_output, colors, partial_note, period_s, plastic_labels, population,
                     require_phases, require_whole, thresholds)

MODES = ("explore", "back up", "turn", "escape", "orient")
WIDTH, PATH_SIZE = 900, 460
TOOLS = "xpan,xwheel_zoom,box_zoom,reset,save"


def _f32(a) -> np.ndarray:
    return np.asarray(a, dtype=np.float32)


def _time_figure(title: str, x_range, height: int, y_label: str, **kw):
    p = figure(title=title, x_range=x_range, height=height, width=WIDTH, tools=TOOLS,
               active_scroll="xwheel_zoom", output_backend="webgl", **kw)
    p.yaxis.axis_label = y_label
    p.toolbar.logo = None
    return p


def _phases(p, bounds: list[tuple[str, float, float]], label: bool) -> None:
    """Shade every other phase and draw a line at each boundary (and the phase's name)."""
    for i, (name, a, b) in enumerate(bounds):
        if i % 2:
            p.add_layout(BoxAnnotation(left=a, right=b, fill_color="grey", fill_alpha=0.08, level="underlay"))
        if i:
            p.add_layout(Span(location=a, dimension="height", line_color="black", line_dash="dashed", line_width=1))
        if label:
            p.add_layout(Label(x=a, y=0, x_units="data", y_units="screen", text=f" {name}", text_font_size="10pt",
                               y_offset=4))


def build(run: Run):
    """The page's Bokeh layout (see the module's docstring)."""
    phases = require_phases(run)
    offsets = run.phase_offsets()
    bounds = [(ph, offsets[ph], offsets[ph] + len(run.phase(ph).t) * period_s(run, ph)) for ph in phases]
    t_end = bounds[-1][2]
    x_range = Range1d(0.0, t_end, bounds=(0.0, t_end))
    thr = thresholds(run)
    plots = [_raster_figure(run, phases, offsets, x_range)]

    t_tick, _ = run.timeline("t")
    t_tick = _f32(t_tick)
    labels = plastic_labels(run, phases[0])
    if labels:
        plots.append(_weights_figure(run, labels, x_range, t_tick))
    plots.append(_vibration_figure(run, phases, offsets, thr, x_range))
    plots += [_colour_figure(run, c, thr, x_range, t_tick) for c in colors(run, phases[0])]
    plots.append(_mode_figure(run, x_range, t_tick))
    for i, p in enumerate(plots):
        _phases(p, bounds, label=i == 0)
        p.min_border_left = 90  # the time axes line up

    return row(column(*plots), _path_figure(run, phases, x_range, t_tick))


def _raster_figure(run: Run, phases: list[str], offsets: dict, x_range):
    """The spike raster, one row per neuron, top to bottom in the circuit's order, each
    population in its colour."""
    names = run.phase(phases[0]).names
    circuit = run.config.get("circuit", {})
    ts, ys = [], []
    for ph in phases:
        view = run.phase(ph)
        ts.append(view["spike_t"] + offsets[ph])
        ys.append(view["spike_i"])
    st, si = np.concatenate(ts), np.concatenate(ys)
    pops = sorted({population(n, circuit) for n in names}, key=[population(n, circuit) for n in names].index)
    colour_of = {p: Category10_10[i % 10] for i, p in enumerate(pops)}
    raster = _time_figure(f"spikes of {len(names)} neurons ({len(st)} spikes)", x_range, 40 + 18 * len(names),
                          "neuron", y_range=Range1d(len(names) - 0.5, -0.5))
    pop_index = np.array([pops.index(population(n, circuit)) for n in names])
    for j, pop in enumerate(pops):
        keep = pop_index[si] == j if len(si) else np.zeros(0, dtype=bool)
        raster.scatter(x=_f32(st[keep]), y=si[keep].astype(np.int16), marker="dash", angle=math.pi / 2, size=7,
                       color=colour_of[pop], line_width=1.2)
    raster.yaxis.ticker = FixedTicker(ticks=list(range(len(names))))
    raster.yaxis.major_label_overrides = {i: n for i, n in enumerate(names)}
    raster.ygrid.grid_line_color = None
    return raster


def _weights_figure(run: Run, labels: list[str], x_range, t_tick: np.ndarray):
    """Every plastic weight over the run; a click on a label hides its weight."""
    many = len(labels) > 4
    wp = _time_figure("plastic weights", x_range, 250 if many else 170, "weight (jump / threshold)")
    for j, lab in enumerate(labels):
        _, w = run.timeline("plastic_weights", lab)
        wp.line(t_tick, _f32(w), color=Category10_10[j % 10], line_width=2, legend_label=lab)
    wp.legend.location = "top_left"
    wp.legend.click_policy = "hide"      # a click on a label hides its weight
    if many:                             # many synapses: two rows above the plot, off the traces
        wp.legend.ncols = math.ceil(len(labels) / 2)
        wp.legend.label_text_font_size = "7.5pt"
        wp.legend.glyph_width = 14
        wp.legend.spacing = 2
        wp.add_layout(wp.legend[0], "above")
    return wp


def _vibration_figure(run: Run, phases: list[str], offsets: dict, thr: dict, x_range):
    """Every IMU vibration sample, with the vibration neuron's threshold."""
    imu_t = np.concatenate([run.phase(p)["imu_t"] + offsets[p] for p in phases])
    imu_v = np.concatenate([run.phase(p)["imu_vibration"] for p in phases])
    vp = _time_figure("IMU vibration (every sample)", x_range, 170, "m/s^2")
    vp.line(_f32(imu_t), _f32(imu_v), color="#555555", line_width=1)
    if thr["vibration"] is not None:
        vp.add_layout(Span(location=thr["vibration"], dimension="width", line_color="red", line_dash="dashed"))
        vp.add_layout(Label(x=0, y=thr["vibration"], text=f" threshold {thr['vibration']:g} m/s^2", text_color="red",
                            text_font_size="9pt", x_units="screen"))
    return vp


def _colour_figure(run: Run, c: str, thr: dict, x_range, t_tick: np.ndarray):
    """Colour ``c``'s fraction of the camera frame, with the fraction at which its neuron
    starts to fire."""
    _, frac = run.timeline(f"{c}_fraction")
    cp = _time_figure(f"{c} fraction of the camera frame", x_range, 150, "fraction", y_range=Range1d(0, 1))
    cp.line(t_tick, _f32(frac), color=c if c in ("red", "blue", "green", "orange") else "purple", line_width=1.5)
    if c in thr["colors"]:
        cp.add_layout(Span(location=thr["colors"][c], dimension="width", line_color="black", line_dash="dashed"))
        cp.add_layout(Label(x=0, y=thr["colors"][c], text=f" threshold {thr['colors'][c]:g}",
                            text_font_size="9pt", x_units="screen"))
    return cp


def _mode_figure(run: Run, x_range, t_tick: np.ndarray):
    """The behaviour mode at every tick."""
    _, mode = run.timeline("mode")
    mp = _time_figure("behaviour mode", x_range, 150, "", y_range=Range1d(-0.5, len(MODES) - 0.5))
    mp.step(t_tick, mode.astype(np.int8), mode="after", color="black")
    mp.yaxis.ticker = FixedTicker(ticks=list(range(len(MODES))))
    mp.yaxis.major_label_overrides = dict(enumerate(MODES))
    mp.xaxis.axis_label = "robot time (s) over the whole run"
    return mp


def _path_figure(run: Run, phases: list[str], x_range, t_tick: np.ndarray):
    arena = run.config.get("arena", {})
    r = float(arena.get("radius_m", 1.3))
    m = r * 1.08
    p = figure(title="true path, coloured by time (strong: the time window shown on the left)",
               frame_width=PATH_SIZE, frame_height=PATH_SIZE, x_range=Range1d(-m, m), y_range=Range1d(-m, m),
               tools="pan,wheel_zoom,reset,save", output_backend="webgl")
    p.toolbar.logo = None
    p.xaxis.axis_label, p.yaxis.axis_label = "x (m)", "y (m)"
    a = np.linspace(0, 2 * math.pi, 241)
    p.line(r * np.cos(a), r * np.sin(a), color="black", line_width=2)
    for arc in arena.get("arcs", []):
        c, half = math.radians(arc["center_deg"]), math.radians(arc["width_deg"]) / 2
        b = np.linspace(c - half, c + half, 61)
        p.line(r * np.cos(b), r * np.sin(b), color=arc.get("color", "red"), line_width=8)
    from ..worlds.spec import BumperField

    for field in arena.get("bumpers", []):
        bf = BumperField(**field)
        for x, y, yaw in bf.bars():
            p.rect(x, y, bf.width_m, bf.length_m, angle=yaw, fill_color="gold", fill_alpha=0.6, line_color="darkgoldenrod")
    x = np.concatenate([run.phase(ph).stream("x") for ph in phases])
    y = np.concatenate([run.phase(ph).stream("y") for ph in phases])
    src = ColumnDataSource({"x": _f32(x), "y": _f32(y), "t": t_tick})
    mapper = LinearColorMapper(palette=Viridis256, low=0.0, high=float(t_tick[-1]) if len(t_tick) else 1.0)
    glyph = p.scatter("x", "y", source=src, size=3, color={"field": "t", "transform": mapper}, alpha=0.9)
    glyph.nonselection_glyph = glyph.glyph.clone(fill_alpha=0.04, line_alpha=0.04)
    p.add_layout(ColorBar(color_mapper=mapper, title="robot time (s)", width=10), "right")
    highlight = CustomJS(args={"src": src, "xr": x_range}, code="""
        const t = src.data.t, a = xr.start, b = xr.end, idx = [];
        for (let i = 0; i < t.length; i++) { if (t[i] >= a && t[i] <= b) idx.push(i); }
        src.selected.indices = idx;
    """)
    x_range.js_on_change("start", highlight)
    x_range.js_on_change("end", highlight)
    return p


_MODEL_ID = re.compile(r'"p\d+"')
_UUID = re.compile(r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")


def _stable_ids(html: str, seed_text: str) -> str:
    """Bokeh names the page's document and elements by random UUIDs and its models by a
    counter of the process; replace each, in order of appearance, by one derived from the
    run, so the same run gives the same page."""
    ns = uuid.uuid5(uuid.NAMESPACE_URL, f"snn-rat:{seed_text}")
    seen: dict[str, str] = {}
    html = _UUID.sub(lambda m: seen.setdefault(m.group(0), str(uuid.uuid5(ns, str(len(seen))))), html)
    models: dict[str, str] = {}  # model ids ("p1234") count on from earlier pages of the process
    return _MODEL_ID.sub(lambda m: models.setdefault(m.group(0), f'"p{1000 + len(models)}"'), html)


def title(run: Run) -> str:
    """The page's title: the experiment and seed, and for a run that is not whole the
    phases the page holds and what the run lacks."""
    exp = run.config.get("experiment", {})
    text = f"snn-rat: {exp.get('name', run.kind)} seed {run.info.get('seed', '')}"
    note = partial_note(run, require_phases(run))
    return f"{text} ({note.rstrip('.')})" if note else text


def write(run: Run, path: str | Path | None = None, force: bool = False, partial: bool = False) -> Path:
    """Write the viewer page of ``run`` at ``path`` (default ``<run>/view.html``), atomically;
    an existing file only with ``force``, a file of the run never.  A run that is not
    whole (:meth:`Run.missing`) only with ``partial``; its title then says which phases
    the page holds.  Returns the path."""
    path = check_output(path if path is not None else run.path / "view.html", force, run.path)
    require_whole(run, partial)
    layout = build(run)
    exp = run.config.get("experiment", {})
    html = file_html(layout, INLINE, title=title(run))
    html = _stable_ids(html, f"{exp.get('name', run.kind)}/{run.info.get('seed', '')}/{run.info.get('config_hash', '')}")
    with atomic_path(path) as tmp:
        tmp.write_text(html, encoding="utf-8")
    return path
