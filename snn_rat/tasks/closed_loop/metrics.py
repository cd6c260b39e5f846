"""What a closed-loop run measured: the summary of every phase (contacts, avoidances by
cause, zone entries, localisation, place cells, map rotation)."""

from __future__ import annotations

import math

import numpy as np

from ...analysis.behaviour import distance_to_arc, first_scored_onset_s, onsets, zone_entries
from ...analysis.localisation import error_summary, pose_errors
from ...core import seeding
from ...core.config import to_dict

from .config import ClosedLoopExperiment


# --------------------------------------------------------------------------- metrics


def summarize(records: list, arena, exp: ClosedLoopExperiment, circuit=None) -> dict:
    """The metrics of ``summary.json``: per phase (:func:`phase_summary`, and with
    ``circuit``, the :class:`~snn_rat.model.circuit.CircuitSpec` the run ran, its cost in
    NeuroBench's terms under ``cost``, :func:`phase_cost`), and at the top level the
    weights of the first phase that learned and the zone and colour measures of every
    phase that did not."""
    out: dict = {"phases": {}, "real_time_factor": None}
    robot_s = wall_s = 0.0
    for rec in records:
        robot_s += rec.duration_s
        wall_s += rec.wall_s
        out["phases"][rec.name] = phase_summary(rec, arena, exp.phases.get(rec.name))
        if circuit is not None:
            out["phases"][rec.name]["cost"] = phase_cost(rec, circuit, exp)
    out["real_time_factor"] = robot_s / wall_s if wall_s > 0 else None
    out["place_cells"] = place_summary(records, arena, split_phases(to_dict(exp.phases))[1])
    if any(p.cue_offset_deg or p.start == "random" for p in exp.phases.values()):
        out["map_rotation_deg"] = map_rotations(records, arena)
    ph = out["phases"]
    learning, fixed = split_phases(to_dict(exp.phases))
    learning = [n for n in learning if n in ph]
    if learning:
        out["weight_start"] = ph[learning[0]]["weight_start"]
        out["weight_end"] = ph[learning[0]]["weight_end"]
    for name in fixed:
        if name in ph:
            out[f"{name}_red_zone_entries"] = ph[name]["red_zone_entries"]
            out[f"{name}_closest_to_red_wall_m"] = ph[name]["closest_to_red_wall_m"]
            out[f"{name}_color_avoidances"] = ph[name]["avoidances"]["color"]
            out[f"{name}_place_avoidances"] = ph[name]["avoidances"]["place"]
            if "blue_zone_entries" in ph[name]:
                out[f"{name}_blue_zone_entries"] = ph[name]["blue_zone_entries"]
    return out


def cost_backend(exp: ClosedLoopExperiment) -> str:
    """The format the cost report counts the circuit in: ``loihi2`` for the ``loihi2``
    preset, else the experiment's ``circuit_backend`` (as
    :func:`snn_rat.analysis.cost.run_cost` reads it from ``config.json``)."""
    return "loihi2" if exp.fixed_point.preset == "loihi2" else str(exp.circuit_backend)


def phase_cost(rec, circuit, exp: ClosedLoopExperiment) -> dict:
    """The phase's NeuroBench metrics (:func:`snn_rat.analysis.cost.phase_cost`: footprint in
    bytes, connection and activation sparsity, dense SynOps, effective ACs and MACs per
    second of robot time, spikes per population, energy per chip in W), from the phase's
    spikes, ticks and plastic weights exactly as :func:`snn_rat.analysis.cost.run_cost`
    reads them back from its ``phase_<name>.npz``; the plastic weights start at the
    phase's first recorded tick.  Strings (the backend's name) are left out."""
    from ...analysis import cost

    tk = rec.ticks
    t = np.asarray(tk["t"])
    if len(t) < 2:
        return {}
    duration = float(t[-1] + (t[1] - t[0]))
    w = np.array(circuit.initial_weights(), dtype=float)
    pw = np.asarray(tk["plastic_weights"])
    if len(pw) and circuit.plastic:
        w[circuit.plastic_indices()] = pw[0]
    c = cost.phase_cost(circuit, w, rec.spike_i, rec.spike_t, duration, cost_backend(exp), to_dict(exp.fixed_point),
                        tick_t=t, plastic_w=pw if pw.size else None)
    c.pop("backend")
    return c


def phase_summary(rec, arena, spec) -> dict:
    """One phase's measures: localisation error, avoidances by cause, contacts, red-zone
    entries and the closest approach to the red wall (from ``spec.scored_from_s``), the
    plastic weights, spikes per neuron and the bump rates (:func:`_bump_measures`)."""
    tk = rec.ticks
    t = tk["t"]
    dur = rec.duration_s
    t0 = spec.scored_from_s if spec is not None else 0.0
    scored = t >= t0 - 1e-9
    ts = t[scored]
    first = first_scored_onset_s(t0, rec.period_s)
    events = [ev for ev in rec.events if ev["t"] >= first - 1e-9]
    causes = {"vibration": 0, "color": 0, "place": 0, "other": 0}
    for ev in events:
        causes[ev["cause"]] = causes.get(ev["cause"], 0) + 1
    bumps = onsets(tk["bumper_contact"])
    dist = distance_to_arc(tk["x"][scored], tk["y"][scored], arena) if len(ts) else np.array([np.inf])
    pw = tk["plastic_weights"]
    w = pw[:, 0] if pw.shape[1] else np.zeros(0)
    w_last = rec.plastic_end if len(rec.plastic_end) else (pw[-1] if len(pw) else np.zeros(0))
    pos_err, head_err = pose_errors(tk["x"], tk["y"], tk["yaw"], tk["pose_x"], tk["pose_y"], tk["pose_yaw"])
    in_red = tk["in_zone"].astype(bool)
    p = {"duration_s": dur, "complete": rec.complete, "scored_from_s": t0,
         "localisation": error_summary(pos_err, head_err),
         "avoidances": causes, "avoidances_total": len(events),
         "bumper_contacts": int(bumps.size),
         "red_zone_entries": entries_from(in_red, t, t0),
         "closest_to_red_wall_m": float(np.min(dist)),
         "weight_start": float(w[0]) if len(w) else None,
         "weight_end": float(w_last[0]) if len(w_last) else None,
         "plastic_weights_end": {lab: float(w_last[j]) for j, lab in enumerate(rec.plastic_labels)} if len(w_last) else {},
         "spikes": {n: int(np.sum(rec.spike_i == i)) for i, n in enumerate(rec.names)},
         "real_time_factor": dur / rec.wall_s if rec.wall_s > 0 else None,
         "wall_s": rec.wall_s}
    p["weights_end"] = p["plastic_weights_end"]
    first = [i for i in onsets(in_red) if i > 0 and t[i] >= t0 - 1e-9]
    p["time_to_first_red_zone_entry_s"] = float(t[first[0]] - t0) if first else max(0.0, float(dur - t0))
    p["first_red_zone_entry_censored"] = not first  # no entry: the time above is the phase's scored length
    if "in_blue_zone" in tk:
        p["blue_zone_entries"] = entries_from(tk["in_blue_zone"].astype(bool), t, t0)
    d_place = [arena.distance_to_zone(ev["x"], ev["y"]) for ev in events if ev["cause"] == "place"]
    p["place_onset_to_red_zone_m"] = float(np.median(d_place)) if d_place else None
    p.update(_bump_measures(t, dur, bumps, pw, w, spec))
    return p


def rows_until_first_bump(bumps: np.ndarray, n: int) -> int:
    """How many recorded rows come before the first bump, counting the tick that reports
    it (all ``n`` when there is none): the stretch in which a weight learned from bumps
    must not have risen yet."""
    return int(bumps[0]) + 1 if bumps.size else n


def _bump_measures(t: np.ndarray, dur: float, bumps: np.ndarray, pw: np.ndarray, w: np.ndarray, spec) -> dict:
    """Whether the plastic weights held until the first bump (a phase that learns with
    bumpers), the bump rate (per min) in the first and last third, and the first bump's
    time and the weight before it."""
    p = {}
    if len(pw) and spec is not None and spec.plasticity and spec.bumpers:
        until = rows_until_first_bump(bumps, len(pw))
        p["plastic_unchanged_until_first_bump"] = bool(np.array_equal(pw[:until], np.broadcast_to(pw[0], pw[:until].shape)))
    if dur > 0:
        third = dur / 3
        first = np.sum(t[bumps] < third) / (third / 60)
        last = np.sum(t[bumps] >= 2 * third) / (third / 60)
        p["bumper_contacts_per_min_first_third"] = float(first)
        p["bumper_contacts_per_min_last_third"] = float(last)
        if bumps.size:
            p["first_bumper_contact_s"] = float(t[bumps[0]])
            p["weight_before_first_contact"] = float(w[bumps[0]]) if len(w) else None
    return p


def entries_from(in_zone: np.ndarray, t: np.ndarray, t0: float = 0.0) -> int:
    """Entries into a zone from ``t0`` on: crossings from outside to inside (re-entries
    within 1 s of leaving count once, :func:`~snn_rat.analysis.behaviour.zone_entries`); a
    robot already inside at the phase's first tick or at ``t0`` has not entered."""
    f = np.asarray(in_zone, dtype=bool).copy()
    k0 = int(np.searchsorted(t, t0 - 1e-9))
    if k0 >= len(f):
        return 0
    inside = f[k0]
    if inside:  # inside at t0: the stay that is under way is not an entry
        out = np.flatnonzero(~f[k0:])
        f[k0:k0 + (out[0] if out.size else len(f) - k0)] = False
    return zone_entries(f[k0:], t[k0:])


PLACE_BIN_M = 0.05         # rate maps of the place-cell measures: 5 cm bins, on the true pose,
PLACE_FIELD_SMOOTH_BINS = 1.0  # smoothed by a 5 cm Gaussian (spikes and occupancy apart), so that
                           # bins the robot never crossed do not split one field in two
PLACE_SMOOTH_BINS = 2.0    # the test-vs-control correlation smooths both maps by 10 cm


def _group(name: str) -> str:
    """A neuron's population by name: ``place_2`` -> ``place``."""
    return name.rsplit("_", 1)[0]


def _path_and_spikes(rec, name: str) -> tuple[np.ndarray, np.ndarray]:
    """A phase's true path, one position per tick, and the tick of each spike of ``name``."""
    from ...analysis import spike_ticks

    xy = np.stack([rec.ticks["x"], rec.ticks["y"]], axis=1)
    return xy, spike_ticks(rec.spike_t[rec.spike_i == rec.names.index(name)], rec.period_s, len(xy))


def place_summary(records: list, arena, fixed_phases: list[str]) -> dict:
    """Per place neuron, on its whole-run rate map (true pose, 5 cm bins, smoothed by one bin): the
    number of fields (level 0.2 of the peak, >= 4 bins), the share of its spikes inside
    the largest, the Skaggs information against 100 time-shift shuffles, the field's
    centre and its distance to the red zone's centre; and the correlation of its test and
    control maps (the first two phases without plasticity, smoothed by 2 bins)."""
    from ...analysis import map_correlation, place_cell_stats, rate_map, square_edges

    recs = [r for r in records if len(r.ticks["t"]) > 1]
    if not recs:
        return {}
    edges = square_edges(arena.radius_m, PLACE_BIN_M)
    zone = arena.zone_polygon()
    zc = np.mean(np.asarray(zone), axis=0) if zone else None
    fixed = [r for r in recs if r.name in fixed_phases][:2]
    out = {}
    for name in (n for n in recs[0].names if _group(n) == "place"):
        xys, ks, off, maps = [], [], 0, []
        for r in recs:
            xy, k = _path_and_spikes(r, name)
            xys.append(xy)
            ks.append(k + off)
            off += len(xy)
            if r in fixed:
                maps.append(rate_map(xy, r.period_s, edges, spikes_xy=xy[k], sigma_bins=PLACE_SMOOTH_BINS))
        st = place_cell_stats(np.concatenate(xys), recs[0].period_s, np.concatenate(ks), edges,
                              sigma_bins=PLACE_FIELD_SMOOTH_BINS, rng=seeding.rng(0, f"analysis/shuffle/{name}"))
        c = st.fields[0].centroid_m if st.fields else (math.nan, math.nan)
        out[name] = {"spikes": st.spikes, "fields": st.n_fields, "in_field_fraction": st.in_field_fraction,
                     "information_bits": st.information_bits, "shuffle_p95_bits": st.shuffle_p95_bits,
                     "field_centre_m": [float(c[0]), float(c[1])],
                     "field_area_m2": st.fields[0].area_m2 if st.fields else 0.0,
                     "to_red_zone_centre_m": float(math.hypot(c[0] - zc[0], c[1] - zc[1])) if zc is not None else None,
                     "test_control_r": map_correlation(*maps) if len(maps) == 2 else None}
    return out


ROTATION_BIN_M = 0.1       # the map-rotation fit: 10 cm bins smoothed by one bin
ROTATION_STEP_DEG = 5.0


def map_rotations(records: list, arena) -> dict:
    """For every phase after the first: the rotation (deg, counter-clockwise about the
    arena's centre, 5 deg steps) that best maps the first phase's grid and place rate maps
    (true pose) onto this phase's, for the population (mean correlation over neurons) and
    for each neuron."""
    from ...analysis import best_rotation, rate_map, square_edges

    recs = [r for r in records if len(r.ticks["t"]) > 1]
    if len(recs) < 2:
        return {}
    edges = square_edges(arena.radius_m, ROTATION_BIN_M)
    names = [n for n in recs[0].names if _group(n) in ("grid", "place")]

    def maps(r):
        out = []
        for n in names:
            xy, k = _path_and_spikes(r, n)
            out.append(rate_map(xy, r.period_s, edges, spikes_xy=xy[k], sigma_bins=1.0))
        return out

    ref = maps(recs[0])
    out = {}
    for r in recs[1:]:
        m = maps(r)
        pop, _ = best_rotation(ref, m, ROTATION_STEP_DEG)
        per = {n: best_rotation([a], [b], ROTATION_STEP_DEG)[0] for n, a, b in zip(names, ref, m)}
        out[r.name] = {"population": pop, "neurons": per}
    return out


def split_phases(phases: dict[str, dict]) -> tuple[list[str], list[str]]:
    """Names of the phases that learn and of those that do not, in order, from the
    experiment's resolved ``phases`` table."""
    learning = [n for n, p in phases.items() if p.get("plasticity")]
    return learning, [n for n in phases if n not in learning]


