"""How a run is compared with its recorded reference.

* **Discrete values are compared exactly, everywhere**: every array whose dtype is an
  integer, a boolean or a string (spike indices, counts, flags, names), the float arrays
  that hold clock times or flags (:data:`DISCRETE_FLOAT`: spike times are whole steps of
  the circuit's ``dt``, tick times whole ticks, modes and contacts 0/1), every event's
  integers and strings, and every integer, boolean and string of the summary.  A
  difference names the first spike or tick that differs, with the neuron, the time and
  both values.
* **Float values are compared bit for bit on the platform that recorded them** (the same
  fingerprint: CPU, numpy and its SIMD dispatch, BLAS and its core type, Brian2's build
  flags, package versions), and **within a tolerance elsewhere** (:data:`KINDS`).  The
  platform changes a float by a few units in the last place where numpy's SIMD loops
  (``exp``, ``arctan2``) or Brian2's ``-march=native -ffast-math`` code compute it
  differently, and the closed loop carries such a difference along without growing it
  much as long as it stays out of what reaches the world (the pose estimate's filter
  forgets it; a last-bit change in a wheel command would grow through the bumper contacts
  until a spike moves, ``docs/ARCHITECTURE.md``).  Each tolerance is at least a thousand
  times what was measured between dispatches on one machine (``docs/PLATFORM_SPREAD.md``)
  and far below what any real change moves: a spike
  that moves changes a wheel command by a whole motor step and the pose within the next
  tick by at least a tenth of a millimetre, and it is caught exactly by the spike
  comparison anyway.

A float outside its tolerance is reported with its array, the first tick (and time) at
which it lies outside, both values and the largest difference.
"""

from __future__ import annotations

import fnmatch
import math
from dataclasses import dataclass

import numpy as np

# float arrays whose values are discrete: compared exactly everywhere
DISCRETE_FLOAT = ("spike_t", "tick_t", "imu_t", "lidar_t", "camera_t", "walk_t", "tick_mode", "tick_in_zone",
                  "tick_bumper_contact", "tick_wall_contact", "tick_localised")


@dataclass(frozen=True)
class Kind:
    """A kind of float array and how close it must come elsewhere:
    ``|got - ref| <= atol + rtol |ref|`` element by element."""

    name: str
    patterns: tuple[str, ...]
    rtol: float
    atol: float
    why: str


KINDS = (
    Kind("pose", ("tick_x", "tick_y", "tick_yaw", "tick_odom_*", "tick_pose_*", "walk_xy"), 0.0, 1e-9,
         "m and rad; 1 nm where a moved spike moves the pose by >= 0.1 mm in a tick"),
    Kind("weight", ("tick_plastic_weights",), 0.0, 1e-12,
         "dimensionless, 0-1; one Oja step of eta 3e-4 is 1e8 times more"),
    Kind("rate", ("tick_rates",), 1e-6, 1e-6,
         "Hz, float32 (ulp 6e-8 relative); a changed rate code moves rates by >= 1e-3"),
    Kind("command", ("tick_left", "tick_right", "tick_left_cmd", "tick_right_cmd"), 0.0, 1e-9,
         "wheel speeds; a moved motor spike changes them by a whole step"),
    Kind("sensor", ("imu_*", "lidar_*", "camera_*", "tick_front_range", "tick_tilt", "tick_vibration_peak",
                    "tick_red_fraction", "tick_red_bearing"), 1e-9, 1e-9,
         "ranges (m), accelerations (m/s^2), fractions, bearings (rad) of the same world"),
    Kind("map", ("*",), 1e-9, 1e-12,
         "rate maps, grid and place fields, profiles: pure numpy of the same inputs"),
)
# summary values and the floats of events (times, poses, peaks)
SUMMARY_RTOL, SUMMARY_ATOL = 1e-9, 1e-9


def kind_of(key: str) -> Kind:
    name = key.split("/", 1)[-1]
    for kind in KINDS:
        if any(fnmatch.fnmatchcase(name, p) for p in kind.patterns):
            return kind
    raise AssertionError("KINDS ends with a catch-all")


def is_discrete(key: str, a: np.ndarray) -> bool:
    return a.dtype.kind in "biuUSO" or key.split("/", 1)[-1] in DISCRETE_FLOAT


class Where:
    """Names a position in a run folder's arrays: the tick and its time, the spike and its
    neuron."""

    def __init__(self, arrays: dict[str, np.ndarray]):
        self.arrays = arrays

    def tick(self, key: str, index) -> str:
        stem = key.split("/", 1)[0]
        i = int(index[0]) if len(index) else 0
        t = self.arrays.get(f"{stem}/tick_t")
        at = f" (t = {float(t[i]):.3f} s)" if t is not None and key.split("/", 1)[-1].startswith("tick_") \
            and i < len(t) else ""
        rest = ""
        if len(index) > 1:
            j = int(index[1])
            labels = {"tick_counts": ("neuron", "neuron_names"), "tick_rates": ("neuron", "neuron_names"),
                      "tick_plastic_weights": ("synapse", "plastic_labels")}.get(key.split("/", 1)[-1])
            names = self.arrays.get(f"{stem}/{labels[1]}") if labels else None
            if names is not None and j < len(names):
                rest = f", {labels[0]} {names[j]}"
            else:
                rest = f", column {','.join(str(int(x)) for x in index[1:])}"
        return f"index {i}{at}{rest}"

    def neuron(self, stem: str, i) -> str:
        names = self.arrays.get(f"{stem}/neuron_names")
        return str(names[int(i)]) if names is not None and 0 <= int(i) < len(names) else f"#{int(i)}"


def compare_spikes(stem: str, ref: dict, got: dict) -> list[str]:
    """The first spike at which two spike trains (``spike_t``, ``spike_i``) differ."""
    rt, ri = ref[f"{stem}/spike_t"], ref[f"{stem}/spike_i"]
    gt, gi = got[f"{stem}/spike_t"], got[f"{stem}/spike_i"]
    kinds = [f"{stem}/{k}: {b.dtype.str} where {a.dtype.str} was recorded"
             for k, a, b in (("spike_t", rt, gt), ("spike_i", ri, gi)) if a.dtype != b.dtype]
    if kinds:
        return kinds
    n = min(len(rt), len(gt))
    bad = np.nonzero((rt[:n] != gt[:n]) | (ri[:n] != gi[:n]))[0]
    if not len(bad) and len(rt) == len(gt):
        return []
    wr, wg = Where(ref), Where(got)
    head = f"{stem}: spikes differ ({len(rt)} recorded, {len(gt)} now)"
    if len(bad):
        k = int(bad[0])
        return [f"{head}; first at spike {k}: recorded {wr.neuron(stem, ri[k])} at {float(rt[k])!r} s, "
                f"now {wg.neuron(stem, gi[k])} at {float(gt[k])!r} s"]
    k = n
    extra, w, side = (gt, gi), wg, "now" if len(gt) > len(rt) else "recorded"
    if len(rt) > len(gt):
        extra, w = (rt, ri), wr
    return [f"{head}; the first {n} agree, then spike {k} only {side}: "
            f"{w.neuron(stem, extra[1][k])} at {float(extra[0][k])!r} s"]


def compare_array(key: str, want: np.ndarray, got: np.ndarray, bitwise: bool, where: Where) -> list[str]:
    if want.dtype != got.dtype or want.shape != got.shape:
        return [f"{key}: {got.dtype.str} {list(got.shape)} where {want.dtype.str} {list(want.shape)} "
                "was recorded"]
    if is_discrete(key, want):
        if want.dtype.kind == "f":
            bad = ~((want == got) | (np.isnan(want) & np.isnan(got)))
        else:
            bad = want != got
        if not bad.any():
            return []
        idx = np.argwhere(bad)[0]
        return [f"{key}: {int(bad.sum())} values differ; first at {where.tick(key, idx)}: "
                f"recorded {want[tuple(idx)].item()!r}, now {got[tuple(idx)].item()!r}"]
    if bitwise:
        if want.tobytes() == got.tobytes():
            return []
        with np.errstate(invalid="ignore"):
            return _not_bitwise(key, want, got, where)
    kind = kind_of(key)
    with np.errstate(invalid="ignore"):
        return _beyond_tolerance(key, want.astype(float), got.astype(float), kind, where)


def _not_bitwise(key: str, want: np.ndarray, got: np.ndarray, where: Where) -> list[str]:
    unsigned = f"u{want.dtype.itemsize}"
    ne = want.view(unsigned) != got.view(unsigned)  # the bits themselves: inf, -0.0 and NaN payloads too
    idx = np.argwhere(ne)
    both = ne & np.isfinite(want) & np.isfinite(got)
    largest = f"{np.max(np.abs(want[both].astype(float) - got[both].astype(float))):.3g}" if both.any() else "n/a"
    return [f"{key}: not bit for bit the same on the recording platform ({len(idx)} values; first at "
            f"{where.tick(key, idx[0])}; largest difference {largest})"]


def _beyond_tolerance(key: str, w: np.ndarray, g: np.ndarray, kind: Kind, where: Where) -> list[str]:
    nan = np.isnan(w) | np.isnan(g)
    bad = (np.isnan(w) != np.isnan(g)) | (~nan & (np.abs(g - w) > kind.atol + kind.rtol * np.abs(w)))
    inf = np.isinf(w) | np.isinf(g)
    bad |= inf & (w != g)
    if not bad.any():
        return []
    idx = np.argwhere(bad)[0]
    finite = ~nan & ~inf
    largest = float(np.max(np.abs(g - w)[finite])) if finite.any() else float("nan")
    return [f"{key}: {int(bad.sum())} values beyond the {kind.name} tolerance (rtol {kind.rtol:g}, atol "
            f"{kind.atol:g}); first at {where.tick(key, idx)}: recorded {w[tuple(idx)].item()!r}, now "
            f"{g[tuple(idx)].item()!r}; largest difference {largest:.3g}"]


def compare_values(path: str, want, got, bitwise: bool) -> list[tuple[str, str]]:
    """Summary and event values, as ``(kind, message)`` with kind ``"discrete"`` or
    ``"float"``: integers, booleans, strings, None and infinities exactly; finite floats bit
    for bit on the recording platform, else within ``SUMMARY_RTOL``/``SUMMARY_ATOL``; NaN
    equals NaN (JSON keeps NaN as written); a key or an item that appears on one side
    only is a discrete difference."""
    if isinstance(want, dict) and isinstance(got, dict):
        out = []
        if want.keys() != got.keys():
            out.append(("discrete", f"{path}: keys differ: {sorted(set(want) ^ set(got))}"))
        for k in sorted(want.keys() & got.keys()):
            out += compare_values(f"{path}.{k}" if path else k, want[k], got[k], bitwise)
        return out
    if isinstance(want, list) and isinstance(got, list):
        if len(want) != len(got):
            return [("discrete", f"{path}: {len(got)} items where {len(want)} were recorded")]
        out = []
        for k, (a, b) in enumerate(zip(want, got)):
            out += compare_values(f"{path}[{k}]", a, b, bitwise)
        return out
    msg = f"{path}: recorded {want!r}, now {got!r}"
    floats = all(isinstance(v, float) for v in (want, got))
    if not floats:
        return [] if type(want) is type(got) and want == got else [("discrete", msg)]
    if math.isnan(want) and math.isnan(got):
        return []
    if math.isinf(want) or math.isinf(got) or math.isnan(want) or math.isnan(got):
        return [] if want == got else [("float", msg)]
    if want == got or (not bitwise and abs(got - want) <= SUMMARY_ATOL + SUMMARY_RTOL * abs(want)):
        return []
    return [("float", msg + ("" if bitwise else f" (beyond rtol {SUMMARY_RTOL:g}, atol {SUMMARY_ATOL:g})"))]


def float_leaves(obj, path: str = ""):
    """``(dotted path, value)`` of every float in a summary or an event list."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from float_leaves(v, f"{path}.{k}" if path else k)
    elif isinstance(obj, list):
        for k, v in enumerate(obj):
            yield from float_leaves(v, f"{path}[{k}]")
    elif isinstance(obj, float):
        yield path, obj


def float_moves(ref_arrays: dict, got_arrays: dict) -> dict[str, tuple[float, float, int]]:
    """How far every float array that is not bit for bit the same moved: ``key ->
    (largest |difference|, largest relative difference, values that differ)`` over the
    values finite on both sides (discrete arrays, and arrays of another shape, are
    :func:`compare_run_tagged`'s)."""
    out = {}
    for key in sorted(set(ref_arrays) & set(got_arrays)):
        w, g = ref_arrays[key], got_arrays[key]
        if is_discrete(key, w) or w.shape != g.shape or w.tobytes() == g.tobytes():
            continue
        w, g = w.astype(float), g.astype(float)
        ok = np.isfinite(w) & np.isfinite(g)
        d = np.abs(g[ok] - w[ok])
        moved = d > 0
        rel = d[moved] / np.maximum(np.abs(w[ok][moved]), 1e-300)
        out[key] = (float(d.max()) if d.size else 0.0, float(rel.max()) if rel.size else 0.0, int(moved.sum()))
    return out


def value_moves(ref: dict | list, got: dict | list) -> list[tuple[str, float, float]]:
    """``(path, |difference|, relative difference)`` of every finite float of a summary or
    an event list that moved."""
    a, b = dict(float_leaves(ref)), dict(float_leaves(got))
    return [(k, abs(b[k] - v), abs(b[k] - v) / max(abs(v), 1e-300)) for k, v in a.items()
            if k in b and math.isfinite(v) and math.isfinite(b[k]) and b[k] != v]


def compare_run_tagged(ref: dict, ref_arrays: dict, got: dict, got_arrays: dict,
                       bitwise: bool) -> list[tuple[str, str]]:
    """Every difference between a recorded case and this run as ``(kind, message)``,
    ``kind`` ``"discrete"`` (spikes, counts, flags, names, events, the summary's integers
    and strings, a changed dtype, shape or set of arrays) or ``"float"``; discrete ones
    first: spike trains, then the other arrays, the events and the summary."""
    out: list[tuple[str, str]] = []
    missing, extra = sorted(set(ref["arrays"]) - set(got["arrays"])), sorted(set(got["arrays"]) - set(ref["arrays"]))
    if missing or extra:
        out.append(("discrete", f"arrays missing: {missing}; arrays not recorded: {extra}"))
    where = Where(got_arrays)
    stems = sorted({k.split("/", 1)[0] for k in ref_arrays if k.endswith("/spike_t")})
    for stem in stems:
        if f"{stem}/spike_i" in got_arrays and f"{stem}/spike_t" in got_arrays:
            out += [("discrete", m) for m in compare_spikes(stem, ref_arrays, got_arrays)]
    discrete, floats = [], []
    for key in sorted(set(ref["arrays"]) & set(got["arrays"])):
        if key.rsplit("/", 1)[-1] in ("spike_t", "spike_i") and key.split("/", 1)[0] in stems:
            continue  # compare_spikes
        want = ref_arrays.get(key)
        if want is None:  # only a digest was recorded (seed 3, never run by the test): the digest decides
            if ref["arrays"][key] != got["arrays"][key]:
                discrete.append(f"{key}: digest differs ({ref['arrays'][key]} recorded, {got['arrays'][key]} now)")
            continue
        new = got_arrays[key]
        msgs = compare_array(key, want, new, bitwise, where)
        layout = want.dtype != new.dtype or want.shape != new.shape
        (discrete if layout or is_discrete(key, want) else floats).extend(msgs)
    events = compare_values("events", ref["events"], got["events"], bitwise)
    summary = compare_values("summary", ref["summary"], got["summary"], bitwise)
    out += [("discrete", m) for m in discrete]
    out += [t for t in events if t[0] == "discrete"] + [t for t in summary if t[0] == "discrete"]
    out += [("float", m) for m in floats]
    out += [t for t in events if t[0] == "float"] + [t for t in summary if t[0] == "float"]
    return out


def compare_run(ref: dict, ref_arrays: dict, got: dict, got_arrays: dict, bitwise: bool) -> list[str]:
    """The messages of :func:`compare_run_tagged`, discrete differences first."""
    return [m for _, m in compare_run_tagged(ref, ref_arrays, got, got_arrays, bitwise)]
