"""The Brian2 backend: the circuit spec as one explicit ``brian2.Network`` (runtime mode).

The only module of the package that imports brian2.  One ``Network.run()`` per phase, the
loop's tick a ``NetworkOperation`` on the control clock: a ``run()`` per tick would cost
70-120 ms of set-up each and make the loop slower than real time.  Brian2's preferences
are process-wide; the backend sets the code-generation target only while it builds or
runs and restores the previous value afterwards, and it changes no random state (the
circuit draws no random numbers).


All neurons live in one ``NeuronGroup`` and all synapses in one ``Synapses`` object (each
object costs a fixed overhead per time step, whatever its size), indexed by the spec's
names.  Inputs are written through raw arrays (:meth:`BrianCircuit.drive`), never through
unit-checked attribute writes, because the tick writes them 20 times per simulated
second.

Schedule within a step: state update, threshold, reset, synaptic effects (``on_pre``
before ``on_post``).  The reset is moved before the synapses (Brian2's default puts it
after them, so a jump arriving in the step its target fires would be wiped); a zero
``delay_s`` still reaches the target one step after the presynaptic spike (it is added
after the target's state update and threshold).  Refractoriness holds ``v`` (no leak, no
threshold) for ``refractory_s`` after a spike, and jumps arriving then are dropped
(``v`` is ``unless refractory``, so Brian2 adds a jump only onto a neuron that is not).
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from typing import Callable

import brian2 as b2
import numpy as np

from ..model.circuit import CircuitSpec
from . import SpikeTrains

LIF_EQUATIONS = """
dv/dt = (v_rest - v + I) / tau_m : 1 (unless refractory)
I : 1
tau_m : second (constant)
t_ref : second (constant)
v_rest : 1 (constant)
v_th : 1 (constant)
v_reset : 1 (constant)
nspk : 1
"""

SYNAPSE_MODEL = """
w : 1
plastic : 1 (constant)
eta : 1 (constant)
w_min : 1 (constant)
w_max : 1 (constant)
taux : second (constant)
tauy : second (constant)
learning : 1 (shared)
dx/dt = -x / taux : 1 (event-driven)
dy/dt = -y / tauy : 1 (event-driven)
"""
# Oja in spike form (snn_rat.model.oja): on a post spike, before its own trace increment
OJA_ON_POST = """
w = w + learning * plastic * (clip(w + eta * (x - y * w), w_min, w_max) - w)
y += 1
"""
ON_PRE_TRACE = "x += 1"
# the error-driven rule (snn_rat.model.error_rule), in a circuit that has one: each such
# synapse keeps the trace r of its teacher's spikes, decayed lazily from its last spike
# (tr), and updates its weight at each pre spike after the jump it delivers
ERROR_VARIABLES = """
err : 1 (constant)
gain : 1 (constant)
r : 1
tr : second
taur : second (constant)
decay : 1 (constant)
"""
ERROR_ON_PRE = """
w = w + learning * err * (clip(w + eta * (gain * r * exp(-(t - tr) / taur) - y - decay * w), w_min, w_max) - w)
"""
TEACHER_ON_PRE = """
r_post = r_post * exp(-(t - tr_post) / taur_post) + 1
tr_post = t
"""


@contextmanager
def _codegen(target: str, own_interrupts: bool = False):
    """Brian2's code-generation target for the duration of the block, then the old one.

    ``own_interrupts``: Brian2's SIGINT handler passes Ctrl-C on to the handler installed
    before it instead of quietly ending ``Network.run`` early (the run's signal policy,
    :mod:`snn_rat.core.signals`, decides)."""
    old = b2.prefs.codegen.target, b2.prefs.core.stop_on_keyboard_interrupt
    b2.prefs.codegen.target = target
    if own_interrupts:
        b2.prefs.core.stop_on_keyboard_interrupt = False
    try:
        yield
    finally:
        b2.prefs.codegen.target, b2.prefs.core.stop_on_keyboard_interrupt = old


def build_fingerprint() -> dict:
    """What decides the bits of Brian2's generated code on this machine: its version, the
    Cython version, and the C++ compiler and flags from its preferences
    (``codegen.cpp.extra_compile_args_gcc``: ``-march=native -ffast-math`` by default, so
    the code is built for this CPU; set by a ``brian_preferences`` file in the working
    directory or ``~/.brian/user_preferences``).  Brian2 keys its cache of compiled modules
    by the code, not by the flags: code built with other flags needs a cache of its own
    (``codegen.runtime.cython.cache_dir``)."""
    try:
        import Cython
        cython = Cython.__version__
    except ImportError:
        cython = None
    flags = list(b2.prefs["codegen.cpp.extra_compile_args_gcc"])
    return {"brian2": b2.__version__, "cython": cython, "extra_compile_args_gcc": flags,
            "CC": os.environ.get("CC"), "CXX": os.environ.get("CXX"), **_compiler(flags)}


def preferences_for_march(march: str, cache_dir) -> str:
    """The text of a ``brian_preferences`` file that builds Brian2's code with
    ``-march=MARCH`` in place of the ``-march`` of its compile flags, into ``cache_dir``
    (a cache of its own: Brian2 keys its cache by the code, not by the flags)."""
    flags = [f for f in b2.prefs["codegen.cpp.extra_compile_args_gcc"] if not f.startswith("-march=")]
    return (f"codegen.cpp.extra_compile_args_gcc = {flags + [f'-march={march}']!r}\n"
            f"codegen.runtime.cython.cache_dir = {str(cache_dir)!r}\n")


def _compiler(flags: list[str]) -> dict:
    """The C++ compiler Python builds extensions with (``sysconfig``'s ``CXX``), its version,
    and the target its ``-march`` flag resolves to on this CPU (``-march=native`` names a
    different target for another CPU or compiler)."""
    import shlex
    import subprocess
    import sysconfig

    cxx = (os.environ.get("CXX") or sysconfig.get_config_var("CXX") or "c++")
    exe = shlex.split(cxx)[0]
    out = {"compiler": None, "march": None}
    try:
        out["compiler"] = subprocess.run([exe, "--version"], capture_output=True, text=True,
                                         timeout=20).stdout.splitlines()[0]
        march = [f for f in flags if f.startswith("-march=")]
        res = subprocess.run([exe, *march, "-Q", "--help=target"], capture_output=True, text=True, timeout=20)
        for line in res.stdout.splitlines():
            if line.strip().startswith("-march="):
                out["march"] = line.split()[-1]
                break
    except (OSError, IndexError, subprocess.SubprocessError):
        pass
    return out


class Brian2Backend:
    """Owns the Brian2 network of a :class:`~snn_rat.model.circuit.CircuitSpec` (the
    :class:`~snn_rat.backends.Backend` protocol).

    ``tick_period_s`` fixes the clock of the tick's ``NetworkOperation``; the function it
    calls is the one handed to :meth:`run`.
    """

    def __init__(self, spec: CircuitSpec, *, dt_s: float | None = None, tick_period_s: float = 0.05,
                 codegen: str = "cython"):
        self.codegen = codegen
        with _codegen(codegen):
            self._build(spec, dt_s, tick_period_s)

    @classmethod
    def build(cls, spec: CircuitSpec, ctx) -> "Brian2Backend":
        """The backend of a run (:class:`snn_rat.backends.BuildContext`): the circuit's
        spec at the run's time step and control period."""
        return cls(spec, dt_s=ctx.dt_s, tick_period_s=ctx.tick_period_s)

    def _build(self, spec: CircuitSpec, dt_s: float | None, tick_period_s: float) -> None:
        self.spec = spec
        self.names = spec.names
        self.tick_period_s = tick_period_s
        self.dt_s = spec.dt_s if dt_s is None else dt_s
        dt = self.dt_s * b2.second
        n = len(spec.neurons)
        self.index = {name: k for k, name in enumerate(spec.names)}
        self.G = b2.NeuronGroup(n, LIF_EQUATIONS, threshold="v > v_th", reset="v = v_reset\nnspk += 1",
                                refractory="t_ref", method="exact", dt=dt, name="neurons")
        # reset right after the threshold, before this step's synaptic effects (Brian2's
        # default puts resets after synapses); with t_ref > 0 a jump arriving in the step a
        # neuron fires is dropped (it is refractory), with t_ref = 0 it counts towards the next spike
        self.G.resetter["spike"].when = "thresholds"
        self.G.resetter["spike"].order = 1
        lif = [nrn.lif(spec.lif) for nrn in spec.neurons]
        self.G.tau_m = np.array([p.tau_m_s for p in lif]) * b2.second
        self.G.t_ref = np.array([p.refractory_s for p in lif]) * b2.second
        self.G.v_rest = np.array([p.v_rest for p in lif])
        self.G.v_th = np.array([p.v_threshold for p in lif])
        self.G.v_reset = np.array([p.v_reset for p in lif])
        self.G.v = self.G.v_rest

        errors = [p.rule == "error" for p in spec.plastic]
        model, on_pre = SYNAPSE_MODEL, f"v_post += w\n{ON_PRE_TRACE}"
        if any(errors):   # the Oja-only circuits keep the code they always had
            model, on_pre = model + ERROR_VARIABLES, on_pre + ERROR_ON_PRE
        self.S = b2.Synapses(self.G, self.G, model, on_pre=on_pre, on_post=OJA_ON_POST, dt=dt, name="synapses")
        pre = np.array([self.index[s.pre] for s in spec.synapses], dtype=int)
        post = np.array([self.index[s.post] for s in spec.synapses], dtype=int)
        self.S.connect(i=pre, j=post)
        # Brian2 may order synapses differently from the spec: map spec order -> synapse index
        si, sj = np.asarray(self.S.i[:]), np.asarray(self.S.j[:])
        self.syn_index = np.array([int(np.flatnonzero((si == a) & (sj == b))[0]) for a, b in zip(pre, post)])
        self.S.delay[self.syn_index] = np.array([s.delay_s for s in spec.synapses]) * b2.second
        self.S.w_min = -np.inf
        self.S.w_max = np.inf
        self.S.taux = 1 * b2.second
        self.S.tauy = 1 * b2.second
        self.plastic = spec.plastic_indices()
        teachers = self._set_rules(spec, dt, any(errors))
        self._plastic_k = self.syn_index[self.plastic] if self.plastic else np.zeros(0, dtype=int)
        self.spikes = b2.SpikeMonitor(self.G, name="spikes")
        self._tick: Callable[[float], None] | None = None
        self.op = b2.NetworkOperation(self._on_tick, dt=tick_period_s * b2.second, when="start", name="tick")
        self.net = b2.Network(self.G, self.S, *teachers, self.spikes, self.op)
        # raw views: writes to these arrays reach the simulation without unit checks
        self._I = self.G.variables["I"].get_value()
        self._nspk = self.G.variables["nspk"].get_value()
        self._w = self.S.variables["w"].get_value()
        self.reset(weights=None, learning=False)

    def _set_rules(self, spec: CircuitSpec, dt, errors: bool) -> list:
        """Each plastic synapse's rule and constants; for error-rule synapses, the
        ``Synapses`` object that carries their teachers' spikes to their traces (returned
        in a list, empty when there is none)."""
        if errors:
            self.S.taur = 1 * b2.second   # a finite decay for every synapse (only the error rule's use it)
        teach: list[tuple[int, int]] = []   # (teacher neuron, synapse) of each error-rule synapse
        for p, i in zip(spec.plastic, self.plastic):
            k = int(self.syn_index[i])
            if p.rule == "error":
                self.S.err[k] = 1
                self.S.gain[k] = p.gain
                self.S.taur[k] = p.tau_teacher_s * b2.second
                self.S.decay[k] = p.decay
                teach.append((self.index[p.teacher], k))
            else:
                self.S.plastic[k] = 1
            self.S.eta[k] = p.eta
            self.S.w_min[k] = p.w_min
            self.S.w_max[k] = p.w_max
            self.S.taux[k] = p.tau_pre_s * b2.second
            self.S.tauy[k] = p.tau_post_s * b2.second
        if not teach:
            return []
        # the teacher's spike reaches its synapses' traces before their pre spikes of the same step
        self.T = b2.Synapses(self.G, self.S, on_pre=TEACHER_ON_PRE, dt=dt, name="teachers")
        self.T.connect(i=np.array([a for a, _ in teach]), j=np.array([k for _, k in teach]))
        self.T.pre.order = -2
        return [self.T]

    def _on_tick(self) -> None:
        if self._tick is not None:
            self._tick(self.t)

    # ------------------------------------------------------------------ state

    def reset(self, weights: np.ndarray | None = None, learning: bool = False) -> None:
        """Membrane at rest, traces and counters at zero, drives off; ``weights`` in spec
        order (the circuit file's by default)."""
        self.G.v = self.G.v_rest
        self._I[:] = 0.0
        self._nspk[:] = 0.0
        self.S.x = 0
        self.S.y = 0
        if "r" in self.S.variables:
            self.S.r = 0
        w = np.array([s.weight for s in self.spec.synapses]) if weights is None else np.asarray(weights, float)
        self._w[self.syn_index] = w
        self.S.learning = 1.0 if learning else 0.0

    def set_drives(self, values: np.ndarray) -> None:
        """Set every neuron's drive ``I`` (raw write, spec order)."""
        self._I[:] = values

    def take_spike_counts(self) -> np.ndarray:
        """Spikes of each neuron since the last call (and reset the counters)."""
        out = self._nspk.copy()
        self._nspk[:] = 0.0
        return out

    def weights(self) -> np.ndarray:
        """Current synaptic weights in spec order."""
        return self._w[self.syn_index].copy()

    def plastic_weights(self) -> np.ndarray:
        """Weights of the ``[[plastic]]`` synapses, in that order."""
        return self._w[self._plastic_k]

    def snapshot(self) -> dict[str, np.ndarray]:
        """Membranes, drives, traces and weights (spec order), copied."""
        x = np.asarray(self.S.variables["x"].get_value())
        y = np.asarray(self.S.variables["y"].get_value())
        return {"t_s": np.array(self.t), "v": np.asarray(self.G.variables["v"].get_value()).copy(),
                "I": self._I.copy(), "weights": self.weights(),
                "pre_trace": x[self.syn_index].copy(), "post_trace": y[self.syn_index].copy()}

    def stop(self) -> None:
        """End the current :meth:`run` after the time step under way (call from the tick)."""
        self._stop_requested = True
        self.net.stop()

    @property
    def t(self) -> float:
        return float(self.net.t / b2.second)

    def run(self, duration_s: float, tick: Callable[[float], None] | None = None,
            tick_period_s: float | None = None) -> SpikeTrains:
        """One ``Network.run`` of ``duration_s``, calling ``tick(t_s)`` at the start of
        every control period; returns the spikes it produced (also kept in
        :attr:`last_spikes`, which holds the spikes so far if the run is interrupted).

        :meth:`stop` (called from the tick) ends the run after the current time step; a
        run that ends early for any other reason raises :class:`KeyboardInterrupt`."""
        if tick_period_s is not None and abs(tick_period_s - self.tick_period_s) > 1e-12:
            raise ValueError(f"this backend ticks every {self.tick_period_s} s (got {tick_period_s})")
        n0 = self.spikes.num_spikes
        t0 = self.t
        self._tick = tick
        self._stop_requested = False
        try:
            with _codegen(self.codegen, own_interrupts=True):
                self.net.run(duration_s * b2.second)
            short = self.t < t0 + duration_s - 0.5 * self.dt_s
            if short and not self._stop_requested:
                b2.Network._globally_stopped = False
                raise KeyboardInterrupt("brian2 ended the run early")
        finally:
            self._tick = None
            i = np.asarray(self.spikes.i[n0:], dtype=int)
            t = np.asarray(self.spikes.t[n0:] / b2.second) - t0
            self.last_spikes = SpikeTrains(i=i, t=t)
        return self.last_spikes
