"""The NeuroBench side environment: NeuroBench's own metric code as a check of the cost report.

``neurobench`` 2.3.0 asks for torch, torchaudio, snnTorch, tonic, numba and more; the
project does not carry them, so NeuroBench lives in a virtual environment of its own,
made by::

    python -m snn_rat.analysis.neurobench_env      # makes .venv-neurobench (or $SNN_RAT_NEUROBENCH_ENV)

from the running interpreter, with :data:`NEUROBENCH_REQUIREMENTS` from the package index
(torch 2.13.0 is the CPU build these machines install from disk; pip resolves
``torchaudio`` 2.11.1 beside it, which NeuroBench's metric code never imports).  It is
idempotent (an environment where ``neurobench.metrics`` imports is kept); where it cannot
be made it says why and exits 2, and the tests that need it skip with that reason.

:func:`run_bridge` runs :mod:`snn_rat.backends.neurobench_bridge` there on a NIR file and
recorded sensor spikes: NeuroBench's ``static`` and ``workload`` metrics over the snnTorch
import of the circuit (:mod:`snn_rat.backends.snntorch_replay`), and the replay's spikes,
which :mod:`snn_rat.analysis.cost` then counts (``benchmarks/neurobench_check.py``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from ..core.side_env import PACKAGE_DIR, env_dir, importing_python

NEUROBENCH_REQUIREMENTS = ("torch==2.13.0", "neurobench==2.3.0", "snntorch==1.0.0", "nir==1.0.8")
IMPORT_CHECK = "import neurobench.metrics.static, neurobench.metrics.workload, neurobench.models, snntorch, nir"


def default_env_dir() -> Path:
    """``$SNN_RAT_NEUROBENCH_ENV``, else ``.venv-neurobench`` in the project checkout (or
    the current directory when the package is installed elsewhere)."""
    return env_dir("SNN_RAT_NEUROBENCH_ENV", ".venv-neurobench")


def neurobench_python(env: Path | None = None) -> tuple[str | None, str]:
    """The side environment's interpreter if NeuroBench's metrics import there, else
    ``None`` and why."""
    return importing_python(Path(env or default_env_dir()).absolute(), IMPORT_CHECK, "NeuroBench",
                            "snn_rat.analysis.neurobench_env", "neurobench's metrics")


def make_env(env: Path | None = None, python: str | None = None) -> Path:
    """Create the side environment (idempotent).  Raises :class:`RuntimeError` with pip's
    own last lines where the install fails."""
    env = Path(env or default_env_dir()).absolute()
    if neurobench_python(env)[0]:
        print(f"neurobench side environment: {env} (present)")
        return env
    python = python or sys.executable
    print(f"+ {python} -m venv {env}")
    subprocess.run([python, "-m", "venv", str(env)], check=True)
    pip = [str(env / "bin" / "python"), "-m", "pip", "install", "-q"]
    print("+ " + " ".join(pip + list(NEUROBENCH_REQUIREMENTS)))
    out = subprocess.run(pip + list(NEUROBENCH_REQUIREMENTS), capture_output=True, text=True)
    if out.returncode != 0:
        errors = [ln for ln in out.stderr.splitlines() if not ln.startswith("WARNING: Location")]
        raise RuntimeError("pip install failed (exit %d):\n%s" % (out.returncode, "\n".join(errors[-25:])))
    py, why = neurobench_python(env)
    if py is None:
        raise RuntimeError(why)
    return env


def run_bridge(nir_path: str | Path, inputs: dict[str, np.ndarray], n_steps: int, env: Path | None = None,
               timeout_s: float = 7200) -> dict:
    """Run NeuroBench over the snnTorch import of ``nir_path`` on ``inputs`` (each ``Input``
    node's raster ``(n_steps, n)``); returns its ``static`` and ``workload`` results, the
    replay's spikes of every LIF node (``spikes``: node -> raster) and ``versions``."""
    py, why = neurobench_python(env)
    if py is None:
        raise RuntimeError(why)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "path").mkdir()
        (tmp / "path" / "snn_rat").symlink_to(PACKAGE_DIR, target_is_directory=True)
        np.savez(tmp / "in.npz", n_steps=int(n_steps), **{f"input/{k}": np.asarray(v, np.int8) for k, v in inputs.items()})
        envvars = {**os.environ, "PYTHONPATH": str(tmp / "path"), "PYTHONNOUSERSITE": "1"}
        envvars.pop("PYTHONHOME", None)
        cmd = [py, "-m", "snn_rat.backends.neurobench_bridge", "--nir", str(Path(nir_path).resolve()),
               "--inputs", str(tmp / "in.npz"), "--out", str(tmp / "out")]
        out = subprocess.run(cmd, capture_output=True, text=True, env=envvars, timeout=timeout_s, cwd=tmp)
        if out.returncode != 0:
            raise RuntimeError(f"the NeuroBench bridge failed (exit {out.returncode}):\n{out.stderr[-3000:]}")
        res = json.loads((tmp / "out.json").read_text())
        with np.load(tmp / "out.npz") as f:
            res["spikes"] = {k[7:]: f[k] for k in f.files if k.startswith("spikes/")}
    return res


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m snn_rat.analysis.neurobench_env",
                                 description="Make the NeuroBench side environment (neurobench 2.3.0, CPU torch 2.13.0).")
    ap.add_argument("--env", default=None, help=f"where (default {default_env_dir()})")
    ap.add_argument("--python", default=None, help="the interpreter to make it from (default: this one)")
    ap.add_argument("--if-present", action="store_true",
                    help="only check an environment that exists; exit 2 (with the reason) where there is none")
    args = ap.parse_args(argv)
    env = Path(args.env) if args.env else default_env_dir()
    if args.if_present and not (env / "bin" / "python").exists():
        print(f"neurobench side environment: not made: {env} does not exist and --if-present asks not to make it "
              "(it pip-installs torch: python -m snn_rat.analysis.neurobench_env makes it)", file=sys.stderr)
        return 2
    try:
        env = make_env(env, args.python)
    except RuntimeError as e:
        print(f"neurobench side environment: not made: {e}", file=sys.stderr)
        return 2
    except subprocess.CalledProcessError as e:
        print(f"neurobench side environment: failed: {e}", file=sys.stderr)
        return 1
    print(f"neurobench side environment ready: {env}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
