"""The Lava side environment, and the comparison of the ``loihi2`` preset with Lava.

Lava (``lava-nc`` 0.10.0) declares ``Requires-Python >=3.10,<3.11``; the project runs on
3.11, so Lava lives in a virtual environment of its own, made by::

    python -m snn_rat.backends.lava_env            # makes .venv-lava (or $SNN_RAT_LAVA_ENV)

from a Python 3.10 interpreter (``$SNN_RAT_PYTHON310``, ``python3.10`` on ``PATH``, or a
pyenv 3.10 install), with ``lava-nc==0.10.0`` and ``nir==1.0.8`` from the package index.
Without a Python 3.10 interpreter it says so and exits 2; the tests that need Lava skip
with that reason.

:func:`run_bridge` runs :mod:`snn_rat.backends.lava_bridge` there on recorded sensor
spikes (:func:`phase_inputs` takes them from a saved phase); ``benchmarks/lava_agreement.py``
puts Lava, the ``loihi2`` preset (:func:`snn_rat.backends.loihi2.replay`) and the recorded
Brian2 run side by side.
"""

from __future__ import annotations

import glob
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from ..core.side_env import PACKAGE_DIR, env_dir, importing_python

LAVA_REQUIREMENTS = ("lava-nc==0.10.0", "nir==1.0.8")


def default_env_dir() -> Path:
    """``$SNN_RAT_LAVA_ENV``, else ``.venv-lava`` in the project checkout (or the current
    directory when the package is installed elsewhere)."""
    return env_dir("SNN_RAT_LAVA_ENV", ".venv-lava")


def find_python310() -> str | None:
    """A Python 3.10 interpreter, or ``None``."""
    cands = [os.environ.get("SNN_RAT_PYTHON310"), shutil.which("python3.10")]
    cands += sorted(glob.glob(os.path.expanduser("~/.pyenv/versions/3.10*/bin/python3.10")), reverse=True)
    cands += ["/usr/bin/python3.10", "/usr/local/bin/python3.10"]
    for c in cands:
        if not c or not os.path.exists(c):
            continue
        try:
            out = subprocess.run([c, "-c", "import sys; print(sys.version_info[:2] == (3, 10))"],
                                 capture_output=True, text=True, timeout=60)
        except (OSError, subprocess.TimeoutExpired):
            continue
        if out.returncode == 0 and out.stdout.strip() == "True":
            return c
    return None


def lava_python(env: Path | None = None) -> tuple[str | None, str]:
    """The side environment's interpreter if Lava imports there, else ``None`` and why."""
    env = Path(env or default_env_dir()).resolve()
    py, why = importing_python(env, "import lava.magma, nir", "Lava", "snn_rat.backends.lava_env", "lava-nc",
                               timeout_s=300)
    if py is None and not (env / "bin" / "python").exists() and find_python310() is None:
        why += "; no Python 3.10 interpreter here, which lava-nc 0.10 requires"
    return py, why


def make_env(env: Path | None = None, python: str | None = None) -> Path:
    """Create the side environment (idempotent: an environment where Lava imports is kept)."""
    env = Path(env or default_env_dir()).resolve()
    if lava_python(env)[0]:
        print(f"lava side environment: {env} (present)")
        return env
    python = python or find_python310()
    if python is None:
        raise RuntimeError("lava-nc 0.10 needs Python 3.10 and none was found (set SNN_RAT_PYTHON310 to one)")
    print(f"+ {python} -m venv {env}")
    subprocess.run([python, "-m", "venv", str(env)], check=True)
    pip = [str(env / "bin" / "python"), "-m", "pip", "install", "-q"]
    print("+ " + " ".join(pip + list(LAVA_REQUIREMENTS)))
    subprocess.run(pip + list(LAVA_REQUIREMENTS), check=True)
    py, why = lava_python(env)
    if py is None:
        raise RuntimeError(why)
    return env


def run_bridge(nir_path: str | Path, spikes_i: np.ndarray, spikes_t: np.ndarray, n_steps: int, seed: int = 0,
               env: Path | None = None, timeout_s: float = 7200) -> dict:
    """Run the circuit of ``nir_path`` in Lava on sensor spikes (neuron index, time in s,
    for ``n_steps`` steps); returns ``spikes`` (name -> steps, Brian2's numbering),
    ``weights`` (plastic connection -> integer weight after every step) and ``wall_s``."""
    py, why = lava_python(env)
    if py is None:
        raise RuntimeError(why)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        # only this package on the side environment's path: not the 3.11 site-packages beside it
        (tmp / "path").mkdir()
        (tmp / "path" / "snn_rat").symlink_to(PACKAGE_DIR, target_is_directory=True)
        np.savez(tmp / "in.npz", i=np.asarray(spikes_i, dtype=np.int64), t=np.asarray(spikes_t, dtype=float),
                 n_steps=int(n_steps))
        envvars = {**os.environ, "PYTHONPATH": str(tmp / "path"), "PYTHONNOUSERSITE": "1"}
        envvars.pop("PYTHONHOME", None)
        cmd = [py, "-m", "snn_rat.backends.lava_bridge", "--nir", str(Path(nir_path).resolve()),
               "--inputs", str(tmp / "in.npz"),
               "--out", str(tmp / "out.npz"), "--seed", str(seed)]
        out = subprocess.run(cmd, capture_output=True, text=True, env=envvars, timeout=timeout_s, cwd=tmp)
        if out.returncode != 0:
            raise RuntimeError(f"the Lava bridge failed (exit {out.returncode}):\n{out.stderr[-3000:]}")
        with np.load(tmp / "out.npz") as f:
            res = {"spikes": {}, "weights": {}, "wall_s": float(f["wall_s"]), "lava_version": str(f["lava_version"])}
            for key in f.files:
                if key.startswith("spikes/"):
                    res["spikes"][key[7:]] = f[key]
                elif key.startswith("weights/"):
                    res["weights"][key[8:]] = f[key]
    return res


def phase_inputs(run, phase: str, circuit, start_s: float = 0.0, duration_s: float | None = None):
    """The sensor neurons' spikes of a saved phase in a window (times from its start),
    and the recorded spikes of every neuron there (the Brian2 reference)."""
    p = run.phase(phase)
    names = [str(n) for n in p["neuron_names"]]
    if tuple(names) != tuple(circuit.names):
        raise ValueError(f"the run's neurons {names} are not the circuit's {list(circuit.names)}")
    i, t = np.asarray(p["spike_i"]), np.asarray(p["spike_t"])
    end = float(p.t[-1]) + 0.05 if duration_s is None else start_s + duration_s
    keep = (t >= start_s - 1e-9) & (t < end - 1e-9)
    i, t = i[keep], t[keep] - start_s
    n_steps = int(round((end - start_s) / circuit.dt_s))
    inputs = np.isin(i, [circuit.names.index(n) for src in circuit.sources.values() for n in src])
    return i[inputs], t[inputs], n_steps, {n: np.rint(t[i == k] / circuit.dt_s).astype(np.int64)
                                           for k, n in enumerate(names)}


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m snn_rat.backends.lava_env",
                                 description="Make the Lava side environment (Python 3.10, lava-nc 0.10.0).")
    ap.add_argument("--env", default=None, help=f"where (default {default_env_dir()})")
    ap.add_argument("--python", default=None, help="the Python 3.10 interpreter to use")
    args = ap.parse_args(argv)
    if (args.python or find_python310()) is None:
        print("lava side environment: not made: lava-nc 0.10 needs Python 3.10 and none was found "
              "(set SNN_RAT_PYTHON310 to one)", file=sys.stderr)
        return 2
    try:
        env = make_env(Path(args.env) if args.env else None, args.python)
    except (RuntimeError, subprocess.CalledProcessError) as e:
        print(f"lava side environment: failed: {e}", file=sys.stderr)
        return 1
    print(f"lava side environment ready: {env}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
