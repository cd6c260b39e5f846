"""Run ``XyloSim`` on a Xylo specification and an input raster (run inside the Xylo side
environment by :func:`snn_rat.backends.xylo_env.run_bridge`; imports only numpy and
Rockpool).

``python -m snn_rat.backends.xylo_bridge --inputs IN.npz --out OUT.npz``: ``IN.npz`` holds
``raster`` ``(n_steps, n_in)`` and ``spec/KEY`` for each keyword of
``XyloSim.from_specification`` (``rockpool.devices.xylo.syns61201``, the Xylo Audio 2 core);
``OUT.npz`` gets ``hidden`` (the hidden neurons' spikes, ``(n_steps, n_hidden)``), ``out``
(the readout neurons'), ``wall_s`` and ``rockpool_version``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m snn_rat.backends.xylo_bridge")
    ap.add_argument("--inputs", required=True)
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    import rockpool
    from rockpool.devices.xylo.syns61201 import XyloSim

    with np.load(args.inputs) as f:
        raster = f["raster"]
        spec = {k[5:]: f[k] for k in f.files if k.startswith("spec/")}
    for key in ("weight_shift_in", "weight_shift_rec", "weight_shift_out"):
        spec[key] = int(spec[key])
    spec["dt"] = float(spec["dt"])
    t0 = time.perf_counter()
    sim = XyloSim.from_specification(**spec, output_mode="Spike")
    out, _, rec = sim.evolve(raster.astype(np.int64), record=True)
    wall = time.perf_counter() - t0
    np.savez(args.out, hidden=np.asarray(rec["Spikes"], np.int64), out=np.asarray(out, np.int64), wall_s=wall,
             rockpool_version=str(rockpool.__version__))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
