"""The names of a run folder (:mod:`snn_rat.results.store` describes it): its files
(:data:`RUN_FILES`, :func:`is_run_file`), the statuses of ``run.json``, the room it
reserves, the error of a folder that cannot be read (:class:`RunError`) and the reading
of its JSON files (:func:`read_json`)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

RUN_FILE = "run.json"
RUN_FILES = (RUN_FILE, "config.json", "summary.json", "events.json", "schema.json", "timing.json", "circuit.nir")
STATUSES = ("running", "complete", "interrupted", "failed")
RUN_FILE_RESERVE = 8192


class RunError(ValueError):
    """A run folder is missing, incomplete in a way that cannot be read, or corrupt."""


def read_json(path: str | Path) -> Any:
    """Read a JSON file of a run folder; a missing or corrupt file raises :class:`RunError`."""
    path = Path(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RunError(f"{path}: missing; is {path.parent} a run folder?") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RunError(f"{path}: corrupt JSON ({exc})") from None


def is_run_file(run_dir: str | Path, path: str | Path) -> bool:
    """Whether ``path`` (existing or not, through any link) is, or would become, a file of
    the run folder ``run_dir``: one of :data:`RUN_FILES`, an array file (``*.npz``, which
    :func:`load_run` reads) or anything under ``figures/``."""
    run_dir, path = Path(run_dir).resolve(), Path(path).resolve()
    if path == run_dir:
        return True
    if path.parent == run_dir:
        return path.name in RUN_FILES or path.suffix == ".npz"
    return run_dir / "figures" in path.parents
