"""The Xylo side environment: SynSense's ``XyloSim`` (Rockpool 3.1, ``xylosim`` 0.1.3).

Rockpool pins ``nir <= 1.0.4`` where the project uses 1.0.8, so Xylo's simulator lives in
a virtual environment of its own, made by::

    python -m snn_rat.backends.xylo_env          # makes .venv-xylo (or $SNN_RAT_XYLO_ENV)

from the running interpreter with :data:`XYLO_REQUIREMENTS` from the package index
(``xylosim`` builds from its source: a C++ compiler is needed).  Rockpool's ``xylo``
extra, which would add ``samna``, is not installed: ``samna``'s package on the index only
downloads the real one when imported, which fails without that network, and
``rockpool.devices.xylo`` imports ``samna`` for its hardware kits.  :func:`make_env`
therefore puts a stand-in, ``snn_rat/backends/xylo_shim/samna.py``, into the side
environment's site-packages as ``samna`` (:func:`install_samna_shim`; never on the
project's own path): it lets those imports through and raises if any of it is used.
``XyloSim.from_specification`` of the Xylo Audio 2 core, ``rockpool.devices.xylo.syns61201``,
never uses it.  Where the environment cannot
be made it says why and exits 2; the tests that need it skip with that reason.

:func:`run_bridge` runs :mod:`snn_rat.backends.xylo_bridge` there on a Xylo specification
(:func:`snn_rat.backends.xylo.map_circuit`) and an input raster.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from ..core.side_env import PACKAGE_DIR, env_dir, importing_python

XYLO_REQUIREMENTS = ("rockpool==3.1.0", "xylosim==0.1.3", "numpy<2.4", "scipy", "bitstruct", "packaging")
SHIM = Path(__file__).resolve().parent / "xylo_shim" / "samna.py"
IMPORT_CHECK = "import xylosim.v2; from rockpool.devices.xylo.syns61201 import XyloSim; XyloSim.from_specification"


def default_env_dir() -> Path:
    """``$SNN_RAT_XYLO_ENV``, else ``.venv-xylo`` in the project checkout (or the current
    directory when the package is installed elsewhere)."""
    return env_dir("SNN_RAT_XYLO_ENV", ".venv-xylo")


def xylo_python(env: Path | None = None) -> tuple[str | None, str]:
    """The side environment's interpreter if ``XyloSim`` imports there, else ``None`` and why."""
    return importing_python(Path(env or default_env_dir()).absolute(), IMPORT_CHECK, "Xylo",
                            "snn_rat.backends.xylo_env", "rockpool's XyloSim")


def install_samna_shim(env: Path) -> Path:
    """Copy :mod:`snn_rat.backends.xylo_shim.samna` into the side environment's
    site-packages as the package ``samna`` (``samna/__init__.py``); refuses to replace a
    ``samna`` that is not the shim.  Returns the file written."""
    env = Path(env).absolute()
    py = env / "bin" / "python"
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    target = Path(site) / "samna" / "__init__.py"
    if target.exists() and "__snn_rat_shim__" not in target.read_text():
        raise RuntimeError(f"{target}: a samna package that is not the project's stand-in is installed; "
                           "remove it or use another environment")
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(SHIM.read_text())
    print(f"+ samna stand-in: {target}")
    return target


def make_env(env: Path | None = None, python: str | None = None) -> Path:
    """Create the side environment (idempotent); :class:`RuntimeError` with pip's last lines
    where the install fails."""
    env = Path(env or default_env_dir()).absolute()
    if xylo_python(env)[0]:
        print(f"xylo side environment: {env} (present)")
        return env
    python = python or sys.executable
    print(f"+ {python} -m venv {env}")
    out = subprocess.run([python, "-m", "venv", str(env)], capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError("%s -m venv failed (exit %d):\n%s" % (python, out.returncode,
                                                            out.stderr.strip()[-2000:] or "no message"))
    pip = [str(env / "bin" / "python"), "-m", "pip", "install", "-q"]
    print("+ " + " ".join(pip + list(XYLO_REQUIREMENTS)))
    out = subprocess.run(pip + list(XYLO_REQUIREMENTS), capture_output=True, text=True)
    if out.returncode != 0:
        errors = [ln for ln in out.stderr.splitlines() if not ln.startswith("WARNING: Location")]
        raise RuntimeError("pip install failed (exit %d):\n%s" % (out.returncode, "\n".join(errors[-25:])))
    try:
        install_samna_shim(env)
    except subprocess.CalledProcessError as e:
        raise RuntimeError(f"the side environment's interpreter does not run: {e}") from None
    py, why = xylo_python(env)
    if py is None:
        raise RuntimeError(why)
    return env


def run_bridge(spec: dict[str, np.ndarray], raster: np.ndarray, env: Path | None = None,
               timeout_s: float = 7200) -> dict:
    """Run ``XyloSim.from_specification(**spec)`` on the input raster ``(n_steps, n_in)``;
    returns ``hidden`` and ``out`` (spike rasters of the hidden and output neurons),
    ``wall_s`` and ``rockpool_version``."""
    py, why = xylo_python(env)
    if py is None:
        raise RuntimeError(why)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "path").mkdir()
        (tmp / "path" / "snn_rat").symlink_to(PACKAGE_DIR, target_is_directory=True)
        np.savez(tmp / "in.npz", raster=np.asarray(raster, np.int64), **{f"spec/{k}": np.asarray(v) for k, v in spec.items()})
        envvars = {**os.environ, "PYTHONPATH": str(tmp / "path"), "PYTHONNOUSERSITE": "1"}
        envvars.pop("PYTHONHOME", None)
        cmd = [py, "-m", "snn_rat.backends.xylo_bridge", "--inputs", str(tmp / "in.npz"), "--out", str(tmp / "out.npz")]
        out = subprocess.run(cmd, capture_output=True, text=True, env=envvars, timeout=timeout_s, cwd=tmp)
        if out.returncode != 0:
            raise RuntimeError(f"the Xylo bridge failed (exit {out.returncode}):\n{out.stderr[-3000:]}")
        with np.load(tmp / "out.npz") as f:
            return {"hidden": f["hidden"], "out": f["out"], "wall_s": float(f["wall_s"]),
                    "rockpool_version": str(f["rockpool_version"])}


class XyloProcess:
    """A persistent ``XyloSim`` in the side environment (``xylo_bridge --serve``), for the
    closed loop: :meth:`load` a specification (a fresh simulator from rest), :meth:`run` a
    raster ``(n_steps, n_in)`` on from its state (the hidden neurons' spikes back),
    :meth:`close`."""

    def __init__(self, env: Path | None = None):
        py, why = xylo_python(env)
        if py is None:
            raise RuntimeError(why)
        self._tmp = tempfile.TemporaryDirectory()
        tmp = Path(self._tmp.name)
        (tmp / "path").mkdir()
        (tmp / "path" / "snn_rat").symlink_to(PACKAGE_DIR, target_is_directory=True)
        envvars = {**os.environ, "PYTHONPATH": str(tmp / "path"), "PYTHONNOUSERSITE": "1"}
        envvars.pop("PYTHONHOME", None)
        self._proc = subprocess.Popen([py, "-m", "snn_rat.backends.xylo_bridge", "--serve"], stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, env=envvars, cwd=tmp)

    def _answer(self) -> bytes:
        line = self._proc.stdout.readline()
        if not line:
            raise RuntimeError(f"the Xylo bridge ended (exit {self._proc.wait()})")
        return line

    def load(self, spec: dict) -> None:
        path = Path(self._tmp.name) / "spec.npz"
        np.savez(path, **{f"spec/{k}": np.asarray(v) for k, v in spec.items()})
        self._proc.stdin.write(f"load {path}\n".encode())
        self._proc.stdin.flush()
        if self._answer().strip() != b"ok":
            raise RuntimeError("the Xylo bridge did not load the specification")

    def run(self, raster: np.ndarray) -> np.ndarray:
        r = np.ascontiguousarray(raster, dtype="<i8")
        self._proc.stdin.write(f"run {r.shape[0]} {r.shape[1]}\n".encode() + r.tobytes())
        self._proc.stdin.flush()
        n, h = (int(x) for x in self._answer().split())
        return np.frombuffer(self._proc.stdout.read(8 * n * h), dtype="<i8").reshape(n, h)

    def close(self) -> None:
        if self._proc.poll() is None:
            try:
                self._proc.stdin.write(b"quit\n")
                self._proc.stdin.close()
                self._proc.wait(timeout=10)
            except (OSError, subprocess.TimeoutExpired):
                self._proc.kill()
        self._tmp.cleanup()


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m snn_rat.backends.xylo_env",
                                 description="Make the Xylo side environment (rockpool 3.1.0, xylosim 0.1.3).")
    ap.add_argument("--env", default=None, help=f"where (default {default_env_dir()})")
    ap.add_argument("--python", default=None, help="the interpreter to make it from (default: this one)")
    args = ap.parse_args(argv)
    try:
        env = make_env(Path(args.env) if args.env else None, args.python)
    except (RuntimeError, OSError, subprocess.TimeoutExpired) as e:
        # what stops the build here (no venv module, no network or package index, no C++
        # compiler for xylosim, no room): exit 2 with the reason, and the tests that need
        # the environment skip
        print(f"xylo side environment: not made: {e}", file=sys.stderr)
        return 2
    print(f"xylo side environment ready: {env}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
