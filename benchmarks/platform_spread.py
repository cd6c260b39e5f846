"""How far a result moves when the same code runs on another CPU dispatch of one machine.

Run: ``python benchmarks/platform_spread.py [--out docs/PLATFORM_SPREAD.md] [--full]``.

Runs the reference cases (``tests/reference/make_reference.py``, seed 0) three times, each
in a fresh interpreter:

- ``as set``: the environment as the machine sets it;
- ``other BLAS``: OpenBLAS's kernels for another core type (``OPENBLAS_CORETYPE`` and
  ``OPENBLAS_L2_SIZE`` unset where the machine sets them, ``OPENBLAS_CORETYPE=Haswell``
  where it does not).  This one changes an environment variable that the tests and CI
  leave alone: it is a measurement, never a test;
- ``other SIMD + x86-64-v2``: numpy's AVX-512 loops off (its AVX2 loops where the CPU has
  no AVX-512) through ``NPY_DISABLE_CPU_FEATURES``, and Brian2's generated code built with
  ``-march=x86-64-v2`` in place of ``-march=native`` in a Cython cache of its own (the
  second pass of ``.ci/run``);

and compares each with the first: whether every discrete value (spikes, events, counts,
flags, the summary's integers and strings) is the same, and the largest absolute and
relative difference of the float arrays of each kind of ``tests/reference/
reference_compare.py`` and of the summary's floats, beside the tolerance the reference
test allows.  ``--full`` adds the whole associative_learning experiment (12 minutes of
robot time), to see whether a longer closed loop keeps its discrete outcomes.  Writes a
markdown table headed by the command and the commit to ``--out`` and prints it.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
REF = ROOT / "tests" / "reference"
sys.path.insert(0, str(REF))

from make_reference import CASES, SHORT, run_case_elsewhere  # noqa: E402
from reference_compare import (KINDS, SUMMARY_ATOL, SUMMARY_RTOL, compare_run_tagged, float_moves,  # noqa: E402
                              is_discrete, kind_of, value_moves)

def configs() -> list[tuple[str, dict, str | None]]:
    """(label, environment changes, the -march Brian2 builds for or None for its own)."""
    env = os.environ
    if "OPENBLAS_CORETYPE" in env:
        blas = {"OPENBLAS_CORETYPE": None, "OPENBLAS_L2_SIZE": None}
    else:
        blas = {"OPENBLAS_CORETYPE": "Haswell"}
    from snn_rat.core.machine import other_simd_groups

    return [("as set", {}, None), ("other BLAS", blas, None),
            ("other SIMD + x86-64-v2", {"NPY_DISABLE_CPU_FEATURES": " ".join(other_simd_groups())}, "x86-64-v2")]


def run(name: str, seed: int, full: bool, changes: dict, march: str | None, cache: Path) -> tuple[dict, dict]:
    env = dict(os.environ)
    for k, v in changes.items():
        if v is None:
            env.pop(k, None)
        else:
            env[k] = v
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cwd = tmp / "cwd"
        cwd.mkdir()
        if march is not None:
            from snn_rat.backends.brian2 import preferences_for_march

            (cwd / "brian_preferences").write_text(preferences_for_march(march, cache))
        return run_case_elsewhere(name, seed, tmp, overrides=["record_sensors=false"] if full else None,
                                  with_platform=True, env=env, cwd=cwd)


def spread(ref: tuple[dict, dict], got: tuple[dict, dict]) -> dict:
    """Largest differences per kind, and the discrete problems (empty: all the same)."""
    (rd, ra), (gd, ga) = ref, got
    tagged = compare_run_tagged(rd, ra, gd, ga, bitwise=False)
    out = {"discrete": [m for k, m in tagged if k == "discrete"], "beyond": [m for k, m in tagged if k == "float"],
           "kinds": {}}
    for key in ra:   # every kind of float array, moved or not
        if not is_discrete(key, ra[key]) and key in ga:
            out["kinds"].setdefault(kind_of(key).name, (0.0, 0.0, 0))
    for key, (a, r, n) in float_moves(ra, ga).items():
        k = kind_of(key).name
        a0, r0, n0 = out["kinds"][k]
        out["kinds"][k] = (max(a0, a), max(r0, r), n0 + n)
    diffs = value_moves(rd["summary"], gd["summary"])
    out["summary"] = (max((d for _, d, _ in diffs), default=0.0), max((r for _, _, r in diffs), default=0.0),
                      len(diffs))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "PLATFORM_SPREAD.md"))
    ap.add_argument("--full", action="store_true", help="add the whole associative_learning experiment")
    args = ap.parse_args(argv)
    cases = [(n, s, False) for n, s in CASES if s == 0 and n in SHORT] + [("world_demo", 0, False)]
    if args.full:
        cases.append(("associative_learning", 0, True))
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip() or "unknown"
    dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                           capture_output=True, text=True).stdout.strip()
    cfgs = configs()
    lines = [f"<!-- made by `python benchmarks/platform_spread.py{' --full' if args.full else ''}` at {commit}"
             f"{' (with uncommitted changes)' if dirty else ''}; regenerate it, do not edit it -->",
             "# How far a result moves on another CPU dispatch", "",
             "Each reference case (seed 0) run as the machine sets it and again under each other "
             "dispatch, compared with the first (`benchmarks/platform_spread.py` says how). "
             "Largest |difference| (and largest relative difference) of each kind of float array "
             "and of the summary's floats, and what the reference test would find beyond its tolerance; "
             "the tolerance it allows elsewhere is in the last row.", "",
             f"Platform: `{json.dumps({k: v for k, v in _platform().items() if k in ('cpu', 'numpy', 'blas')})}`", ""]
    kinds = [k.name for k in KINDS]
    header = ("| case | dispatch | discrete values | " + " | ".join(kinds)
              + " | summary floats | beyond the tolerance |")
    lines += [header, "|" + "---|" * (5 + len(kinds))]
    with tempfile.TemporaryDirectory() as cache:
        for name, seed, full in cases:
            label = f"{name}{' (whole experiment)' if full else ''}"
            base = run(name, seed, full, {}, None, Path(cache))
            for cfg_label, changes, march in cfgs[1:]:
                other = run(name, seed, full, changes, march, Path(cache) / "cython")
                s = spread(base, other)
                kernels = ", ".join(sorted({b["architecture"] for b in other[0]["platform"]["blas"]}))
                cfg_label = f"{cfg_label} (OpenBLAS {kernels}; numpy up to {other[0]['platform']['numpy_simd']['dispatched'][-1]})"
                disc = "same" if not s["discrete"] else f"**differ**: {s['discrete'][0]}"
                cells = []
                for k in kinds:
                    if k in s["kinds"]:
                        a, r, n = s["kinds"][k]
                        cells.append("0" if n == 0 else f"{a:.2g} ({r:.2g})")
                    else:
                        cells.append("")
                sa, sr, sn = s["summary"]
                beyond = f"{len(s['beyond'])}: {s['beyond'][0]}" if s["beyond"] else "0"
                lines.append(f"| {label} | {cfg_label} | {disc} | " + " | ".join(cells)
                             + f" | {'0' if sn == 0 else f'{sa:.2g} ({sr:.2g}), {sn} values'} | {beyond} |")
                print(lines[-1], flush=True)
    tol = " | ".join(f"atol {k.atol:g}, rtol {k.rtol:g}" for k in KINDS)
    lines.append(f"| tolerance | | exact | {tol} | rtol {SUMMARY_RTOL:g}, atol {SUMMARY_ATOL:g} | |")
    text = "\n".join(lines) + "\n"
    Path(args.out).write_text(text)
    print(text)
    return 0


def _platform() -> dict:
    from snn_rat.core.machine import fingerprint

    return fingerprint()


if __name__ == "__main__":
    raise SystemExit(main())
