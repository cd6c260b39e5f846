"""Planning a sweep: the seeds and values asked for, the grid, every run checked and
hashed before anything runs, and what a run folder already holds.

``--seeds 0-4`` and ``--vary KEY=V1,V2`` parse here (:func:`parse_seeds`,
:func:`parse_vary`); :func:`grid` makes every combination of the varied values, the
first key slowest.  A point is named by its values (``eta=0.001``), or ``base`` when
nothing is varied; its runs go to ``DIR/runs/<point>/seed-<N>/``.

:func:`plan` loads each grid point's config (a bad key or value fails here, naming it)
and hashes it per seed (:func:`snn_rat.experiment.config_hash`): ``run.json`` of each
run keeps that hash, and :func:`folder_state` compares it to say whether a folder is to
be kept, made again, or never touched.
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass
from pathlib import Path

from ..core.config import ConfigError, to_dict
from ..results import store


class SweepError(ValueError):
    """A sweep cannot start or continue (a used folder, a conflicting run, a bad grid)."""


# ----------------------------------------------------------------------- the grid

def parse_seeds(text: str, flag: str = "--seeds") -> list[int]:
    """``"0-4"``, ``"0,2,5"`` or ``"1-2,7"`` as a sorted list of distinct seeds >= 0."""
    out: list[int] = []
    for part in str(text).split(","):
        part = part.strip()
        if not part:
            continue
        m = re.fullmatch(r"(\d+)\s*-\s*(\d+)|(\d+)", part)
        if not m:
            raise ConfigError(flag, "seeds", f"must list seeds >= 0, like 0-4 or 0,2,5 (got {text!r})")
        if m.group(3) is not None:
            out.append(int(m.group(3)))
        else:
            a, b = int(m.group(1)), int(m.group(2))
            if b < a:
                raise ConfigError(flag, "seeds", f"range {part!r} runs backwards (write {b}-{a})")
            out.extend(range(a, b + 1))
    if not out:
        raise ConfigError(flag, "seeds", f"must name at least one seed, like 0-4 or 0,2,5 (got {text!r})")
    return sorted(set(out))


def parse_vary(items) -> dict[str, list[str]]:
    """``["circuit.plastic[0].eta=1e-4,3e-4"]`` as ``{key: [values]}`` (values as written,
    parsed later as any ``--set`` value is)."""
    out: dict[str, list[str]] = {}
    for item in items or ():
        key, sep, values = str(item).partition("=")
        key = key.strip()
        vals = [v.strip() for v in values.split(",") if v.strip()]
        if not sep or not key or not vals:
            raise ConfigError("--vary", key or str(item), f"must be KEY=V1,V2,... (got {item!r})")
        if key in out:
            raise ConfigError("--vary", key, "is varied twice")
        if len(set(vals)) != len(vals):
            raise ConfigError("--vary", key, f"repeats a value ({values})")
        out[key] = vals
    return out


def setting_key(item: str) -> str:
    """The key of a ``KEY=VALUE`` setting."""
    return str(item).split("=", 1)[0].strip()


def short_name(key: str) -> str:
    """The last part of a dotted key, without an index: ``circuit.plastic[0].eta`` -> ``eta``."""
    return re.sub(r"\[\d+\]", "", key.split(".")[-1])


@dataclass(frozen=True)
class Point:
    """One grid point: the value of each varied key."""

    index: int
    values: dict

    @property
    def overrides(self) -> tuple[str, ...]:
        return tuple(f"{k}={v}" for k, v in self.values.items())

    @property
    def label(self) -> str:
        if not self.values:
            return "base"
        shorts = [short_name(k) for k in self.values]
        names = shorts if len(set(shorts)) == len(shorts) else list(self.values)
        text = ",".join(f"{n}={v}" for n, v in zip(names, self.values.values()))
        return re.sub(r"[^A-Za-z0-9_.,=+-]", "_", text)


def grid(vary: dict[str, list[str]]) -> list[Point]:
    """Every combination of the varied values, the first key slowest."""
    keys = list(vary)
    return [Point(i, dict(zip(keys, combo))) for i, combo in enumerate(itertools.product(*vary.values()))]


# ----------------------------------------------------------------------- the runs

@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: what a worker needs to make it."""

    experiment: str
    point: int
    label: str
    seed: int
    overrides: tuple[str, ...]
    folder: str
    config_hash: str
    figures: bool = False


def plan(experiment, seeds, vary: dict[str, list[str]], sets=(), out: str | Path = ".",
         figures: bool = False) -> tuple[list[Point], list[RunSpec], object, dict]:
    """Every run of the sweep, checked before anything runs: each grid point's config is
    loaded (a bad key or value fails here, naming it) and hashed per seed.  Returns the
    points, the runs, the experiment's task and the first point's resolved config."""
    from ..experiment import check_seed, config_hash, load_experiment

    sets = tuple(sets)
    base = load_experiment(experiment, sets)[0]
    if hasattr(base, "parallel") and not any(setting_key(o) == "parallel" for o in sets):
        # the sweep's parallelism is across runs: a world process per run would only
        # compete with the other workers for the cores (same results bit for bit)
        sets = sets + ("parallel=false",)
    points = grid(vary)
    # absolute paths: a worker on another machine or in another folder finds the same files
    ref = str(Path(experiment).resolve()) if Path(experiment).is_file() else str(experiment)
    out = Path(out).resolve()
    labels = [p.label for p in points]
    if len(set(labels)) != len(labels):
        raise SweepError(f"two grid points would share a folder name ({labels})")
    specs, first = [], None
    for p in points:
        overrides = tuple(sets) + p.overrides
        cfg, path, task, files = load_experiment(experiment, overrides, resolved=True)
        first = first or to_dict(cfg)
        for seed in seeds:
            check_seed(seed)
            folder = Path(out) / "runs" / p.label / f"seed-{seed}"
            specs.append(RunSpec(ref, p.index, p.label, int(seed), overrides, str(folder),
                                 config_hash(cfg, files, seed), figures))
    return points, specs, task, first


def folder_state(spec: RunSpec) -> str:
    """``new`` (nothing there), ``done`` (complete, same config), ``redo`` (running,
    interrupted, failed or unreadable: to be made again) or ``conflict`` (complete, with
    another config: never touched)."""
    folder = Path(spec.folder)
    if not folder.exists() or (folder.is_dir() and not any(folder.iterdir())):
        return "new"
    try:
        info = store.read_json(folder / store.RUN_FILE)
    except store.RunError:
        return "redo"
    if not isinstance(info, dict) or info.get("status") != "complete":
        return "redo"
    if info.get("config_hash") != spec.config_hash:
        return "conflict"
    if not (folder / "summary.json").exists():
        return "redo"
    return "done"
