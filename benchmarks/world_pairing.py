"""Why two worlds learn different colour weights: the pairing of red and the bump, measured.

Run: ``python benchmarks/world_pairing.py --a SWEEP_A/runs/base/seed-* --b SWEEP_B/runs/base/seed-*
[--poses 200] [--no-render] [--out FILE.md]``.

Takes two sets of saved runs of a spatial-memory experiment (``experiments/spatial_turns.toml``),
one set per world (the world each run names in its config labels it), matched by seed, and prints
numbers, no verdict:

1. the training phase, per seed and world: bumper contacts (onsets of ``bumper_contact``), the
   vibration neuron's bursts (its spikes grouped where they are less than ``--gap-s`` apart), spikes
   per burst, ticks above the vibration threshold per bump, the peak vibration per bump, the largest
   tilt per bump, the colour neurons' (``red_left`` + ``red_right``) spikes in all and within
   ``--window-s`` of a burst, the share of bursts with red in that window, the time with red in the
   frame and with a red neuron driven, the robot's mean speed (all ticks, and exploring), its mean
   turn rate, the time on the bars, the red weights at the end (and at one and two thirds);
2. Oja's rule replayed from the recorded spike trains (:func:`snn_rat.model.oja.oja_spikes`) for each
   red synapse: the replayed end weight (to check the replay against the recorded one), the weight
   change made by the post spikes inside a vibration burst and by those outside (the colour alone
   driving its turn neuron), and the traces ``x`` (pre) and ``y`` (post) at the post spikes in
   bursts, whose ratio is the weight a burst pulls to;
3. (unless ``--no-render``) the camera at the same poses in both worlds: ``--poses`` poses taken
   from the training trajectories where red was in the frame, the robot placed flat there in each
   engine, the red fraction of the frame and of each half and the red neurons' target rates;
4. each test phase, per seed and world: where the robot went and what it did (zone entries and
   time in each zone, time by the wall, mean speed, avoidances by cause, the motor and colour
   neurons' spikes, the largest red weight it ran with) and, for red-zone entries, where they were.

A measurement, not a test; it reads runs and makes worlds only for the same-pose renders.  No
global random state: the renders' noise comes from each world's own seeded streams.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from snn_rat.analysis.behaviour import onsets
from snn_rat.model.oja import oja_spikes
from snn_rat.results.store import load_run

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import Tee, check_new, sweeps_of, write_markdown  # noqa: E402

say = Tee()

TEST_PHASES = ("cue_hidden", "place_lesion", "intact", "control")
MODES = ("explore", "backup", "turn", "escape", "orient")


# --------------------------------------------------------------------------- helpers


def world_of(run) -> str:
    return str(run.config["experiment"].get("world", "pybullet"))


def group_bursts(times: np.ndarray, gap_s: float) -> list[tuple[float, float, int]]:
    """Spike times grouped where consecutive spikes are less than ``gap_s`` apart:
    ``(first, last, n)`` per group."""
    times = np.sort(np.asarray(times, dtype=float))
    if times.size == 0:
        return []
    cuts = np.flatnonzero(np.diff(times) >= gap_s)
    starts = np.r_[0, cuts + 1]
    ends = np.r_[cuts, times.size - 1]
    return [(float(times[s]), float(times[e]), int(e - s + 1)) for s, e in zip(starts, ends)]


def in_windows(times: np.ndarray, windows: list[tuple[float, float]]) -> np.ndarray:
    """Whether each time lies in any of the (start, end) windows."""
    times = np.asarray(times, dtype=float)
    out = np.zeros(times.size, dtype=bool)
    for a, b in windows:
        out |= (times >= a) & (times <= b)
    return out


def plastic_params(run) -> dict[str, dict]:
    """``pre->post`` -> the rule's parameters and the synapse's initial weight."""
    c = run.config["circuit"]
    w0 = {f"{s['pre']}->{s['post']}": float(s["weight"]) for s in c.get("synapses", [])}
    return {f"{p['pre']}->{p['post']}": {**p, "w0": w0.get(f"{p['pre']}->{p['post']}", 0.0)}
            for p in c.get("plastic", [])}


def colour_inputs(run, colour: str) -> list[str]:
    return [n for n, b in run.config["bindings"].get("inputs", {}).items()
            if b.get("channel") == "color" and b.get("color") == colour]


def red_synapses(run) -> list[str]:
    red = set(colour_inputs(run, "red"))
    motors = set(run.config["bindings"].get("outputs", {}))
    return [lab for lab in plastic_params(run) if lab.split("->")[0] in red and lab.split("->")[1] in motors]


def speeds(view) -> tuple[np.ndarray, np.ndarray, float]:
    """Per tick: ground-truth speed (m/s) and |yaw rate| (rad/s), and the tick (s)."""
    t, x, y, yaw = view.t, view.stream("x"), view.stream("y"), view.stream("yaw")
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.05
    v = np.r_[0.0, np.hypot(np.diff(x), np.diff(y)) / dt]
    w = np.r_[0.0, np.abs(np.diff(np.unwrap(yaw))) / dt]
    return v, w, dt


def red_arc_offset(x, y, yaw, arc_x: float, arc_y: float) -> np.ndarray:
    """Bearing (rad) of the red arc's middle on the wall from the robot's heading."""
    return np.angle(np.exp(1j * (np.arctan2(arc_y - np.asarray(y), arc_x - np.asarray(x)) - np.asarray(yaw))))


def fmt(v, nd: int = 2) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return f"{v:.{nd}f}"


def table(header: list[str], rows: list[list]) -> None:
    cells = [[str(c) for c in r] for r in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h) for i, h in enumerate(header)]
    say("  ".join(h.rjust(w) for h, w in zip(header, widths)))
    for r in cells:
        say("  ".join(c.rjust(w) for c, w in zip(r, widths)))


# --------------------------------------------------------------------------- training


def training_measures(run, gap_s: float, window_s: float) -> dict:
    view = run.phase("training")
    names = view.names
    trains = view.spike_trains()
    t = view.t
    dur = float(t[-1] + (t[1] - t[0]))
    vib_in = run.config["bindings"]["inputs"]["vibration"]
    thr = float(vib_in.get("threshold_m_s2") or 5.0)
    peak = view.stream("vibration_peak")
    tilt = view.stream("tilt")
    bump = view.stream("bumper_contact").astype(bool)
    on = onsets(bump)
    # each bump: the ticks from its onset until the next onset (at most 1 s)
    per_tick = float(t[1] - t[0])
    span = int(round(1.0 / per_tick))
    imu_t, imu_v = view["imu_t"], view["imu_vibration"]
    imu_dt = float(np.median(np.diff(imu_t))) if len(imu_t) > 1 else 0.005
    bump_peak, bump_above, bump_tilt, bump_ticks, imu_peak, imu_above = [], [], [], [], [], []
    for k, i in enumerate(on):
        j = min(len(t), i + span, on[k + 1] if k + 1 < len(on) else len(t))
        lo = max(0, i - 1)
        sel = (imu_t > t[lo] - per_tick) & (imu_t <= t[j - 1] + 1e-9)
        imu_peak.append(float(np.max(imu_v[sel])) if sel.any() else math.nan)
        imu_above.append(float(np.sum(imu_v[sel] > thr) * imu_dt * 1e3))
        bump_peak.append(float(np.max(peak[lo:j])))
        bump_above.append(int(np.sum(peak[lo:j] > thr)))
        bump_tilt.append(float(np.degrees(np.max(tilt[lo:j]))))
        bump_ticks.append(int(np.sum(bump[i:j])))
    vib = trains.get("vibration", np.zeros(0))
    bursts = group_bursts(vib, gap_s)
    contact_t = t[bump]
    near = np.searchsorted(contact_t, vib)
    gap = np.minimum(np.abs(vib - contact_t[np.clip(near, 0, max(0, len(contact_t) - 1))]) if len(contact_t) else
                     np.full(vib.size, np.inf),
                     np.abs(vib - contact_t[np.clip(near - 1, 0, max(0, len(contact_t) - 1))]) if len(contact_t) else
                     np.full(vib.size, np.inf))
    vib_off = int(np.sum(gap > 1.0))
    windows = [(a - window_s, b + window_s) for a, b, _ in bursts]
    red_names = colour_inputs(run, "red")
    red_t = np.sort(np.concatenate([trains[n] for n in red_names])) if red_names else np.zeros(0)
    red_near = in_windows(red_t, windows)
    with_red = [bool(np.any((red_t >= a) & (red_t <= b))) for a, b in windows]
    rates = view.stream("rates")
    red_cols = [names.index(n) for n in red_names]
    red_on = np.any(rates[:, red_cols] > 0, axis=1) if red_cols else np.zeros(len(t), dtype=bool)
    frac = view.stream("red_fraction")
    v, w, dt = speeds(view)
    mode = view.stream("mode").astype(int)
    arena_arc = red_arc_point(run)
    # heading at each burst's start: is the red arc's middle within the camera's half field?
    hfov = math.radians(float(run.config["robot"]["camera"]["hfov_deg"]))
    k_b = np.clip(np.searchsorted(t, [a for a, _, _ in bursts]), 0, len(t) - 1)
    off = red_arc_offset(view.stream("x")[k_b], view.stream("y")[k_b], view.stream("yaw")[k_b], *arena_arc)
    facing = np.abs(off) < hfov / 2
    pw = view.stream("plastic_weights")
    labels = [str(s) for s in view["plastic_labels"]]
    reds = red_synapses(run)
    w_end = {lab: float(run.summary["phases"]["training"]["plastic_weights_end"][lab]) for lab in reds}

    def w_at(frac_of_phase: float) -> float:
        k = min(len(t) - 1, int(frac_of_phase * len(t)))
        return max(float(pw[k, labels.index(lab)]) for lab in reds)

    w_big = np.max(pw[:, [labels.index(lab) for lab in reds]], axis=1) if reds else np.zeros(len(t))
    late = t >= 2 * dur / 3
    ok = w_big >= 0.6
    return {
        "w_late_median": float(np.median(w_big[late])), "w_late_ok": float(np.mean(ok[late])),
        "w_ok": float(np.mean(ok)), "w_drops": int(np.sum(ok[:-1] & ~ok[1:])),
        "dur": dur, "bumps": int(on.size), "bumps_per_min": on.size / (dur / 60),
        "bump_ticks": float(np.mean(bump_ticks)) if bump_ticks else math.nan,
        "bump_peak": float(np.median(bump_peak)) if bump_peak else math.nan,
        "bump_above": float(np.mean(bump_above)) if bump_above else math.nan,
        "bump_tilt": float(np.median(bump_tilt)) if bump_tilt else math.nan,
        "imu_peak": float(np.nanmedian(imu_peak)) if imu_peak else math.nan,
        "imu_above_ms": float(np.mean(imu_above)) if imu_above else math.nan,
        "vib_spikes": int(vib.size), "vib_off": vib_off, "bursts": len(bursts),
        "spk_per_burst": float(np.mean([n for _, _, n in bursts])) if bursts else math.nan,
        "burst_s": float(np.mean([b - a for a, b, _ in bursts])) if bursts else math.nan,
        "red_spikes": int(red_t.size), "red_near": int(red_near.sum()),
        "red_near_per_burst": red_near.sum() / len(bursts) if bursts else math.nan,
        "bursts_with_red": float(np.mean(with_red)) if with_red else math.nan,
        "bursts_facing": float(np.mean(facing)) if bursts else math.nan,
        "red_view_s": float(np.sum(frac > 0) * dt), "red_driven_s": float(np.sum(red_on) * dt),
        "speed": float(np.mean(v)), "speed_explore": float(np.mean(v[mode == 0])) if np.any(mode == 0) else math.nan,
        "turn": float(np.mean(w)),
        "zone_s": float(np.sum(view.stream("in_zone") > 0) * dt),
        "wall_contacts": int(onsets(view.stream("wall_contact").astype(bool)).size),
        "mode_s": {m: float(np.sum(mode == k) * dt) for k, m in enumerate(MODES)},
        "w_end": w_end, "w_third": w_at(1 / 3), "w_two_thirds": w_at(2 / 3),
        "bursts_list": bursts, "trains": trains, "red_t": red_t,
    }


def red_arc_point(run) -> tuple[float, float]:
    a = run.config["arena"]
    arc = next(c for c in a["arcs"] if c["color"] == "red")
    b = math.radians(float(arc["center_deg"]))
    return float(a["radius_m"]) * math.cos(b), float(a["radius_m"]) * math.sin(b)


def oja_split(run, m: dict, gap_s: float) -> dict[str, dict]:
    """Each red synapse's weight change from post spikes in bursts and outside them."""
    params = plastic_params(run)
    trains = m["trains"]
    windows = [(a - 1e-9, b + 0.005) for a, b, _ in m["bursts_list"]]  # a post spike follows its vibration spike
    out = {}
    for lab in red_synapses(run):
        p = params[lab]
        pre, post = lab.split("->")
        pre_t, post_t = trains[pre], trains[post]
        times, w = oja_spikes(p["w0"], pre_t, post_t, float(p["eta"]), float(p["tau_pre_s"]),
                              float(p["tau_post_s"]), float(p["w_min"]), float(p["w_max"]))
        dw = np.diff(np.r_[p["w0"], w]) if len(w) else np.zeros(0)
        inb = in_windows(times, windows)
        # the traces at each post spike (before its own increment), as the rule sees them
        x = _trace_at(pre_t, times, float(p["tau_pre_s"]), strict=False)
        y = _trace_at(post_t, times, float(p["tau_post_s"]), strict=True)
        third = m["dur"] / 3
        late = times >= 2 * third
        out[lab] = {"replay_end": float(w[-1]) if len(w) else p["w0"], "recorded_end": m["w_end"][lab],
                    "w_max": float(np.max(w)) if len(w) else p["w0"],
                    "first_out_s": float(times[~inb][0]) if (~inb).any() else math.nan,
                    "dw_bursts_late": float(dw[inb & late].sum()), "dw_outside_late": float(dw[~inb & late].sum()),
                    "post_out_late": int(np.sum(~inb & late)), "post_in_late": int(np.sum(inb & late)),
                    "post_spikes": int(len(times)), "post_in_bursts": int(inb.sum()),
                    "dw_bursts": float(dw[inb].sum()), "dw_outside": float(dw[~inb].sum()),
                    "x_bursts": float(np.mean(x[inb])) if inb.any() else math.nan,
                    "y_bursts": float(np.mean(y[inb])) if inb.any() else math.nan,
                    "x_outside": float(np.mean(x[~inb])) if (~inb).any() else math.nan,
                    "y_outside": float(np.mean(y[~inb])) if (~inb).any() else math.nan}
    return out


def _trace_at(spikes: np.ndarray, at: np.ndarray, tau: float, strict: bool) -> np.ndarray:
    """Sum of exp(-(t - s) / tau) over the spikes s before each t (``strict``: s < t, else s <= t)."""
    spikes = np.sort(np.asarray(spikes, dtype=float))
    at = np.asarray(at, dtype=float)
    out = np.zeros(at.size)
    # recursive form: the trace just after each spike, then decayed to the query times
    if spikes.size == 0:
        return out
    after = np.zeros(spikes.size)
    acc = 0.0
    for k in range(spikes.size):
        if k:
            acc *= math.exp(-(spikes[k] - spikes[k - 1]) / tau)
        acc += 1.0
        after[k] = acc
    idx = np.searchsorted(spikes, at, side="left" if strict else "right") - 1
    ok = idx >= 0
    out[ok] = after[idx[ok]] * np.exp(-(at[ok] - spikes[idx[ok]]) / tau)
    return out


# --------------------------------------------------------------------------- same-pose renders


def render_compare(runs: list, n_poses: int) -> list[dict]:
    """The camera of each engine at the same flat poses (taken from the runs' training
    where red was in the frame): red fraction of the frame and of each half, and the red
    neurons' target rates, per engine and pose."""
    from snn_rat.interface.coding import ramp_rate
    from snn_rat.perception.color import detect_colors
    from snn_rat.worlds import Pose, make_world
    from snn_rat.worlds.spec import load_arena, load_robot

    first = runs[0]
    exp = first.config["experiment"]
    arena = load_arena(exp["arena"])
    robot, urdf = load_robot(exp["robot"])
    inputs = first.config["bindings"]["inputs"]
    red_in = {n: inputs[n] for n in colour_inputs(first, "red")}
    poses = []
    per_run = max(1, n_poses // len(runs))
    for run in runs:
        view = run.phase("training")
        frac = view.stream("red_fraction")
        cand = np.flatnonzero(frac > 0.05)
        if cand.size == 0:
            continue
        pick = cand[np.linspace(0, cand.size - 1, min(per_run, cand.size)).astype(int)]
        poses += [(world_of(run), float(view.stream("x")[k]), float(view.stream("y")[k]), float(view.stream("yaw")[k]),
                   float(frac[k])) for k in pick]
    engines = ("pybullet", "mujoco")
    rows = [{"from": src, "recorded": f, "pose": (x, y, yaw)} for src, x, y, yaw, f in poses]
    for eng in engines:
        w = make_world(eng, arena, robot, urdf, parallel=False)
        try:
            for r in rows:
                x, y, yaw = r["pose"]
                obs, _ = w.reset(0, {"start": Pose(x, y, yaw), "bumpers": True})
                blob = detect_colors(obs.camera.image, ("red",), obs.camera.hfov_deg)["red"]
                half = {"left": blob.fraction_left, "right": blob.fraction_right}
                rate = {n: ramp_rate(half[b["field"]], b["fraction_min"], b["fraction_max"], b["rate_min_hz"],
                                     b["rate_max_hz"]) for n, b in red_in.items()}
                r[eng] = {"frac": blob.fraction, "left": blob.fraction_left, "right": blob.fraction_right,
                          "rate": rate, "bearing": blob.bearing_rad}
        finally:
            w.close()
    return rows


def print_renders(rows: list[dict]) -> None:
    if not rows:
        say("no poses with red in the frame")
        return
    a, b = "pybullet", "mujoco"
    d_frac = np.array([r[b]["frac"] - r[a]["frac"] for r in rows])
    d_half = np.array([r[b][s] - r[a][s] for r in rows for s in ("left", "right")])
    ha = np.array([r[a][s] for r in rows for s in ("left", "right")])
    hb = np.array([r[b][s] for r in rows for s in ("left", "right")])
    ra = np.array([v for r in rows for v in r[a]["rate"].values()])
    rb = np.array([v for r in rows for v in r[b]["rate"].values()])
    db = np.array([r[b]["bearing"] - r[a]["bearing"] for r in rows if math.isfinite(r[a]["bearing"])
                   and math.isfinite(r[b]["bearing"])])
    say(f"{len(rows)} poses ({sum(r['from'] == a for r in rows)} from {a} runs, "
          f"{sum(r['from'] == b for r in rows)} from {b} runs), robot flat, bars in place")
    say(f"  red fraction of the frame: {a} mean {np.mean([r[a]['frac'] for r in rows]):.4f}, "
          f"{b} mean {np.mean([r[b]['frac'] for r in rows]):.4f}; {b} - {a}: mean {d_frac.mean():+.4f}, "
          f"median {np.median(d_frac):+.4f}, |max| {np.max(np.abs(d_frac)):.4f}")
    say(f"  red fraction of a half frame: {b} - {a}: mean {d_half.mean():+.4f}, |max| {np.max(np.abs(d_half)):.4f}; "
          f"halves above the colour neuron's 0.25: {a} {int(np.sum(ha > 0.25))}, {b} {int(np.sum(hb > 0.25))} "
          f"of {ha.size}; exactly one world above: {int(np.sum((ha > 0.25) != (hb > 0.25)))}")
    say(f"  red neurons' target rate: {a} mean {ra.mean():.2f} Hz, {b} mean {rb.mean():.2f} Hz "
          f"({b} - {a}: mean {np.mean(rb - ra):+.2f} Hz, |max| {np.max(np.abs(rb - ra)):.2f} Hz)")
    if db.size:
        say(f"  red bearing: {b} - {a}: mean {math.degrees(db.mean()):+.2f} deg, "
              f"|max| {math.degrees(np.max(np.abs(db))):.2f} deg")
    rec = [(r["from"], r["recorded"], r[r["from"]]["frac"]) for r in rows]
    for eng in (a, b):
        e = np.array([(f, g) for src, f, g in rec if src == eng])
        if e.size:
            say(f"  {eng} poses: recorded fraction (robot as it was, tilt and all) mean {e[:, 0].mean():.4f}, "
                  f"re-rendered flat in {eng} mean {e[:, 1].mean():.4f}")


# --------------------------------------------------------------------------- test phases


def test_measures(run, phase: str) -> dict:
    view = run.phase(phase)
    s = run.summary["phases"][phase]
    t = view.t
    t0 = float(s.get("scored_from_s", 0.0))
    sc = t >= t0 - 1e-9
    v, w, dt = speeds(view)
    x, y = view.stream("x"), view.stream("y")
    r = np.hypot(x, y)
    radius = float(run.config["arena"]["radius_m"])
    in_red = view.stream("in_zone") > 0
    in_blue = view.stream("in_blue_zone") > 0 if "tick_in_blue_zone" in view else np.zeros(len(t), dtype=bool)
    bearing = np.degrees(np.arctan2(y, x))
    red_side = (np.abs(bearing) < 60) & (r > 0.4)
    blue_side = (np.abs(bearing) > 120) & (r > 0.4)
    trains = view.spike_trains()
    motors = list(run.config["bindings"].get("outputs", {}))
    ent = [i for i in onsets(in_red) if i > 0 and sc[i]]
    mode = view.stream("mode").astype(int)
    wp = run.phase_config(phase).get("weight", "")
    reds = red_synapses(run)
    pw = view.stream("plastic_weights")
    labels = [str(lab) for lab in view["plastic_labels"]]
    w_red = max(float(pw[0, labels.index(lab)]) for lab in reds) if reds and len(pw) else math.nan
    return {
        "start": (float(x[0]), float(y[0]), float(math.degrees(view.stream("yaw")[0]))),
        "red_entries": s["red_zone_entries"], "blue_entries": s.get("blue_zone_entries", 0),
        "red_s": float(np.sum(in_red & sc) * dt), "blue_s": float(np.sum(in_blue & sc) * dt),
        "red_side_s": float(np.sum(red_side & sc) * dt), "blue_side_s": float(np.sum(blue_side & sc) * dt),
        "wall_s": float(np.sum((r > radius - 0.25) & sc) * dt),
        "speed": float(np.mean(v[sc])), "turn": float(np.mean(w[sc])),
        "avoid": dict(s["avoidances"]),
        "motor_spikes": {n: int(trains[n].size) for n in motors if n in trains},
        "red_spikes": int(sum(trains[n].size for n in colour_inputs(run, "red"))),
        "blue_spikes": int(sum(trains[n].size for n in colour_inputs(run, "blue"))),
        "entry_r": float(np.median(r[ent])) if ent else math.nan,
        "entry_bearing": float(np.median(bearing[ent])) if ent else math.nan,
        "entry_t": [float(t[i]) for i in ent],
        "mode_s": {m: float(np.sum((mode == k) & sc) * dt) for k, m in enumerate(MODES)},
        "weight": wp, "w_red": w_red, "scored_s": float(np.sum(sc) * dt),
    }


# --------------------------------------------------------------------------- main


def load_set(paths: list[str]) -> dict[int, object]:
    out = {}
    for p in paths:
        run = load_run(p)
        out[int(run.info.get("seed", run.config.get("seed", 0)))] = run
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--a", nargs="+", required=True, help="run folders of one world")
    ap.add_argument("--b", nargs="+", required=True, help="run folders of the other world")
    ap.add_argument("--gap-s", type=float, default=0.25,
                    help="vibration spikes less than this apart are one burst (s, default 0.25)")
    ap.add_argument("--window-s", type=float, default=0.5,
                    help="red spikes this close to a burst count as paired with it (s, default 0.5)")
    ap.add_argument("--poses", type=int, default=200, help="same-pose renders over all runs (default 200)")
    ap.add_argument("--no-render", action="store_true", help="skip the same-pose renders")
    ap.add_argument("--phases", nargs="*", default=list(TEST_PHASES), help="test phases to describe")
    ap.add_argument("--out", type=Path, help="also write what is printed to this Markdown file (must not exist)")
    args = ap.parse_args(argv)
    check_new(args.out)

    sets = {"a": load_set(args.a), "b": load_set(args.b)}
    runs = [(seed, key, run) for key in ("a", "b") for seed, run in sorted(sets[key].items())]
    label = {key: world_of(next(iter(s.values()))) if s else key for key, s in sets.items()}
    seeds = sorted(set(sets["a"]) | set(sets["b"]))
    order = [(seed, key) for seed in seeds for key in ("a", "b") if seed in sets[key]]
    for line in sweeps_of(args.a + args.b):
        say(line)
    say(f"set a: {label['a']} ({len(sets['a'])} runs), set b: {label['b']} ({len(sets['b'])} runs); "
          f"burst gap {args.gap_s} s, pairing window +-{args.window_s} s")

    say("\n== training: bumps, vibration, pairing, motion ==")
    m = {(seed, key): training_measures(run, args.gap_s, args.window_s) for seed, key, run in runs}
    table(["seed", "world", "bumps", "/min", "tk/bump", "peak", "tk>thr", "imu_pk", "ms>thr", "tilt", "vib", "vib_off", "bursts", "spk/b", "b_s",
           "red", "red+-w", "red/b", "b_red", "b_face", "view_s", "drive_s", "v", "v_expl", "turn", "zone_s",
           "walls", "w1/3", "w2/3", "w_end"],
          [[seed, label[key], *(fmt(m[seed, key][k], nd) for k, nd in
                                (("bumps", 0), ("bumps_per_min", 1), ("bump_ticks", 1), ("bump_peak", 1),
                                 ("bump_above", 2), ("imu_peak", 1), ("imu_above_ms", 0), ("bump_tilt", 1), ("vib_spikes", 0), ("vib_off", 0), ("bursts", 0),
                                 ("spk_per_burst", 1), ("burst_s", 2), ("red_spikes", 0), ("red_near", 0),
                                 ("red_near_per_burst", 1), ("bursts_with_red", 2), ("bursts_facing", 2),
                                 ("red_view_s", 1), ("red_driven_s", 1), ("speed", 3), ("speed_explore", 3),
                                 ("turn", 2), ("zone_s", 1), ("wall_contacts", 0), ("w_third", 2),
                                 ("w_two_thirds", 2))),
            " ".join(f"{v:.2f}" for v in m[seed, key]["w_end"].values())]
           for seed, key in order])
    say("columns: bumps = bumper-contact onsets; tk/bump = contact ticks per onset (to the next onset, <= 1 s); "
          "peak = median peak vibration per bump (m/s^2); tk>thr = ticks above the vibration threshold per bump; "
          "imu_pk = median largest IMU sample per bump (m/s^2); ms>thr = ms of IMU samples above the threshold per bump; "
          "tilt = median largest tilt per bump (deg); vib = vibration spikes; vib_off = of them more than 1 s from any bumper contact; spk/b, b_s = spikes and seconds per "
          "burst; red = red_left + red_right spikes; red+-w = of them within the window of a burst; red/b = per "
          "burst; b_red = share of bursts with a red spike in the window; b_face = share of bursts begun with the "
          "red arc's middle within the camera's field; view_s = s with red in the frame; drive_s = s with a red "
          "neuron driven (a half frame above its fraction_min); v, v_expl = mean speed (m/s) over all and over "
          "exploring ticks; turn = mean |yaw rate| (rad/s); zone_s = s in the bump area; walls = wall-contact onsets; "
          "w = largest red weight at a third, two thirds, and each red synapse at the end")
    table(["seed", "world", "w_end", "w_late_med", "late>=0.6", "all>=0.6", "drops<0.6"],
          [[seed, label[key], fmt(max(m[seed, key]["w_end"].values()), 3), fmt(m[seed, key]["w_late_median"], 2),
            fmt(m[seed, key]["w_late_ok"], 2), fmt(m[seed, key]["w_ok"], 2), m[seed, key]["w_drops"]]
           for seed, key in order])
    say("columns: the largest red weight at the end; its median over the last third of training; the share of "
          "the last third and of all training with it >= 0.6 (the criterion's bound); how often it fell below 0.6")
    modes = sorted({k for v in m.values() for k in v["mode_s"]}, key=MODES.index)
    table(["seed", "world", *(f"{k}_s" for k in modes)],
          [[seed, label[key], *(fmt(m[seed, key]["mode_s"][k], 1) for k in modes)] for seed, key in order])

    by_world = defaultdict(list)
    for (seed, key), v in m.items():
        by_world[key].append(v)
    say("\nmedians over the seeds of each set:")
    keys = ("bumps", "bump_ticks", "bump_peak", "bump_above", "imu_peak", "imu_above_ms", "vib_spikes", "bursts", "spk_per_burst", "red_spikes",
            "red_near", "red_near_per_burst", "bursts_with_red", "bursts_facing", "red_view_s", "red_driven_s", "speed",
            "speed_explore", "turn", "w_late_median", "w_late_ok", "w_ok", "w_drops")
    table(["set", *keys, "w_end"],
          [[label[key], *(fmt(float(np.median([v[k] for v in by_world[key]])), 2) for k in keys),
            fmt(float(np.median([max(v["w_end"].values()) for v in by_world[key]])), 2)] for key in ("a", "b")])

    say("\n== training: Oja's rule replayed from the spike trains, per red synapse ==")
    rows = []
    for seed, key, run in sorted(runs):
        for lab, o in oja_split(run, m[seed, key], args.gap_s).items():
            nb = max(1, len(m[seed, key]["bursts_list"]))
            rows.append([seed, label[key], lab, fmt(o["recorded_end"], 3), fmt(o["replay_end"], 3), o["post_spikes"],
                        o["post_in_bursts"], fmt(o["dw_bursts"], 3), fmt(o["dw_bursts"] / nb, 4), fmt(o["dw_outside"], 3),
                        fmt(o["x_bursts"], 2),
                        fmt(o["y_bursts"], 2),
                        fmt(o["x_bursts"] / o["y_bursts"] if o["y_bursts"] else math.nan, 3),
                        fmt(o["x_outside"], 2), fmt(o["y_outside"], 2), fmt(o["w_max"], 2), fmt(o["first_out_s"], 1),
                        o["post_in_late"], o["post_out_late"], fmt(o["dw_bursts_late"], 3), fmt(o["dw_outside_late"], 3)])
    table(["seed", "world", "synapse", "w_rec", "w_replay", "post", "in_bursts", "dw_bursts", "dw/burst", "dw_out",
           "x_b", "y_b",
           "x_b/y_b", "x_out", "y_out", "w_max", "t_1st_out", "in_late", "out_late", "dwb_late", "dwo_late"], rows)
    say("columns: post = post (turn neuron) spikes; in_bursts = of them in a vibration burst; dw_bursts / dw_out = "
          "weight change made at post spikes in / outside bursts (they sum to w_replay - w0); dw/burst = dw_bursts per burst; x, y = pre and post "
          "traces at those post spikes (x/y is the weight the rule pulls to); w_max = largest weight; t_1st_out = "
          "time of the first post spike outside a burst (the colour alone firing its turn neuron, s); in_late, "
          "out_late, dwb_late, dwo_late = the same counts and changes in the last third")

    if not args.no_render and args.poses > 0:
        say("\n== the camera at the same poses in both worlds ==")
        print_renders(render_compare([run for _, _, run in runs], args.poses))

    for phase in args.phases:
        have = [(seed, key, run) for seed, key, run in runs if phase in run.phases]
        if not have:
            continue
        say(f"\n== test phase {phase} (measures from its scored start) ==")
        tm = {(seed, key): test_measures(run, phase) for seed, key, run in have}
        causes = sorted({c for v in tm.values() for c in v["avoid"]})
        motors = sorted({n for v in tm.values() for n in v["motor_spikes"]})
        table(["seed", "world", "start x,y,yaw", "w_red", "red_in", "blue_in", "red_s", "blue_s", "red_side_s",
               "blue_side_s", "wall_s", "v", "turn", *(f"av_{c}" for c in causes), *motors, "red_spk", "blue_spk",
               "entry_r", "entry_deg"],
              [[seed, label[key], "{:.2f},{:.2f},{:.0f}".format(*v["start"]), fmt(v["w_red"], 2), v["red_entries"],
                v["blue_entries"], fmt(v["red_s"], 1), fmt(v["blue_s"], 1), fmt(v["red_side_s"], 1),
                fmt(v["blue_side_s"], 1), fmt(v["wall_s"], 1), fmt(v["speed"], 3), fmt(v["turn"], 2),
                *(v["avoid"].get(c, 0) for c in causes), *(v["motor_spikes"].get(n, 0) for n in motors),
                v["red_spikes"], v["blue_spikes"], fmt(v["entry_r"], 2), fmt(v["entry_bearing"], 0)]
               for (seed, key), v in sorted(tm.items(), key=lambda kv: (kv[0][0], kv[0][1]))])
        say("columns: w_red = largest red weight of the phase; red_s / blue_s = s in each zone; red_side_s / "
              "blue_side_s = s within 60 deg of each arc's bearing and 0.4 m from the centre; wall_s = s within "
              "0.25 m of the wall; av_* = avoidances by cause; entry_r / entry_deg = median distance from the "
              "centre (m) and bearing (deg) of the red-zone entries")
    if args.out is not None:
        write_markdown(args.out, "Why the two worlds learn different colour weights", say.lines, speed=False)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
