"""What Brian2's 50 steps per control tick cost, and whether fewer Brian2 objects make them cheaper.

Run: ``python benchmarks/brian2_objects.py [--ticks 2000] [--repeats 5] [--circuit NAME]
[--codegen cython] [--out FILE.md]``.

With Brian2 the network sets the closed loop's pace.  For the default experiment's circuit
(``experiments/associative_learning.toml``; ``--circuit NAME`` for another of ``circuits/``)
at its time step and control period, two networks of the same dynamics:

- **A, the project's backend** (:class:`~snn_rat.backends.brian2.Brian2Backend`): one
  ``NeuronGroup``, one ``Synapses`` (and one for the teachers of error-rule synapses), a
  ``SpikeMonitor`` and the tick's ``NetworkOperation``;
- **B, one object per population and per projection**: a ``NeuronGroup`` and a
  ``SpikeMonitor`` per population, a ``Synapses`` per (pre, post) population pair (and per
  (teacher population, projection)), with the backend's equation strings and its
  threshold, reset, refractoriness and pathway code (read off A's objects), its schedule
  (reset before the synapses, teachers first) and one ``NetworkOperation``.

Each timed run resets the state with plasticity on and runs ``--ticks`` ticks (2000: 100 s
simulated) in one ``Network.run``; the tick reads the spike counts and writes the drives
of the input neurons (those no synapse projects onto) from a table drawn once from
``numpy.random.default_rng(0)``: each neuron silent or at 5-60 Hz, a pattern held for 4
ticks.  A and B alternate, A B A B, ``--repeats`` runs each after a short warm-up run each
(B's first ever compiles some 30 Cython modules, about 2 min: Brian2's generated code names
its objects), and should give the same spikes per neuron and weights (printed).  Printed: the
objects, ms per tick (min / median / max), the ratio B / A, real-time factors (control
period / tick time), then one run of each under ``Network.run(profile=True)``: ms per tick
of each code object, the run's one-off set-up (a zero-length run) and the rest of Brian2's
Python loop.  The code-generation target is set while building and running only, as the
backend does; no global random state.  A measurement, not a test: it asserts nothing.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import brian2 as b2
import numpy as np

from snn_rat.backends import SpikeTrains
from snn_rat.backends.brian2 import (ERROR_VARIABLES, SYNAPSE_MODEL, TEACHER_ON_PRE, LIF_EQUATIONS,
                                     Brian2Backend, _codegen)
from snn_rat.experiment import load_experiment
from snn_rat.interface.coding import drive
from snn_rat.model.circuit import load_circuit

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import Tee, check_new, write_markdown  # noqa: E402

say = Tee()


class PerPopulation:
    """The backend's network rebuilt as one Brian2 object per population and per projection."""

    def __init__(self, a: Brian2Backend, codegen: str):
        with _codegen(codegen):
            self._build(a, a.spec, codegen)

    def _build(self, a: Brian2Backend, spec, codegen: str) -> None:
        self.spec, self.n, self.codegen, dt = spec, len(spec.neurons), codegen, a.dt_s * b2.second
        self.pops = {p: np.array(ix) for p, ix in spec.populations().items()}
        where = {k: (p, j) for p, ix in self.pops.items() for j, k in enumerate(ix)}
        lif = [nrn.lif(spec.lif) for nrn in spec.neurons]
        self.G, self.mon = {}, {}
        for p, ix in self.pops.items():
            G = b2.NeuronGroup(len(ix), LIF_EQUATIONS, threshold=a.G.events["spike"],
                               reset=a.G.event_codes["spike"], refractory=a.G._refractory,
                               method=a.G.method_choice, dt=dt, name=f"neurons_{p}")
            G.resetter["spike"].when, G.resetter["spike"].order = "thresholds", 1
            for var, key, unit in (("tau_m", "tau_m_s", b2.second), ("t_ref", "refractory_s", b2.second),
                                   ("v_rest", "v_rest", 1), ("v_th", "v_threshold", 1), ("v_reset", "v_reset", 1)):
                setattr(G, var, np.array([getattr(lif[k], key) for k in ix]) * unit)
            self.G[p], self.mon[p] = G, b2.SpikeMonitor(G, name=f"spikes_{p}")
        # projections named in order of their first presynaptic neuron, so that Brian2
        # (which orders objects of one slot by name) adds jumps onto a neuron in A's order
        proj: dict[tuple[str, str], list[int]] = {}
        for i, s in enumerate(spec.synapses):
            proj.setdefault((where[a.index[s.pre]][0], where[a.index[s.post]][0]), []).append(i)
        order = sorted(proj, key=lambda pq: min(a.index[spec.synapses[i].pre] for i in proj[pq]))
        model = SYNAPSE_MODEL + (ERROR_VARIABLES if "r" in a.S.variables else "")
        self.S, self.at = {}, {}   # projection -> Synapses; spec synapse -> (projection, index)
        for m, pq in enumerate(order):
            S = b2.Synapses(self.G[pq[0]], self.G[pq[1]], model, on_pre=a.S.pre.code, on_post=a.S.post.code,
                            dt=dt, name=f"syn{m:02d}_{pq[0]}_{pq[1]}")
            pre = np.array([where[a.index[spec.synapses[i].pre]][1] for i in proj[pq]])
            post = np.array([where[a.index[spec.synapses[i].post]][1] for i in proj[pq]])
            S.connect(i=pre, j=post)
            si, sj = np.asarray(S.i[:]), np.asarray(S.j[:])
            for i, u, v in zip(proj[pq], pre, post):
                self.at[i] = (pq, int(np.flatnonzero((si == u) & (sj == v))[0]))
                S.delay[self.at[i][1]] = spec.synapses[i].delay_s * b2.second
            S.w_min, S.w_max, S.taux, S.tauy = -np.inf, np.inf, 1 * b2.second, 1 * b2.second
            if "r" in S.variables:
                S.taur = 1 * b2.second
            self.S[pq] = S
        teach: dict[tuple, list[tuple[int, int]]] = {}
        for p, i in zip(spec.plastic, spec.plastic_indices()):
            pq, k = self.at[i]
            S = self.S[pq]
            if p.rule == "error":
                S.err[k], S.gain[k], S.taur[k] = 1, p.gain, p.tau_teacher_s * b2.second
                tp, tj = where[a.index[p.teacher]]
                teach.setdefault((tp, pq), []).append((tj, k))
            else:
                S.plastic[k] = 1
            S.eta[k], S.w_min[k], S.w_max[k] = p.eta, p.w_min, p.w_max
            S.taux[k], S.tauy[k] = p.tau_pre_s * b2.second, p.tau_post_s * b2.second
        self.T = []
        for m, ((tp, pq), pairs) in enumerate(teach.items()):
            T = b2.Synapses(self.G[tp], self.S[pq], on_pre=TEACHER_ON_PRE, dt=dt, name=f"teachers{m:02d}")
            T.connect(i=np.array([u for u, _ in pairs]), j=np.array([k for _, k in pairs]))
            T.pre.order = -2
            self.T.append(T)
        self._tick = None
        self.op = b2.NetworkOperation(lambda: self._tick and self._tick(self.net.t_), dt=a.tick_period_s * b2.second,
                                      when="start", name="tick_pp")
        self.net = b2.Network(*self.G.values(), *self.S.values(), *self.T, *self.mon.values(), self.op)
        self._I = {p: G.variables["I"].get_value() for p, G in self.G.items()}
        self._nspk = {p: G.variables["nspk"].get_value() for p, G in self.G.items()}

    def reset(self, weights=None, learning: bool = False) -> None:
        """As :meth:`Brian2Backend.reset` (``weights`` in spec order, the file's by default)."""
        for p, G in self.G.items():
            G.v = G.v_rest
            self._I[p][:], self._nspk[p][:] = 0.0, 0.0
        for S in self.S.values():
            S.x, S.y = 0, 0
            if "r" in S.variables:
                S.r = 0
            S.learning = 1.0 if learning else 0.0
        w = [s.weight for s in self.spec.synapses] if weights is None else weights
        for i, (pq, k) in self.at.items():
            self.S[pq].variables["w"].get_value()[k] = w[i]

    def set_drives(self, values: np.ndarray) -> None:
        for p, ix in self.pops.items():
            self._I[p][:] = values[ix]

    def take_spike_counts(self) -> np.ndarray:
        out = np.empty(self.n)
        for p, ix in self.pops.items():
            out[ix], self._nspk[p][:] = self._nspk[p], 0.0
        return out

    def weights(self) -> np.ndarray:
        return np.array([self.S[pq].variables["w"].get_value()[k] for pq, k in (self.at[i] for i in sorted(self.at))])

    def run(self, duration_s: float, tick=None) -> SpikeTrains:
        """One ``Network.run``; its spikes (neurons in spec order, times from the run's start)."""
        n0, t0 = {p: m.num_spikes for p, m in self.mon.items()}, self.net.t_
        self._tick = tick
        with _codegen(self.codegen, own_interrupts=True):
            self.net.run(duration_s * b2.second)
        i = np.concatenate([self.pops[p][np.asarray(m.i[n0[p]:], dtype=int)] for p, m in self.mon.items()])
        t = np.concatenate([np.asarray(m.t[n0[p]:] / b2.second) - t0 for p, m in self.mon.items()])
        return SpikeTrains(i=i, t=t)


def drive_table(spec, dt_s: float, ticks: int, hold: int = 4) -> np.ndarray:
    """Each tick's drives (ticks x neurons): every input neuron silent or at 5-60 Hz, each
    pattern held for ``hold`` ticks (200 ms, as a slowly moving robot's sensors)."""
    rng = np.random.default_rng(0)
    inputs = np.array([k for k, nm in enumerate(spec.names) if nm not in spec.driven()])
    m = -(-ticks // hold)
    rates = np.zeros((m, len(spec.neurons)))
    rates[:, inputs] = np.where(rng.random((m, len(inputs))) < 0.6, rng.uniform(5.0, 60.0, (m, len(inputs))), 0.0)
    lif = [nrn.lif(spec.lif) for nrn in spec.neurons]
    par = [np.array([getattr(p, k) for p in lif]) for k in
           ("refractory_s", "tau_m_s", "v_threshold", "v_reset", "v_rest")]
    return np.repeat(np.stack([drive(r, *par, dt_s=dt_s) for r in rates]), hold, axis=0)[:ticks]


def timed(net, table: np.ndarray, period_s: float, profile: bool = False):
    """Reset (plasticity on) and run ``len(table)`` ticks, the tick reading the spike counts
    and writing row k of ``table`` at tick k; (wall s per tick, spikes per neuron, weights)."""
    k = [0]

    def tick(t: float) -> None:
        net.take_spike_counts()
        net.set_drives(table[k[0]])
        k[0] += 1

    net.reset(weights=None, learning=True)
    opts = b2.get_device().build_options   # what Network.run(profile=None) reads
    old = opts.pop("profile", None)
    opts["profile"] = profile
    try:
        t0 = time.perf_counter()
        spikes = net.run(len(table) * period_s, tick)
        wall = time.perf_counter() - t0
    finally:
        del opts["profile"]
        if old is not None:
            opts["profile"] = old
    return wall / len(table), np.bincount(spikes.i, minlength=len(net.spec.neurons)), net.weights()


def setup_s(net, repeats: int = 5) -> float:
    """Wall time of a zero-length run (s): ``Network.run``'s set-up and wind-down, once per run."""
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        net.run(0.0, None)
        out.append(time.perf_counter() - t0)
    return float(np.median(out))


def profile_table(label: str, net, wall_per_tick: float, ticks: int, setup: float) -> None:
    say(f"\n{label}: Brian2's profile of one run (ms per tick; profiling itself adds time.time() calls)")
    info = net.profiling_info
    total = sum(float(t) for _, t in info) / ticks
    for name, t in info:
        say(f"  {name:<44s} {float(t) / ticks * 1e3:7.3f} ms  {100 * float(t) / ticks / wall_per_tick:5.1f} %")
    rest = wall_per_tick - total - setup / ticks
    for name, v in ((f"(set-up of the run, {setup * 1e3:.0f} ms once)", setup / ticks),
                    ("(rest of Network.run: its loop, the clocks)", rest)):
        say(f"  {name:<44s} {v * 1e3:7.3f} ms  {100 * v / wall_per_tick:5.1f} %")
    say(f"  {'total':<44s} {wall_per_tick * 1e3:7.3f} ms")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=2000, help="control ticks per timed run (50 ms each)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--circuit", default=None, help="a circuit of circuits/ (default: the experiment's)")
    ap.add_argument("--codegen", default="cython", help="Brian2 code-generation target (the backend's: cython)")
    ap.add_argument("--out", type=Path, help="also write what is printed to this Markdown file (must not exist)")
    args = ap.parse_args()
    check_new(args.out)
    cfg, _, _, files = load_experiment("associative_learning", resolved=True)
    spec = files.circuit if args.circuit is None else load_circuit(args.circuit)
    period = files.robot.physics.control_period_s
    dt = cfg.dt_s or spec.dt_s
    say(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
          f"Brian2 {b2.__version__}, codegen {args.codegen}")
    a = Brian2Backend(spec, dt_s=dt, tick_period_s=period, codegen=args.codegen)
    b = PerPopulation(a, args.codegen)
    steps = round(period / dt)
    say(f"circuit {spec.name}: {len(spec.neurons)} neurons in {len(b.G)} populations, "
          f"{len(spec.synapses)} synapses in {len(b.S)} projections, {len(spec.plastic)} plastic; "
          f"dt {dt * 1e3:g} ms, {steps} steps per {period * 1e3:g} ms tick")
    for label, net in (("A (backend)", a.net), ("B (per population)", b.net)):
        say(f"  {label:<19s} {len(net.objects):2d} Brian2 objects in its Network, "
              f"{len(net.sorted_objects):2d} run by its loop at every step: "
              + ", ".join(o.name for o in net.sorted_objects))
    table = drive_table(spec, dt, args.ticks)
    warm = [time.perf_counter()]
    for net in (a, b):   # Brian2 generates (and compiles) its code at the first run
        timed(net, table[:10], period)
        warm.append(time.perf_counter())
    say(f"warm-up run of 10 ticks (first code generation): A {warm[1] - warm[0]:.1f} s, B {warm[2] - warm[1]:.1f} s")
    per = {"A": [], "B": []}
    agree, spikes, dw = True, None, 0.0
    for _ in range(args.repeats):
        ta, ca, wa = timed(a, table, period)
        tb, cb, wb = timed(b, table, period)
        per["A"], per["B"] = per["A"] + [ta], per["B"] + [tb]
        if not np.array_equal(ca, cb):
            agree = False
            say(f"  spikes differ: {int(np.abs(ca - cb).sum())} of {int(ca.sum())} "
                  f"(neurons {[spec.names[k] for k in np.flatnonzero(ca != cb)]})")
        spikes, dw = ca, max(dw, float(np.max(np.abs(wa - wb))))
    if not agree:
        say("  (expected only if jumps onto one neuron from several projections in one step are added in\n"
              "   another order: float addition is not associative, and B orders its pathways by name)")
    say(f"\n{args.ticks} ticks ({args.ticks * period:g} s simulated) per run, {args.repeats} runs each, A B A B:")
    for k, v in per.items():
        v = np.array(v)
        say(f"  {k}: {v.min() * 1e3:6.2f} / {np.median(v) * 1e3:6.2f} / {v.max() * 1e3:6.2f} ms per tick "
              f"(min / median / max) -> {period / np.median(v):5.1f}x real time (median), "
              f"{period / v.min():5.1f}x (best); {np.median(v) / steps * 1e6:5.1f} us per step")
    say(f"  B / A (medians): {np.median(per['B']) / np.median(per['A']):.2f}")
    say(f"  same spikes per neuron in every run: {'yes' if agree else 'NO'} "
          f"({int(spikes.sum())} spikes per run: " + ", ".join(f"{nm} {c}" for nm, c in zip(spec.names, spikes))
          + f"); largest weight difference {dw:.3g}")
    for label, net in (("A (backend)", a), ("B (per population)", b)):
        setup = setup_s(net)   # first: a run without profile=True erases the profile
        profile_table(label, net.net, timed(net, table, period, profile=True)[0], args.ticks, setup)
    if args.out is not None:
        write_markdown(args.out, "What Brian2's steps cost, in one object or one per population", say.lines)


if __name__ == "__main__":
    main()
