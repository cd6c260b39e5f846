"""Make ``lava_golden.nir`` and ``lava_golden.npz``: the default circuit, a stress input
(grid spikes, colour bursts, one of them a spike every step so the pre trace saturates at
127, bumps) and what Lava's own fixed-point simulation makes of it.
``tests/test_loihi2.py`` holds the ``loihi2`` preset to it without Lava.

Run (with the Lava side environment, ``python -m snn_rat.backends.lava_env``):
``python tests/reference/make_lava_golden.py``.
"""

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def stress_input(names, n_steps=8000, seed=7):
    rng = np.random.default_rng(seed)
    ii, tt = [], []
    for k in range(10):
        s = np.flatnonzero(rng.random(n_steps) < 0.04)
        ii += [names.index(f"grid_{k}")] * s.size
        tt += list(s)
    col, vib = names.index("color"), names.index("vibration")
    for b in range(0, n_steps - 1000, 1000):
        period = 1 if b == 3000 else 10                  # one burst of a spike every step
        c = np.arange(b + 200, b + 600, period)
        ii += [col] * c.size
        tt += list(c)
        v = np.arange(b + 560, b + 600, 5)
        ii += [vib] * v.size
        tt += list(v)
    return np.array(ii), np.array(tt) * 1e-3, n_steps


def main():
    from snn_rat.backends.lava_env import run_bridge
    from snn_rat.export.nir import roundtrip
    from snn_rat.model.circuit import load_circuit

    spec = load_circuit("associative")
    nir_path = HERE / "lava_golden.nir"
    roundtrip(spec, nir_path)
    i, t, n = stress_input(list(spec.names))
    res = run_bridge(nir_path, i, t, n, seed=3)
    arrays = {f"spikes/{k}": v for k, v in res["spikes"].items()}
    arrays.update({f"weights/{k}": v for k, v in res["weights"].items()})
    np.savez_compressed(HERE / "lava_golden.npz", i=i, t=t, n_steps=n, seed=3,
                        lava_version=np.array(res["lava_version"]), **arrays)
    print({k: v.size for k, v in res["spikes"].items()}, {k: (v.min(), v.max()) for k, v in res["weights"].items()})


if __name__ == "__main__":
    main()
