"""Run the exported circuit in Lava's Loihi 2 simulation (``lava-nc``, fixed-point process
models), learning included.

This module runs inside the Lava side environment (Python 3.10, made by
``python -m snn_rat.backends.lava_env``); the project calls it there through
:func:`snn_rat.backends.lava_env.run_bridge`.  It reads the circuit from its NIR file
(``snn-rat export nir --inputs drives``, or a run folder's ``circuit.nir``), maps it with
:func:`snn_rat.backends.loihi2.map_circuit` (the same mapping the ``loihi2`` preset runs),
and builds::

    RingBuffer (sensor spikes) -> Dense / LearningDense (Loihi2FLearningRule) -> LIF

run with ``Loihi2SimCfg(select_tag="fixed_pt")``: ``PyLifModelBitAcc``,
``PyDenseModelBitAcc`` and ``PyLearningDenseModelBitApproximate``.  A plastic
connection's post neuron feeds its spikes back to its ``LearningDense`` (``s_in_bap``;
several onto one neuron each get them), and its pre side is a ``RingBuffer`` or a ``LIF``
(place cells fed by grid cells) alike.

Usage (in the side environment, the repository on ``PYTHONPATH``)::

    python -m snn_rat.backends.lava_bridge --nir circuit.nir --inputs spikes.npz --out lava.npz

``spikes.npz``: ``i`` (neuron index, the circuit's order), ``t`` (s), ``n_steps``;
``lava.npz``: per LIF neuron ``spikes/<name>`` (steps, Brian2's numbering) and per
plastic connection ``weights/<name>`` (the integer weight after every step).
"""

from __future__ import annotations

import argparse
import time

import numpy as np


_ERROR_LIF: tuple | None = None


def error_lif_classes() -> tuple:
    """``(ErrorLIF, ErrorLIFModel)``: the error rule's post neuron, a ``LearningLIF`` whose
    process model (Lava's ``LIF`` arithmetic, ``PyLifModelBitAcc``) also keeps two 7-bit
    traces and sends them to its ``LearningDense`` each step: ``y2``, its teacher's (the
    third-factor input ``a_third_factor_in``, a ``Dense`` of the teacher's spikes, adds to
    it), and ``y1``, its own (sent before its own spike of the step is added); and, when
    its rules have a decay term, a constant ``y3`` (``LifProcess.y3``).  Lava 0.10's
    own ``PyLearningLIFModelFixed`` reads no third factor and sends no trace (its ``run_spk``
    is ``LIF``'s), so the neuron's trace program is this model; the decays are those of
    Lava's traces (``floor(q)`` plus 1 when the draw is below ``q``'s fraction), with
    ``numpy.random.default_rng(rng_seed + 4)`` for ``y1`` and ``+ 5`` for ``y2``, one draw at
    construction and one per trace per step (:meth:`snn_rat.backends.loihi2.Engine._neuron_traces`)."""
    global _ERROR_LIF
    if _ERROR_LIF is None:
        from lava.proc.lif.process import LearningLIF

        class ErrorLIF(LearningLIF):
            """A ``LearningLIF`` sending its own trace (y1) and its teacher's (y2)."""

            def __init__(self, *, y1_tau: int, y2_tau: int, trace_seed: int, y3_value: int = 0, **kwargs):
                super().__init__(y1_tau=y1_tau, y2_tau=y2_tau, trace_seed=trace_seed, y3_value=y3_value,
                                 **kwargs)

        _ERROR_LIF = (ErrorLIF, _error_lif_model(ErrorLIF))
    return _ERROR_LIF


def _error_lif_model(ErrorLIF):
    """The process model of :func:`error_lif_classes`' ``ErrorLIF``."""
    from lava.magma.core.decorator import implements, requires, tag
    from lava.magma.core.model.py.neuron import LearningNeuronModelFixed
    from lava.magma.core.model.py.ports import PyOutPort
    from lava.magma.core.model.py.type import LavaPyType
    from lava.magma.core.resources import CPU
    from lava.magma.core.sync.protocols.loihi_protocol import LoihiProtocol
    from lava.proc.lif.models import AbstractPyLifModelFixed

    @implements(proc=ErrorLIF, protocol=LoihiProtocol)
    @requires(CPU)
    @tag("fixed_pt")
    class ErrorLIFModel(LearningNeuronModelFixed, AbstractPyLifModelFixed):
        s_out: PyOutPort = LavaPyType(PyOutPort.VEC_DENSE, np.int32, precision=24)
        vth: int = LavaPyType(int, np.int32, precision=17)

        def __init__(self, proc_params):
            super().__init__(proc_params)
            self.effective_vth = 0
            seed = int(proc_params["trace_seed"])
            self._y3 = int(proc_params["y3_value"])    # a constant: the scale of the rule's decay term
            self._decay = [float(np.exp(-1 / np.array([proc_params[k]]))[0]) for k in ("y1_tau", "y2_tau")]
            self._rng = [np.random.default_rng(seed + 4), np.random.default_rng(seed + 5)]
            for g in self._rng:
                g.random()                        # the draw made at construction

        def scale_threshold(self):
            self.effective_vth = np.left_shift(self.vth, self.vth_shift)
            self.isthrscaled = True

        def spiking_activation(self):
            return self.v > self.effective_vth

        def _decayed(self, y: np.ndarray, which: int) -> np.ndarray:
            u = self._rng[which].random()
            q = self._decay[which] * y.astype(np.int64)
            return (np.floor(q) + (u < q % 1)).astype(np.int64)

        def run_spk(self) -> None:
            a_in = self.a_in.recv()
            third = self.a_third_factor_in.recv().astype(np.int64)
            self.scale_bias()
            if not self.isthrscaled:
                self.scale_threshold()
            self.subthr_dynamics(activation_in=a_in)
            spk = self.spiking_activation()
            self.reset_voltage(spike_vector=spk)
            self.s_out.send(spk)
            y1 = self._decayed(self.y1, 0)
            y2 = np.clip(self._decayed(self.y2, 1) + third, 0, 127)
            self.s_out_bap.send(spk)
            self.s_out_y1.send(y1.astype(np.int32))
            self.s_out_y2.send(y2.astype(np.int32))
            if self._y3:
                self.s_out_y3.send(np.full(y2.shape, self._y3, dtype=np.int32))
            self.y1 = np.minimum(y1 + spk.astype(np.int64), 127).astype(np.int32)
            self.y2 = y2.astype(np.int32)

    return ErrorLIFModel


def _lif_processes(circuit, rng_seed: int) -> tuple[dict, dict]:
    """The ``LIF`` processes (an error rule's post neuron: an ``ErrorLIF``), and the
    exceptions for the run configuration."""
    from lava.proc.lif.process import LIF

    lifs, models = {}, {}
    for p in circuit.lifs:
        if p.traces is None:
            lifs[p.name] = LIF(shape=(len(p.neurons),), du=4095, dv=p.dv, vth=p.vth, bias_mant=0, bias_exp=0,
                               name=p.name)
        else:
            error_lif, model = error_lif_classes()
            lifs[p.name] = error_lif(shape=(len(p.neurons),), du=4095, dv=p.dv, vth=p.vth, bias_mant=0,
                                     bias_exp=0, name=p.name, y1_tau=p.traces[0], y2_tau=p.traces[1],
                                     trace_seed=rng_seed, y3_value=p.y3)
            models[lifs[p.name]] = model               # keyed by the process itself
    return lifs, models


def _connection(d, lifs: dict, rng_seed: int):
    """The ``Dense`` / ``LearningDense`` of connection ``d``, its post side connected."""
    from lava.magma.core.learning.learning_rule import Loihi2FLearningRule, Loihi3FLearningRule
    from lava.proc.dense.process import Dense, LearningDense
    from lava.utils.weightutils import SignMode

    post = lifs[d.post]
    if d.rule is None:
        conn = Dense(weights=d.weights.astype(float), weight_exp=d.weight_exp, num_weight_bits=8,
                     sign_mode=SignMode.EXCITATORY, name=d.name)
        conn.a_out.connect(post.a_third_factor_in if d.port == "third" else post.a_in)
        return conn
    r = d.rule
    if r.kind == "error":
        rule = Loihi3FLearningRule(dw=r.dw, t_epoch=1, rng_seed=rng_seed)
    else:
        rule = Loihi2FLearningRule(dw=r.dw, x1_impulse=1, x1_tau=r.x_tau, y1_impulse=1, y1_tau=r.y_tau,
                                   t_epoch=1, rng_seed=rng_seed)
    conn = LearningDense(weights=d.weights.astype(float), weight_exp=d.weight_exp, num_weight_bits=8,
                         sign_mode=SignMode.EXCITATORY, learning_rule=rule, name=d.name)
    if r.kind == "error":
        post.s_out_y1.connect(conn.s_in_y1)
        post.s_out_y2.connect(conn.s_in_y2)
        if r.c_mant:
            post.s_out_y3.connect(conn.s_in_y3)
    else:
        post.s_out.connect(conn.s_in_bap)
    conn.a_out.connect(post.a_in)
    return conn


def run_lava(circuit, rasters: dict, rng_seed: int = 0) -> dict:
    """Build the Lava network of ``circuit`` (:class:`~snn_rat.backends.loihi2.Loihi2Circuit`)
    and run it on ``rasters`` (:func:`~snn_rat.backends.loihi2.input_raster`); returns what
    :func:`snn_rat.backends.loihi2.replay` returns, from Lava."""
    from lava.magma.core.run_conditions import RunSteps
    from lava.magma.core.run_configs import Loihi2SimCfg
    from lava.proc.io.source import RingBuffer
    from lava.proc.monitor.process import Monitor

    n_steps = next(iter(rasters.values())).shape[1]
    sources = {name: RingBuffer(data=rasters[name].astype(float)) for name in circuit.sources}
    lifs, models = _lif_processes(circuit, rng_seed)
    out_port = {**{k: s.s_out for k, s in sources.items()}, **{k: p.s_out for k, p in lifs.items()}}
    learners = {}
    for d in circuit.denses:
        conn = _connection(d, lifs, rng_seed)
        if d.rule is not None:
            learners[d.name] = conn
        out_port[d.pre].connect(conn.s_in)
    spike_mon = {}
    for name, p in lifs.items():
        m = Monitor()
        m.probe(p.s_out, n_steps)
        spike_mon[name] = m
    weight_mon = {}
    for name, conn in learners.items():
        m = Monitor()
        m.probe(conn.weights, n_steps)
        weight_mon[name] = m
    anchor = next(iter(lifs.values()))
    anchor.run(condition=RunSteps(num_steps=n_steps),
               run_cfg=Loihi2SimCfg(select_tag="fixed_pt", exception_proc_model_map=models or None))
    try:
        spikes = {}
        for p in circuit.lifs:
            data = np.asarray(spike_mon[p.name].get_data()[p.name]["s_out"]).reshape(n_steps, -1)
            for j, nm in enumerate(p.neurons):
                # Lava's time steps start at 1; step T is Brian2's T - 1
                spikes[nm] = np.flatnonzero(data[:, j] > 0).astype(np.int64)
        weights = {}
        for name, m in weight_mon.items():
            d = next(x for x in circuit.denses if x.name == name)
            weights[name] = np.rint(np.asarray(m.get_data()[name]["weights"])).astype(np.int64).reshape(
                (n_steps,) + d.weights.shape)
    finally:
        anchor.stop()
    return {"spikes": spikes, "weights": weights}


def main(argv=None) -> int:
    from .fixed_point import parse_nir, read_graph
    from .loihi2 import input_raster, map_circuit

    ap = argparse.ArgumentParser(prog="python -m snn_rat.backends.lava_bridge", description=__doc__.split("\n\n")[0])
    ap.add_argument("--nir", required=True, help="the circuit's NIR file (inputs = drives)")
    ap.add_argument("--inputs", required=True, help="npz with i, t (s) and n_steps: the sensor neurons' spikes")
    ap.add_argument("--out", required=True, help="npz to write")
    ap.add_argument("--seed", type=int, default=0, help="the learning rule's rng_seed")
    args = ap.parse_args(argv)
    circuit = map_circuit(parse_nir(read_graph(args.nir)))
    with np.load(args.inputs) as f:
        rasters = input_raster(circuit, f["i"], f["t"], int(f["n_steps"]))
    t0 = time.perf_counter()
    res = run_lava(circuit, rasters, rng_seed=args.seed)
    wall = time.perf_counter() - t0
    arrays = {f"spikes/{k}": v for k, v in res["spikes"].items()}
    arrays.update({f"weights/{k}": v for k, v in res["weights"].items()})
    from importlib.metadata import version

    np.savez_compressed(args.out, wall_s=np.array(wall), lava_version=np.array(version("lava-nc")),
                        **arrays)
    print(f"lava: {int(next(iter(rasters.values())).shape[1])} steps in {wall:.1f} s -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
