"""Experiments: load a protocol file, run it into a run folder, draw its figures.

An experiment file names its ``kind``; each kind has a config class (strict, see
:mod:`snn_rat.config`) and a runner.  ``--set KEY=VALUE`` overrides keys of the
experiment file itself (``walk.duration_s=60``); keys starting with ``arena.``,
``robot.`` or ``circuit.`` belong to the files the experiment names, and an override that
nothing uses is an error rather than silently ignored.
"""

from __future__ import annotations

import importlib
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from . import record
from .config import ConfigError, apply_overrides, build, load_toml, to_dict
from .resources import resolve

OTHER_FILES = ("arena", "robot", "circuit")
DEFAULT_EXPERIMENT = "associative_learning"


@dataclass(frozen=True)
class Kind:
    """How to load and run one kind of experiment: ``module:Class`` and ``module:function``."""

    config: str
    runner: str
    uses: tuple[str, ...] = ()  # which of OTHER_FILES its overrides may address
    check: str | None = None    # loads the files it names, so that bad values fail early

    def load(self, what: str) -> Callable:
        mod, _, name = what.partition(":")
        return getattr(importlib.import_module(f"snn_rat.{mod}"), name)


KINDS = {
    "grid_cell_fields": Kind("grid_fields:GridFieldsExperiment", "grid_fields:run"),
    "associative_learning": Kind("associative:AssociativeExperiment", "associative:run",
                                 uses=("arena", "robot", "circuit"), check="associative:resolve_files"),
}


def load_experiment(name: str | Path, overrides: tuple[str, ...] = ()):
    """Read and validate an experiment file (a path or a bundled name); returns
    ``(config, path, kind)``."""
    path = resolve(name, "experiments")
    raw = load_toml(path)
    kind_name = raw.get("kind")
    if kind_name not in KINDS:
        raise ConfigError(str(path), "kind", f"must be one of {sorted(KINDS)} (got {kind_name!r})")
    kind = KINDS[kind_name]
    for item in overrides:
        head = _head(item)
        if head in OTHER_FILES and head not in kind.uses:
            raise ConfigError(f"--set {item}", item.split("=", 1)[0],
                              f"addresses a {head} file, which a {kind_name!r} experiment does not use")
    own = [o for o in overrides if _head(o) not in OTHER_FILES]
    raw = _apply_root_overrides(raw, own, str(path))
    source = f"{path} (with --set {' --set '.join(own)})" if own else str(path)
    cfg = build(kind.load(kind.config), raw, source)
    if kind.check:
        kind.load(kind.check)(cfg, tuple(o for o in overrides if _head(o) in OTHER_FILES))
    return cfg, path, kind


def _head(item: str) -> str:
    return item.split("=", 1)[0].strip().split(".")[0].split("[")[0]


def _apply_root_overrides(raw: dict, overrides: list[str], source: str) -> dict:
    """Apply overrides addressed to the experiment file's own top-level keys."""
    return apply_overrides(raw, overrides, "", source)


def default_out(name: str) -> Path:
    return Path("runs") / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"


def run_experiment(name: str | Path = DEFAULT_EXPERIMENT, out: str | Path | None = None,
                   seed: int | None = None, overrides: tuple[str, ...] = (),
                   figures: bool = True, progress=None) -> record.Run:
    """Run an experiment file into a new run folder and return the loaded run.

    ``seed`` replaces the file's seed; ``out`` defaults to ``runs/<name>-DATE-TIME``.  The
    folder must not exist or be empty (nothing saved is ever overwritten).
    """
    cfg, path, kind = load_experiment(name, tuple(overrides))
    others = tuple(o for o in overrides if _head(o) in OTHER_FILES)
    seed = cfg.seed if seed is None else seed
    out = Path(out) if out is not None else default_out(cfg.name)
    config = {"experiment": to_dict(cfg), "source": str(path), "seed": seed,
              "overrides": list(overrides)}
    run_dir = record.create_run_dir(out, cfg.kind, seed, config)
    try:
        kind.load(kind.runner)(cfg, seed, run_dir, progress=progress, overrides=others)
    except KeyboardInterrupt:
        record.mark(run_dir, "interrupted")
        print(f"interrupted; {run_dir} is marked incomplete", file=sys.stderr)
        raise
    record.mark(run_dir, "complete")
    run = record.load_run(run_dir)
    if figures:
        from .plots import save_figures
        save_figures(run)
    return run


def run_seeds(name: str | Path, seeds, out: str | Path, overrides: tuple[str, ...] = (),
              progress=None) -> dict:
    """Run an experiment once per seed into ``out/seed-N`` and write ``out/seeds.json``:
    every seed's summary and, for closed-loop runs, the medians the paper's claims rest on."""
    import statistics

    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise record.RunError(f"{out}: folder is not empty; refusing to overwrite it (choose another --out)")
    rows = {}
    for seed in seeds:
        run = run_experiment(name, out=out / f"seed-{seed}", seed=seed, overrides=overrides, progress=progress)
        rows[seed] = run.summary
    result: dict = {"experiment": str(name), "seeds": list(seeds), "summaries": rows}
    phases = [s.get("phases", {}) for s in rows.values()]
    if phases and all("training" in p for p in phases):
        tr = [p["training"] for p in phases]
        result["median"] = {
            "bumper_contacts_per_min_first_third": statistics.median(t["bumper_contacts_per_min_first_third"] for t in tr),
            "bumper_contacts_per_min_last_third": statistics.median(t["bumper_contacts_per_min_last_third"] for t in tr),
            "weight_end": statistics.median(t["weight_end"] for t in tr),
        }
        for ph in ("test", "control"):
            if all(ph in p for p in phases):
                result["median"][f"{ph}_red_zone_entries"] = statistics.median(p[ph]["red_zone_entries"] for p in phases)
                result["median"][f"{ph}_color_avoidances"] = statistics.median(p[ph]["avoidances"]["color"] for p in phases)
                result[f"min_{ph}_color_avoidances"] = min(p[ph]["avoidances"]["color"] for p in phases)
    record.write_json(out / "seeds.json", result)
    return result
