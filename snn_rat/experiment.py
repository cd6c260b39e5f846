"""Experiments: load a protocol file, run its task into a run folder, draw its figures.

An experiment file names its ``kind``; the kind's task (:mod:`snn_rat.tasks`) gives its
config class (strict, see :mod:`snn_rat.core.config`), its runner and its figures.
``--set KEY=VALUE`` overrides keys of the experiment file itself (``walk.duration_s=60``,
``arena=two_cues``); keys starting with ``arena.``, ``robot.``, ``circuit.`` or
``bindings.`` belong to the files the experiment names, and an override that nothing uses
is an error rather than silently ignored.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .core.config import ConfigError, apply_overrides, build, load_toml, to_dict
from .core.provenance import package_commit
from .core.resources import resolve
from .core.signals import StopRequest, exit_code, signal_name
from .results import store
from .tasks import get_task, kinds
from .worlds import DEFAULT_WORLD

OTHER_FILES = ("arena", "robot", "circuit", "bindings")
DEFAULT_EXPERIMENT = "associative_learning"


def _head(item: str) -> str:
    return item.split("=", 1)[0].strip().split(".")[0].split("[")[0]


def _addresses_file(item: str) -> bool:
    """``arena.radius_m=1`` addresses the arena file; ``arena=two_cues`` the experiment's key."""
    key = item.split("=", 1)[0].strip()
    return _head(item) in OTHER_FILES and key != _head(item)


def load_experiment(name: str | Path, overrides: tuple[str, ...] = (), *, resolved: bool = False):
    """Read and validate an experiment file (a path or a bundled name) and the files it
    names (:func:`prepare`); returns ``(config, path, task)``, and with ``resolved=True``
    also the files it names as loaded (what the task's ``check`` returns; ``None`` for a
    task without one)."""
    p = prepare(name, overrides)
    return (p.cfg, p.path, p.task, p.files) if resolved else (p.cfg, p.path, p.task)


def _canonical(obj):
    """Plain data for hashing: dataclasses as dicts, paths by file name only (a path
    differs between machines and installs, the file it names does not).  A dataclass's
    keys named in its ``HASH_NEUTRAL`` (name -> default) are left out at that default:
    keys added after runs were first hashed, so that those runs keep their hash."""
    if isinstance(obj, Path):
        return obj.name
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        neutral = getattr(type(obj), "HASH_NEUTRAL", {})
        return {f.name: _canonical(getattr(obj, f.name)) for f in dataclasses.fields(obj)
                if not (f.name in neutral and getattr(obj, f.name) == neutral[f.name])}
    if isinstance(obj, dict):
        return {str(k): _canonical(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    return obj


# keys that choose how a run executes, not what it computes: the world in its own process
# or in the run's gives the same run bit for bit (tests/test_closed_loop.py)
EXECUTION_KEYS = ("parallel",)
# keys added after runs were first hashed, left out of the hash at their default so that a
# run made before them keeps its hash (and a sweep folder of it resumes): name -> default
HASH_NEUTRAL_DEFAULTS = {"world": DEFAULT_WORLD}


def config_hash(cfg, files, seed: int) -> str:
    """SHA-256 (hex) of what decides a run's result: the resolved experiment (less
    :data:`EXECUTION_KEYS`, and the keys of :data:`HASH_NEUTRAL_DEFAULTS` at their
    default), the resolved files it names (arena, robot, circuit,
    bindings, after every override) and the seed.  ``run.json`` keeps it, so a sweep can
    tell a finished run of the same config from one of another."""
    return _sha256({"experiment": _hashed_experiment(cfg), "files": _canonical(files), "seed": int(seed)})


def setup_hash(cfg, files) -> str:
    """SHA-256 (hex) of what decides a run's result but its seed: :func:`config_hash`'s
    data without the run's seed and the experiment file's own.  Runs of one set-up on
    several seeds share it, whichever checkout or machine made them (paths count by file
    name), so a table that pools runs by set-up reads it from ``run.json``."""
    exp = _hashed_experiment(cfg)
    if isinstance(exp, dict):
        exp = {k: v for k, v in exp.items() if k != "seed"}
    return _sha256({"experiment": exp, "files": _canonical(files)})


def _hashed_experiment(cfg):
    exp = _canonical(cfg)
    if isinstance(exp, dict):
        exp = {k: v for k, v in exp.items() if k not in EXECUTION_KEYS
               and not (k in HASH_NEUTRAL_DEFAULTS and v == HASH_NEUTRAL_DEFAULTS[k])}
    return exp


def _sha256(data) -> str:
    text = json.dumps(data, sort_keys=True, allow_nan=True, default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def check_seed(seed) -> int:
    """A seed is a whole number >= 0 (the streams of :mod:`snn_rat.core.seeding` are
    keyed by it)."""
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError("--seed", "seed", f"must be a whole number >= 0 (got {seed!r})")
    return seed


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by SIGINT or SIGTERM (or a second Ctrl-C).  Its folder holds every
    phase finished before, the phase under way as far as it ran (marked incomplete), and
    ``run.json`` says ``interrupted`` and where.  ``exit_code`` is 130 or 143."""

    def __init__(self, run_dir: Path, signum: int, where: dict, status: str = "interrupted"):
        self.run_dir, self.signum, self.where, self.status = Path(run_dir), signum, where, status
        self.exit_code = exit_code(signum)
        super().__init__(self.message)

    @property
    def message(self) -> str:
        at = ""
        if self.where.get("phase"):
            at = f" in {self.where['phase']} at t = {self.where['t_s']:g} s (tick {self.where['tick']})"
        elif self.where.get("before"):
            at = f" before {self.where['before']}"
        kept = ("the run had finished; nothing is lost" if self.status == "complete"
                else "the data so far is saved, marked interrupted")
        return f"stopped by {signal_name(self.signum)}{at}; {kept}: {self.run_dir}"


class RunFailed(RuntimeError):
    """A run ended by an exception (a dead world process, a failed write, a bug); its
    folder holds the phases finished before, the partial phase where the disk allowed,
    and ``run.json`` says ``failed`` with the error and its traceback."""

    def __init__(self, run_dir: Path, error: str):
        self.run_dir, self.error = Path(run_dir), error
        super().__init__(f"{error}; the run folder {self.run_dir} is marked failed")


class FiguresFailed(RuntimeError):
    """The run is complete and saved, but its figures could not be written (no space, no
    permission); ``snn-rat plot RUN`` draws them later."""

    def __init__(self, run_dir: Path, error: str):
        self.run_dir, self.error = Path(run_dir), error
        super().__init__(f"the run is complete, but its figures were not drawn: {error}; "
                         f"redraw them with: snn-rat plot {self.run_dir}")


def _where(cut) -> dict:
    rec = cut.record
    if rec is None:
        return {"before": cut.before} if cut.before else {}
    tick = len(rec.ticks["t"])
    return {"phase": rec.name, "tick": tick, "t_s": round(tick * rec.period_s, 9), "saved": not cut.hard}


@dataclass(frozen=True)
class Prepared:
    """An experiment read once: its config, the path of its file, its task, the files it
    names as loaded (``task.check``'s result, handed to ``task.run``) and the overrides
    they were read with.  :func:`prepare` makes it; :func:`run_experiment` runs it."""

    cfg: Any
    path: Path
    task: Any
    files: Any
    overrides: tuple[str, ...]


def prepare(name: str | Path = DEFAULT_EXPERIMENT, overrides: tuple[str, ...] = ()) -> Prepared:
    """Read and check an experiment file and every file it names, once, before any folder
    exists: the experiment's own keys with the overrides that address it applied, then
    the task's ``check``, which loads the files it names with the others."""
    overrides = tuple(overrides)
    path = resolve(name, "experiments")
    raw = load_toml(path)
    kind = raw.get("kind")
    try:
        task = get_task(kind)
    except KeyError:
        raise ConfigError(str(path), "kind", f"must be one of {kinds()} (got {kind!r})") from None
    for item in overrides:
        if _addresses_file(item) and _head(item) not in task.files:
            raise ConfigError(f"--set {item}", item.split("=", 1)[0],
                              f"addresses a {_head(item)} file, which a {kind!r} experiment does not use")
    own = [o for o in overrides if not _addresses_file(o)]
    raw = apply_overrides(raw, own, "", str(path))
    source = f"{path} (with --set {' --set '.join(own)})" if own else str(path)
    cfg = build(task.config, raw, source)
    try:
        files = task.check(cfg, tuple(o for o in overrides if _addresses_file(o))) if task.check else None
    except ConfigError as exc:
        if exc.source != "experiment":
            raise
        raise ConfigError(source, exc.key, exc.message) from None
    return Prepared(cfg, path, task, files, overrides)


def run_experiment(name: str | Path = DEFAULT_EXPERIMENT, out: str | Path | None = None,
                   seed: int | None = None, overrides: tuple[str, ...] = (),
                   figures: bool = True, progress=None, prepared: Prepared | None = None, live=None) -> store.Run:
    """Run an experiment file into a new run folder and return the loaded run.

    ``seed`` replaces the file's seed; ``out`` defaults to a new
    ``runs/<name>-DATE-TIME-XXXXXX``.  The folder must not exist or be empty (nothing
    saved is ever overwritten).  ``prepared`` (from :func:`prepare`) is the experiment
    already read, so that no file is read twice; ``name`` and ``overrides`` are then its.

    Signals follow :mod:`snn_rat.core.signals`: the first SIGINT or SIGTERM ends the phase
    at the end of its tick and raises :class:`RunInterrupted`; an exception during the run
    marks the folder ``failed`` and raises :class:`RunFailed` (its cause chained).

    ``live`` (:func:`snn_rat.export.live.start_live`) streams the run as it goes, for a task
    that has a closed loop (``task.live``); it changes nothing in the run.
    """
    from .loop import Interrupted, describe  # the loop pulls in OpenCV: not at import

    p = prepared if prepared is not None else prepare(name, tuple(overrides))
    cfg, path, task, files, overrides = p.cfg, p.path, p.task, p.files, p.overrides
    others = tuple(o for o in overrides if _addresses_file(o))
    seed = check_seed(cfg.seed if seed is None else seed)
    if live is not None and not task.live:
        raise ConfigError("--live", "live", f"a {task.kind!r} experiment has no closed loop to stream")
    streamed = {"live": live} if live is not None else {}
    out = Path(out) if out is not None else store.unique_run_dir(cfg.name)
    config = {"experiment": to_dict(cfg), "source": str(path), "seed": seed,
              "overrides": list(overrides)}
    run_dir = store.create_run_dir(out, task.kind, seed, config, config_hash=config_hash(cfg, files, seed),
                                   setup_hash=setup_hash(cfg, files), commit=package_commit())
    with StopRequest() as stop:
        try:
            task.run(cfg, seed, run_dir, progress=progress, overrides=others, stop=stop, files=files, **streamed)
        except Interrupted as cut:
            signum = cut.signum or stop.signum or 2
            where = _where(cut)
            _mark(run_dir, "interrupted", signal=signal_name(signum), stopped=where)
            raise RunInterrupted(run_dir, signum, where) from None
        except KeyboardInterrupt:
            _mark(run_dir, "interrupted", signal="SIGINT", stopped={"saved": False})
            raise RunInterrupted(run_dir, 2, {}) from None
        except Exception as exc:  # noqa: BLE001 - every failure leaves the folder marked
            error = describe(exc)
            for note in getattr(exc, "__notes__", ()):
                error += f" ({note})"
            _mark(run_dir, "failed", error=error, traceback=traceback.format_exc())
            raise RunFailed(run_dir, error) from exc
    _mark(run_dir, "complete")
    if stop.signum is not None:
        raise RunInterrupted(run_dir, stop.signum, {}, status="complete")
    run = store.load_run(run_dir)
    if figures:
        try:
            save_figures(run)
        except OSError as exc:
            raise FiguresFailed(run_dir, describe(exc)) from exc
    return run


def _mark(run_dir: Path, status: str, **extra) -> None:
    """Record the run's status; if even that fails, the folder says ``running`` and the
    caller's exception still names the cause."""
    try:
        store.mark(run_dir, status, **extra)
    except OSError:
        pass


def save_figures(run: store.Run) -> list[Path]:
    """Draw every figure of a saved run (its task's); returns the file paths."""
    try:
        task = get_task(run.kind)
    except KeyError:
        raise ValueError(f"{run.path}: no figures defined for runs of kind {run.kind!r}") from None
    return task.figures(run)


def summary_lines(run: store.Run) -> list[str]:
    """What the command line prints after a run (its task's words)."""
    try:
        return get_task(run.kind).summary_lines(run)
    except KeyError:
        return []
