"""Every experiment's short run on this working tree beside another revision: what moved.

``python tests/reference/short_runs.py [--against REV] [--seeds 0,3] [--only NAME,...]``

Runs each experiment file of ``experiments/`` shortened (a closed-loop experiment's first
phase 60 s and every other phase 30 s, ``grid_cell_fields``' walk 120 s, the world demo as
it is) on the working tree and on ``REV`` (default ``HEAD``, checked out in a temporary
git worktree), each in a fresh interpreter, and compares them with the reference test's
rules (:mod:`reference_compare`): it prints, per experiment and seed, whether every
discrete value is the same, and every float value that moved with its largest absolute
difference (summary and event values included).  Exits 1 when a discrete value moved or
a float moved beyond the reference test's tolerance.
A refactor must print no moved value; a change that moves last bits on purpose lists
here what its re-recording commit must name.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(HERE))

from make_reference import run_case_elsewhere  # noqa: E402
from reference_compare import compare_run_tagged, float_moves, value_moves  # noqa: E402

def short_overrides(path: Path) -> list[str]:
    cfg = tomllib.loads(path.read_text())
    if cfg.get("kind") == "grid_cell_fields":
        return ["walk.duration_s=120"]
    phases = list(cfg.get("phases", {}))
    return [f"phases.{p}.duration_s={60 if k == 0 else 30}" for k, p in enumerate(phases)] + ["record_sensors=false"]


def run_tree(tree: Path, name: str, seed: int, tmp: Path) -> tuple[dict, dict]:
    path = tree / "experiments" / f"{name}.toml"
    out = tmp / f"{tree.name}-{name}-{seed}"
    out.mkdir(parents=True)
    return run_case_elsewhere(name, seed, out, overrides=short_overrides(path), experiment=path,
                              env=dict(os.environ, PYTHONPATH=str(tree)), cwd=tmp)


def moved(a: tuple[dict, dict], b: tuple[dict, dict]) -> tuple[list[str], list[str]]:
    """(discrete differences, float values that moved with their largest difference)."""
    (ad, aa), (bd, ba) = a, b
    tagged = compare_run_tagged(ad, aa, bd, ba, bitwise=False)
    discrete = [m for kind, m in tagged if kind == "discrete"]
    floats = [f"{key} {largest:.2g}" for key, (largest, _, _) in float_moves(aa, ba).items()]
    for part in ("summary", "events"):
        floats += [f"{part}.{k} {d:.2g}" for k, d, _ in value_moves(ad[part], bd[part])]
    beyond = [m for kind, m in tagged if kind == "float"]
    return discrete, floats + [f"BEYOND THE TOLERANCE: {m}" for m in beyond]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--against", default="HEAD", help="the revision to compare with (default HEAD)")
    ap.add_argument("--seeds", default="0", help="comma-separated seeds (default 0)")
    ap.add_argument("--only", default="", help="comma-separated experiment names (default: every file)")
    args = ap.parse_args(argv)
    names = [p.stem for p in sorted((ROOT / "experiments").glob("*.toml"))]
    if args.only:
        unknown = sorted(set(args.only.split(",")) - set(names))
        if unknown:
            ap.error(f"no experiments/{unknown[0]}.toml")
        names = [n for n in names if n in args.only.split(",")]
    seeds = [int(s) for s in args.seeds.split(",")]
    bad = 0
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        other = tmp / "against"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(other), args.against],
                       check=True, capture_output=True)
        try:
            for name in names:
                for seed in seeds:
                    disc, floats = moved(run_tree(other, name, seed, tmp), run_tree(ROOT, name, seed, tmp))
                    beyond = sum(f.startswith("BEYOND") for f in floats)
                    bad += bool(disc) or bool(beyond)
                    print(f"{name} seed {seed}: discrete values {'the same' if not disc else 'MOVED'}; "
                          f"{len(floats) - beyond} float values moved, {beyond} beyond the tolerance", flush=True)
                    for line in disc + floats:
                        print(f"    {line}", flush=True)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(other)], check=False,
                           capture_output=True)
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
