"""The ``fixed_point`` backend: the circuit in a neuromorphic chip's integer arithmetic,
built from its NIR file, learning included.

The backend reads the circuit from a NIR graph (:func:`snn_rat.export.nir.roundtrip`
writes one and reads it back with ``nir.read``; ``snn-rat export nir --inputs drives``
writes the same file): every neuron a ``LIF``, every synapse group a ``Linear``, the Oja
rule of each plastic synapse from ``metadata["plasticity"]``.  It then steps integer state
at the circuit's ``dt``, in the form of Loihi's compartments and learning engine
(Davies et al. 2018, IEEE Micro 38(1); Lava's ``PyLifModelBitAcc`` and
``Loihi2FLearningRule``).  Every width is a key of :class:`FixedPointFormat`.

Membrane (``membrane_bits``, signed, saturating).  ``v`` is held in units of
``S = 2^(membrane_bits - 1 - membrane_headroom_bits)`` per unit of the circuit's ``v``
(threshold 1 -> ``S``; room for ``2^membrane_headroom_bits`` thresholds either way: above
the threshold a neuron fires whatever the excess, so an excitatory circuit needs little).
Each step, in Lava's order::

    v <- sign(v) * ((|v| * (2^D - dv)) >> D) + u + b        (not refractory)
    spike if v > theta;  then v <- v_reset

and for ``R = round(t_ref / dt)`` steps after a spike the neuron is refractory as Brian2's
``(unless refractory)`` makes it: ``v`` is held for the first ``R - 1`` of them (no decay, no
bias, no threshold), and every input that reaches it in those ``R`` steps (spikes emitted
from its own spike's step on) is dropped, as Brian2 drops the jumps onto a refractory
neuron.

with ``D = decay_bits`` (12 on Loihi), ``dv = floor(2^D (1 - exp(-dt / tau_m)))``, ``u`` the
sum of the integer weights of the spikes emitted in the step before (one step per hop, as
Brian2 delivers them), and the bias ``b = round((v_rest + I) S dv / 2^D)`` from the drive
``I`` (so the integer neuron settles where the float one does, ``v = v_rest + I``).

Weights (``weight_bits``).  Each NIR ``Linear`` is a synapse group with one shared
power-of-two exponent ``e >= 0``: a synapse stores the mantissa ``m`` with
``|m| <= 2^weight_bits - 1`` when the group is excitatory only (``w >= 0`` and, for a plastic
synapse, ``w_min >= 0``: Loihi's excitatory sign mode) and ``2^(weight_bits - 1) - 1``
otherwise, and adds ``m 2^e`` to ``u`` of its target.  Lava's order adds the input after the
decay, where Brian2 adds the jump ``w`` before the next step's decay, so the stored value is
the jump decayed once, ``m 2^e = round(w beta' S)`` with ``beta' = (2^D - dv) / 2^D`` of the
target; :meth:`FixedPointBackend.weights` reports ``w = m 2^e / (beta' S)``.  The exponent
of a fixed group is the smallest that holds its largest weight; that of a plastic synapse
the smallest that holds ``max(|w_min|, |w_max|)``, so learning never outgrows it.

Traces (``trace_bits``, unsigned, saturating at ``2^trace_bits - 1``).  A pre trace ``X``
and a post trace ``Y`` per plastic synapse, each spike adding the impulse
``i = floor((2^trace_bits - 1) / trace_max_spikes)`` (``x = X / i`` in spikes), decayed
each step by ``X <- (X (2^D - dx) + r) >> D``, ``dx = round(2^D (1 - exp(-dt / tau)))``,
with ``r = 2^(D-1)`` (``rounding = "nearest"``) or ``r`` uniform in ``[0, 2^D)`` from a
seeded stream (``"stochastic"``, as Loihi decays its traces).

Learning (the Oja rule as a sum of products, as the learning engines evaluate it).  At a
post spike, after the pre trace took this step's pre spike and before the post trace
takes its own (the spike form of :mod:`snn_rat.model.oja`)::

    dm = A X - B Y m,    A = beta' eta S / (2^e i_x),    B = eta / i_y

with ``A`` and ``B`` held as ``coefficient_bits``-bit mantissas times powers of two; the
sum is formed exactly in a wide accumulator and shifted back to the weight's LSB with the
same ``rounding``: to nearest, or stochastically (add a uniform random number below the
LSB, then truncate), so that an update of a fraction of one weight step is kept with that
probability.  Then ``m <- clip(m + dm, m_min, m_max)`` from ``w_min``, ``w_max``.

Same seed, same integers: the only randomness is the backend's own stream.

With ``preset = "loihi2"``, :func:`snn_rat.backends.make_backend` builds the ``loihi2``
backend (:class:`snn_rat.backends.loihi2.Loihi2Backend`) instead: the
circuit in the arithmetic of Lava's fixed-point process models (Loihi 2), whose widths are
fixed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..model.nir_meta import decode_metadata
from . import SpikeTrains

ROUNDINGS = ("nearest", "stochastic")
PRESETS = ("custom", "loihi2")
MEMBRANE_ROUNDINGS = ("truncate", "nearest")
MAX_TAU_ERROR = 0.1  # a decay whose quantised time constant is further off than this is refused


@dataclass(frozen=True)
class FixedPointFormat:
    """Bit widths and rounding of the integer circuit (the experiment's ``[fixed_point]``
    table).  ``trace_max_spikes``: the trace value (in spikes, ``x`` of the spike form)
    that the trace's range is sized for."""

    weight_bits: int = 4     # the smallest format of docs/PORTING.md's porting table that still learns
    trace_bits: int = 7
    membrane_bits: int = 24
    decay_bits: int = 12
    coefficient_bits: int = 8
    rounding: str = "stochastic"
    trace_max_spikes: float = 64.0
    membrane_headroom_bits: int = 2
    membrane_rounding: str = "truncate"
    #: "custom": the widths above; "loihi2": Lava's fixed-point process models, whose
    #: widths are fixed (snn_rat.backends.loihi2; leave the other keys at their defaults)
    preset: str = "custom"

    def validate(self, check) -> None:
        check.that(self.preset in PRESETS, "preset", f"must be one of {PRESETS} (got {self.preset!r})")
        if self.preset == "loihi2":
            for key in ("weight_bits", "trace_bits", "membrane_bits", "decay_bits", "coefficient_bits", "rounding",
                        "trace_max_spikes", "membrane_headroom_bits", "membrane_rounding"):
                default = getattr(FixedPointFormat, key)
                check.that(getattr(self, key) == default, key,
                           f"is not used with preset 'loihi2', whose widths are Lava's (8-bit weights, 7-bit "
                           f"traces, 24-bit membrane, 12-bit decays, stochastic rounding): remove the key "
                           f"(got {getattr(self, key)!r})")
        for key, lo, hi in (("weight_bits", 2, 16), ("trace_bits", 2, 16), ("membrane_bits", 12, 32),
                            ("decay_bits", 4, 24), ("coefficient_bits", 2, 16)):
            value = getattr(self, key)
            check.that(isinstance(value, int) and not isinstance(value, bool) and lo <= value <= hi, key,
                       f"must be a whole number from {lo} to {hi} (got {value!r})")
        check.that(self.rounding in ROUNDINGS, "rounding", f"must be one of {ROUNDINGS} (got {self.rounding!r})")
        check.that(self.membrane_rounding in MEMBRANE_ROUNDINGS, "membrane_rounding",
                   f"must be one of {MEMBRANE_ROUNDINGS} (got {self.membrane_rounding!r})")
        check.positive(self, "trace_max_spikes")
        if isinstance(self.trace_bits, int) and 2 <= self.trace_bits <= 16:
            check.that(self.trace_max_spikes <= (1 << self.trace_bits) - 1, "trace_max_spikes",
                       f"must be at most 2^trace_bits - 1 = {(1 << self.trace_bits) - 1} (one unit per spike; "
                       f"got {self.trace_max_spikes})")
        check.that(isinstance(self.membrane_headroom_bits, int) and
                   1 <= self.membrane_headroom_bits <= self.membrane_bits - 8, "membrane_headroom_bits",
                   f"must be a whole number from 1 to membrane_bits - 8 (got {self.membrane_headroom_bits!r})")

    def label(self) -> str:
        if self.preset == "loihi2":
            return "loihi2 (Lava's fixed-point models: w8/x7/v24, stochastic)"
        return (f"w{self.weight_bits}/x{self.trace_bits}/v{self.membrane_bits} {self.rounding}")


#: the format that follows Brian2's float arithmetic closely (the reference for the
#: others): 16-bit weights and traces, a 24-bit membrane, 20-bit decays and coefficients
WIDE = FixedPointFormat(weight_bits=16, trace_bits=16, membrane_bits=24, decay_bits=20, coefficient_bits=16)


# --------------------------------------------------------------------------- the NIR file


@dataclass(frozen=True)
class NirCircuit:
    """The circuit as read from a NIR graph: per neuron (spec order) its LIF parameters,
    per synapse (spec order) its ends, group (the ``Linear`` node) and jump weight, and the
    plastic synapses' rules."""

    names: tuple[str, ...]
    dt_s: float
    tau_s: np.ndarray
    v_leak: np.ndarray
    v_threshold: np.ndarray
    v_reset: np.ndarray
    refractory_s: np.ndarray
    pre: np.ndarray
    post: np.ndarray
    group: tuple[str, ...]
    weights: np.ndarray
    plastic: tuple[dict, ...]      # each: synapse index k, eta, tau_pre_s, tau_post_s, w_min, w_max


def read_graph(graph):
    """``graph`` itself, or the NIR graph read (``nir.read``) from a file path."""
    if isinstance(graph, (str, Path)):
        import nir

        return nir.read(str(graph))
    return graph


def parse_nir(graph) -> NirCircuit:
    """The circuit of an exported NIR graph (``layout = "populations"``, ``inputs =
    "drives"``: every neuron a ``LIF`` node).  Weights come from the ``Linear`` nodes,
    ``w = r W / tau_post``; a clear error when the graph is not such an export."""
    import nir

    meta = decode_metadata(graph.metadata)
    if meta.get("generator") != "snn-rat" or meta.get("layout") != "populations" or meta.get("inputs") != "drives":
        raise ValueError("the fixed_point backend runs the whole circuit, sensor neurons included: it needs the "
                         "NIR export with every neuron a LIF node (snn-rat export nir --inputs drives; got layout "
                         f"{meta.get('layout')!r}, inputs {meta.get('inputs')!r}, generator {meta.get('generator')!r})")
    pops = meta["populations"]
    channels = meta["channels"]
    names = tuple(meta.get("neurons") or [n for ns in pops.values() for n in ns])
    pop_of = {n: k for k, ns in pops.items() for n in ns}
    n = len(names)
    arr = {key: np.zeros(n) for key in ("tau", "r", "v_leak", "v_threshold", "v_reset")}
    seen = set()
    for node_name, node in graph.nodes.items():
        if isinstance(node, nir.LIF):
            for j, name in enumerate(channels[node_name]):
                i = names.index(name)
                seen.add(name)
                for key in arr:
                    arr[key][i] = float(np.asarray(getattr(node, key)).reshape(-1)[j])
    missing = [nm for nm in names if nm not in seen]
    if missing:
        raise ValueError(f"NIR graph: no LIF node holds neurons {missing}")
    refractory = meta["refractory_s"]
    plastic_rules = {(r["pre"], r["post"]): r for r in meta.get("plasticity", [])}
    delays = np.asarray(meta.get("delays_s", np.zeros(len(meta["synapses"]))), dtype=float).reshape(-1)
    pre, post, group, weights, plastic = [], [], [], [], []
    for k, (a, b) in enumerate(meta["synapses"]):
        if delays.size and delays[k] > 0:
            raise ValueError(f"synapse {a}->{b}: delay_s = {delays[k]} s; the fixed_point backend delivers every "
                             f"spike one step after it is emitted (delay_s = 0)")
        rule = plastic_rules.get((a, b))
        node_name = rule["node"] if rule else f"{pop_of[a]}_to_{pop_of[b]}"
        node = graph.nodes.get(node_name)
        if not isinstance(node, nir.Linear):
            raise ValueError(f"NIR graph: synapse {a}->{b} should be in a Linear node {node_name!r}")
        col, row = channels[pop_of[a]].index(a), channels[pop_of[b]].index(b)
        j = names.index(b)
        pre.append(names.index(a))
        post.append(j)
        group.append(node_name)
        weights.append(float(np.asarray(node.weight)[row, col]) * arr["r"][j] / arr["tau"][j])
        if rule:
            plastic.append({"k": k, "eta": float(rule["eta"]), "tau_pre_s": float(rule["tau_pre_s"]),
                            "tau_post_s": float(rule["tau_post_s"]), "w_min": float(rule["w_min"]),
                            "w_max": float(rule["w_max"])})
    pairs = list(zip(pre, post))
    if len(set(pairs)) != len(pairs):
        raise ValueError("NIR graph: two synapses join the same pair of neurons; their weights cannot be told apart")
    return NirCircuit(names=names, dt_s=float(meta["dt_s"]), tau_s=arr["tau"], v_leak=arr["v_leak"],
                      v_threshold=arr["v_threshold"], v_reset=arr["v_reset"],
                      refractory_s=np.array([float(refractory[nm]) for nm in names]),
                      pre=np.array(pre, dtype=int), post=np.array(post, dtype=int), group=tuple(group),
                      weights=np.array(weights), plastic=tuple(plastic))


# --------------------------------------------------------------------------- integer helpers


def decay_steps(tau_s: float, dt_s: float, bits: int, what: str, floor: bool = False) -> int:
    """``dv = round(2^bits (1 - exp(-dt / tau)))`` (``floor``: rounded down, so that the
    integer decay is never faster than the float one); refuses a time constant the decay
    cannot represent within :data:`MAX_TAU_ERROR`."""
    one = 1 << bits
    exact = one * (1.0 - math.exp(-dt_s / tau_s))
    d = int(math.floor(exact) if floor else round(exact))
    d = min(max(d, 0), one)
    tau_q = math.inf if d == 0 else (math.inf if d == one else -dt_s / math.log(1.0 - d / one))
    if not abs(tau_q - tau_s) <= MAX_TAU_ERROR * tau_s and d < one:
        raise ValueError(f"{what}: tau = {tau_s:g} s is {tau_s / dt_s:g} steps of dt = {dt_s:g} s; a "
                         f"{bits}-bit decay makes it {tau_q:g} s; raise fixed_point.decay_bits")
    return d


def coefficient(value: float, bits: int) -> tuple[int, int]:
    """``value`` as ``mantissa * 2^shift`` with a ``bits``-bit mantissa (``value > 0``)."""
    if value <= 0:
        return 0, 0
    shift = math.floor(math.log2(value)) - (bits - 1)
    mant = int(round(value / 2.0 ** shift))
    if mant >= 1 << bits:
        mant >>= 1
        shift += 1
    return mant, shift


def shift_round(num: int, k: int, rounding: str, rng) -> int:
    """``num / 2^k`` to an integer: to nearest (half up), or stochastically."""
    if k <= 0:
        return num << -k
    r = (1 << (k - 1)) if rounding == "nearest" else int(rng.integers(0, 1 << k))
    return (num + r) >> k


# --------------------------------------------------------------------------- the backend


class FixedPointBackend:
    """The :class:`~snn_rat.backends.Backend` protocol over the integer circuit of a NIR
    graph (see the module).  ``graph``: a ``nir.NIRGraph`` or the path of a NIR file;
    ``spec`` (optional) must name the same neurons; ``seed`` seeds the rounding stream."""

    def __init__(self, spec=None, *, graph=None, dt_s: float | None = None, tick_period_s: float = 0.05,
                 fmt: FixedPointFormat | None = None, seed: int = 0):
        from ..core import seeding

        if graph is None:
            raise ValueError("the fixed_point backend is built from the circuit's NIR graph: pass graph= (a "
                             "nir.NIRGraph or a NIR file; snn_rat.export.nir.roundtrip(spec) writes and reads one)")
        self.circuit = c = parse_nir(read_graph(graph))
        if spec is not None and tuple(spec.names) != c.names:
            raise ValueError(f"the NIR graph's neurons {c.names} are not the circuit's {tuple(spec.names)}")
        self.fmt = fmt or FixedPointFormat()
        self.names = c.names
        self.dt_s = c.dt_s if dt_s is None else float(dt_s)
        self.tick_period_s = tick_period_s
        self._seed, self._seeding = seed, seeding
        f = self.fmt
        dt = self.dt_s
        self.D = f.decay_bits
        one = 1 << self.D
        self.S = 1 << (f.membrane_bits - 1 - f.membrane_headroom_bits)
        self.v_max = (1 << (f.membrane_bits - 1)) - 1
        dv = [decay_steps(t, dt, self.D, f"neuron {nm}", floor=True) for t, nm in zip(c.tau_s, c.names)]
        self._a = [one - d for d in dv]                       # v <- v * a >> D
        self._beta = np.array(self._a, dtype=float) / one     # beta' of each neuron
        self._bias_scale = self.S * np.array(dv, dtype=float) / one
        self._theta = [int(round(x * self.S)) for x in c.v_threshold]
        self._v_reset = [int(round(x * self.S)) for x in c.v_reset]
        self._v_rest = [int(round(x * self.S)) for x in c.v_leak]
        self._refractory = [max(int(round(r / dt)), 0) for r in c.refractory_s]   # R, in steps
        # chip units per unit of jump weight, per synapse: beta' of the target times S
        self._scale = self._beta[c.post] * self.S
        self._groups: dict[str, list[int]] = {}
        for k, g in enumerate(c.group):
            self._groups.setdefault(g, []).append(k)
        self._plastic_k = [p["k"] for p in c.plastic]
        plastic_of = {p["k"]: p for p in c.plastic}
        self._signed = {g: any(c.weights[k] < 0 or (k in plastic_of and plastic_of[k]["w_min"] < 0) for k in ks)
                        for g, ks in self._groups.items()}
        for p in c.plastic:
            if not (math.isfinite(p["w_min"]) and math.isfinite(p["w_max"])):
                raise ValueError(f"plastic synapse {c.names[c.pre[p['k']]]}->{c.names[c.post[p['k']]]}: the "
                                 f"fixed_point backend needs finite w_min and w_max (they fix the weight's exponent)")
        tb = f.trace_bits
        self._trace_max = (1 << tb) - 1
        self._impulse = max(1, int(self._trace_max // f.trace_max_spikes))
        self._trace_a = []
        for p in c.plastic:
            pre, post = c.names[c.pre[p["k"]]], c.names[c.post[p["k"]]]
            ax = one - decay_steps(p["tau_pre_s"], dt, self.D, f"pre trace of {pre}->{post}")
            ay = one - decay_steps(p["tau_post_s"], dt, self.D, f"post trace of {pre}->{post}")
            self._trace_a.append((ax, ay))
        self.t_step = 0
        self.last_spikes = SpikeTrains(i=np.zeros(0, dtype=int), t=np.zeros(0))
        self.reset()

    # ------------------------------------------------------------------ state

    def _mantissa_range(self, group: str) -> tuple[int, int]:
        bits = self.fmt.weight_bits
        if self._signed[group]:
            top = (1 << (bits - 1)) - 1
            return -top, top
        return 0, (1 << bits) - 1

    def reset(self, weights: np.ndarray | None = None, learning: bool = False) -> None:
        """Membranes at rest, traces and counters at zero, drives off; ``weights`` (spec
        order, the NIR file's by default) quantised to each group's format."""
        c = self.circuit
        w = c.weights if weights is None else np.asarray(weights, dtype=float)
        if w.shape != c.weights.shape:
            raise ValueError(f"weights must have one value per synapse ({c.weights.size}), got {w.shape}")
        if not np.all(np.isfinite(w)):
            raise ValueError(f"weights must be finite (got {w.tolist()})")
        for g, ks in self._groups.items():
            bad = [k for k in ks if w[k] < 0 and not self._signed[g]]
            if bad:
                raise ValueError(f"synapse group {g!r} is excitatory only in the NIR file (unsigned mantissas); "
                                 f"it cannot hold the negative weight {w[bad[0]]} of synapse "
                                 f"{c.names[c.pre[bad[0]]]}->{c.names[c.post[bad[0]]]}")
        # the rounding stream restarts at every reset, so a phase's draws do not depend on
        # how many the phases before it made
        self._resets = getattr(self, "_resets", -1) + 1
        self._rng = self._seeding.rng(self._seed, f"fixed_point/rounding/{self._resets}")
        n = len(c.names)
        self._m = [0] * len(w)
        self._e = [0] * len(w)
        plastic = {p["k"]: p for p in c.plastic}
        for g, ks in self._groups.items():
            lo, hi = self._mantissa_range(g)
            tops = [max(abs(plastic[k]["w_min"]), abs(plastic[k]["w_max"])) if k in plastic else abs(w[k])
                    for k in ks]
            top = max(t * self._scale[k] for t, k in zip(tops, ks))
            e = max(0, math.ceil(math.log2(top / hi))) if top > 0 else 0
            for k in ks:
                self._m[k] = int(min(max(round(w[k] * self._scale[k] / 2.0 ** e), lo), hi))
                self._e[k] = e
        # out[i]: (target, synapse) of every synapse leaving neuron i
        self._out = [[] for _ in range(n)]
        for k, (i, j) in enumerate(zip(c.pre, c.post)):
            self._out[int(i)].append((int(j), k))
        self._w_int = [m << e for m, e in zip(self._m, self._e)]
        self._v = list(self._v_rest)
        self._ref = [0] * n
        self._u = [0] * n          # inputs for the next step (spikes of this one)
        self._bias = [int(round(x * s)) for x, s in zip(c.v_leak, self._bias_scale)]
        self._drive = np.zeros(n)
        self._counts = [0] * n
        self.learning = bool(learning)
        self._X = [0] * len(c.plastic)
        self._Y = [0] * len(c.plastic)
        self._coef = []
        for p, k in zip(c.plastic, self._plastic_k):
            j = int(c.post[k])
            lo, hi = self._mantissa_range(c.group[k])
            step = 2.0 ** self._e[k] / self._scale[k]   # one mantissa step in w
            a_m, a_s = coefficient(self._beta[j] * p["eta"] * self.S / (2.0 ** self._e[k] * self._impulse),
                                   self.fmt.coefficient_bits)
            b_m, b_s = coefficient(p["eta"] / self._impulse, self.fmt.coefficient_bits)
            shift = max(0, -a_s, -b_s)
            if shift > 62:
                raise ValueError(f"plastic synapse {k}: the learning rule's coefficients need a {shift}-bit "
                                 f"accumulator; raise fixed_point.coefficient_bits or eta")
            self._coef.append({"a": a_m << (a_s + shift), "b": b_m << (b_s + shift), "shift": shift,
                               "lo": max(lo, math.ceil(p["w_min"] / step - 1e-9)),
                               "hi": min(hi, math.floor(p["w_max"] / step + 1e-9)),
                               "pre": int(c.pre[k]), "post": j, "k": k})
            self._m[k] = min(max(self._m[k], self._coef[-1]["lo"]), self._coef[-1]["hi"])
            self._w_int[k] = self._m[k] << self._e[k]

    def set_drives(self, values: np.ndarray) -> None:
        """Every neuron's drive ``I`` (spec order), as the integer bias ``b``."""
        values = np.asarray(values, dtype=float)
        self._drive = values.copy()
        self._bias = np.rint((values + self.circuit.v_leak) * self._bias_scale).astype(np.int64).tolist()

    def take_spike_counts(self) -> np.ndarray:
        """Spikes of each neuron since the last call (and reset the counters)."""
        out = np.array(self._counts, dtype=float)
        self._counts = [0] * len(self._counts)
        return out

    def _weight(self, k: int) -> float:
        return self._w_int[k] / self._scale[k]

    def weights(self) -> np.ndarray:
        """Every synapse's weight in spec order, as the circuit's jump ``w`` (from ``m 2^e``)."""
        return np.array([self._weight(k) for k in range(len(self._w_int))])

    def plastic_weights(self) -> np.ndarray:
        return np.array([self._weight(k) for k in self._plastic_k])

    def integer_state(self) -> dict[str, np.ndarray]:
        """The raw integers: membranes, mantissas, exponents, traces."""
        return {"v": np.array(self._v, dtype=np.int64), "mantissa": np.array(self._m, dtype=np.int64),
                "exponent": np.array(self._e, dtype=np.int64), "pre_trace": np.array(self._X, dtype=np.int64),
                "post_trace": np.array(self._Y, dtype=np.int64), "bias": np.array(self._bias, dtype=np.int64)}

    def snapshot(self) -> dict[str, np.ndarray]:
        """Membranes, drives, traces and weights (spec order) in the circuit's units."""
        n_syn = len(self._w_int)
        x, y = np.zeros(n_syn), np.zeros(n_syn)
        for q, k in enumerate(self._plastic_k):
            x[k], y[k] = self._X[q] / self._impulse, self._Y[q] / self._impulse
        return {"t_s": np.array(self.t), "v": np.array(self._v, dtype=float) / self.S, "I": self._drive.copy(),
                "weights": self.weights(), "pre_trace": x, "post_trace": y}

    def stop(self) -> None:
        """End the current :meth:`run` after the time step under way (call from the tick)."""
        self._stop_requested = True

    @property
    def t(self) -> float:
        return self.t_step * self.dt_s

    # ------------------------------------------------------------------ simulation

    def run(self, duration_s: float, tick: Callable[[float], None] | None = None,
            tick_period_s: float | None = None) -> SpikeTrains:
        """Simulate ``duration_s``, calling ``tick(t_s)`` at the start of every control
        period; returns the spikes (also :attr:`last_spikes`, kept if the run is cut)."""
        if tick_period_s is not None and abs(tick_period_s - self.tick_period_s) > 1e-12:
            raise ValueError(f"this backend ticks every {self.tick_period_s} s (got {tick_period_s})")
        n_steps = int(round(duration_s / self.dt_s))
        per = int(round(self.tick_period_s / self.dt_s))
        step0 = self.t_step
        self._stop_requested = False
        steps: list[int] = []
        idx: list[int] = []
        try:
            s = 0
            while s < n_steps:
                if tick is not None and s % per == 0:
                    tick(self.t)
                chunk = 1 if self._stop_requested else min(per - s % per, n_steps - s)
                self._steps(chunk, steps, idx)
                s += chunk
                if self._stop_requested:
                    break
        finally:
            self.last_spikes = SpikeTrains(i=np.array(idx, dtype=int),
                                           t=(np.array(steps, dtype=float) - step0) * self.dt_s)
        return self.last_spikes

    def _steps(self, n_steps: int, spike_steps: list, spike_idx: list) -> None:
        """``n_steps`` steps of the integer circuit at constant drives."""
        D = self.D
        v, ref, u, bias = self._v, self._ref, self._u, self._bias
        a, theta, v_reset, refractory = self._a, self._theta, self._v_reset, self._refractory
        out, w_int, counts = self._out, self._w_int, self._counts
        v_max, v_min = self.v_max, -self.v_max
        n = len(v)
        rng_list = None
        learn = self.learning and self._coef
        if learn and self.fmt.rounding == "stochastic":
            rng_list = self._rng.integers(0, 1 << D, size=(n_steps, 2 * len(self._coef))).tolist()
        half = 1 << (D - 1)
        r_v = half if self.fmt.membrane_rounding == "nearest" else 0
        step = self.t_step
        try:
            for s in range(n_steps):
                fired = None
                for i in range(n):
                    r = ref[i]
                    if r > 1:       # held: no decay, no bias, no threshold, inputs dropped
                        ref[i] = r - 1
                        continue
                    q = v[i] * a[i]
                    x = ((q + r_v) >> D if q >= 0 else -((r_v - q) >> D)) + bias[i]
                    if r:           # the last refractory step: it integrates, but drops inputs
                        ref[i] = 0
                    else:
                        x += u[i]
                    if x > v_max:
                        x = v_max
                    elif x < v_min:
                        x = v_min
                    if x > theta[i]:
                        x = v_reset[i]
                        ref[i] = refractory[i]
                        if fired is None:
                            fired = [i]
                        else:
                            fired.append(i)
                    v[i] = x
                u = [0] * n
                if fired is not None:
                    for i in fired:
                        counts[i] += 1
                        spike_steps.append(step)
                        spike_idx.append(i)
                        for j, k in out[i]:
                            u[j] += w_int[k]
                if learn:
                    self._learn(fired, rng_list[s] if rng_list is not None else None, half)
                step += 1
        finally:  # an interrupt between steps leaves a consistent state
            self._u = u
            self.t_step = step

    def _learn(self, fired, rand, half) -> None:
        """One step of the learning engine: trace decay, impulses, the Oja update at post
        spikes (before the post trace's own impulse)."""
        D = self.D
        X, Y = self._X, self._Y
        tmax, imp = self._trace_max, self._impulse
        for q, co in enumerate(self._coef):
            ax, ay = self._trace_a[q]
            rx, ry = (half, half) if rand is None else (rand[2 * q], rand[2 * q + 1])
            X[q] = (X[q] * ax + rx) >> D
            Y[q] = (Y[q] * ay + ry) >> D
            if fired is not None:
                if co["pre"] in fired:
                    X[q] = min(X[q] + imp, tmax)
                if co["post"] in fired:
                    k = co["k"]
                    dm = shift_round(co["a"] * X[q] - co["b"] * Y[q] * self._m[k], co["shift"],
                                     self.fmt.rounding, self._rng)
                    if dm:
                        m = min(max(self._m[k] + dm, co["lo"]), co["hi"])
                        self._m[k] = m
                        self._w_int[k] = m << self._e[k]
                    Y[q] = min(Y[q] + imp, tmax)
