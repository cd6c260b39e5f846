"""Run ``XyloSim`` on a Xylo specification and an input raster (run inside the Xylo side
environment by :func:`snn_rat.backends.xylo_env.run_bridge`; imports only numpy and
Rockpool).

``python -m snn_rat.backends.xylo_bridge --inputs IN.npz --out OUT.npz``: ``IN.npz`` holds
``raster`` ``(n_steps, n_in)`` and ``spec/KEY`` for each keyword of
``XyloSim.from_specification`` (``rockpool.devices.xylo.syns61201``, the Xylo Audio 2 core);
``OUT.npz`` gets ``hidden`` (the hidden neurons' spikes, ``(n_steps, n_hidden)``), ``out``
(the readout neurons'), ``wall_s`` and ``rockpool_version``.

``python -m snn_rat.backends.xylo_bridge --serve``: a persistent simulator for the closed
loop (:class:`snn_rat.backends.xylo_env.XyloProcess`), on stdin / stdout: a line
``load PATH`` (an npz of ``spec/KEY``) builds a fresh ``XyloSim`` from rest and answers
``ok``; a line ``run N M`` followed by the raster ``(N, M)`` as little-endian int64 bytes
evolves it on from its state and answers a line ``N H`` and the hidden neurons' spike
raster ``(N, H)`` the same way; ``quit`` ends it.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def _spec(f) -> dict:
    spec = {k[5:]: f[k] for k in f.files if k.startswith("spec/")}
    for key in ("weight_shift_in", "weight_shift_rec", "weight_shift_out"):
        spec[key] = int(spec[key])
    spec["dt"] = float(spec["dt"])
    return spec


def serve(stdin, stdout) -> int:
    """The ``--serve`` loop over binary streams ``stdin`` and ``stdout``."""
    from rockpool.devices.xylo.syns61201 import XyloSim

    sim = None
    while True:
        line = stdin.readline().decode().strip()
        if not line or line == "quit":
            return 0
        if line.startswith("load "):
            with np.load(line[5:]) as f:
                sim = XyloSim.from_specification(**_spec(f), output_mode="Spike")
            stdout.write(b"ok\n")
        elif line.startswith("run "):
            n, m = (int(x) for x in line.split()[1:])
            raster = np.frombuffer(stdin.read(8 * n * m), dtype="<i8").reshape(n, m)
            _, _, rec = sim.evolve(raster.astype(np.int64), record=True)
            out = np.ascontiguousarray(np.asarray(rec["Spikes"]), dtype="<i8").reshape(n, -1)
            stdout.write(f"{out.shape[0]} {out.shape[1]}\n".encode() + out.tobytes())
        else:
            raise ValueError(f"unknown command {line!r}")
        stdout.flush()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m snn_rat.backends.xylo_bridge")
    ap.add_argument("--inputs")
    ap.add_argument("--out")
    ap.add_argument("--serve", action="store_true")
    args = ap.parse_args(argv)
    if args.serve:
        import sys

        return serve(sys.stdin.buffer, sys.stdout.buffer)
    import rockpool
    from rockpool.devices.xylo.syns61201 import XyloSim

    with np.load(args.inputs) as f:
        raster = f["raster"]
        spec = _spec(f)
    t0 = time.perf_counter()
    sim = XyloSim.from_specification(**spec, output_mode="Spike")
    out, _, rec = sim.evolve(raster.astype(np.int64), record=True)
    wall = time.perf_counter() - t0
    np.savez(args.out, hidden=np.asarray(rec["Spikes"], np.int64), out=np.asarray(out, np.int64), wall_s=wall,
             rockpool_version=str(rockpool.__version__))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
