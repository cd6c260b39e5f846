"""The run directory: save and load.

A run is a folder::

    run.json        kind, status (running | complete | interrupted), seed, package version
    config.json     the resolved configuration (every key, after overrides)
    <name>.npz      arrays, by name
    summary.json    metrics
    figures/        PNG figures drawn from the saved data

Every file is written atomically (a temporary file in the same folder, then
``os.replace``), so a crash never leaves half a file.  A folder that already holds files
is never written into: :func:`create_run_dir` refuses it, so nothing saved is lost.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__

RUN_FILE = "run.json"
STATUSES = ("running", "complete", "interrupted")


class RunError(ValueError):
    """A run folder is missing, incomplete in a way that cannot be read, or corrupt."""


def _atomic_write(path: Path, write) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _json_default(obj: Any):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"cannot write {type(obj).__name__} as JSON")


def write_json(path: Path, data: Any) -> None:
    text = json.dumps(data, indent=2, default=_json_default, allow_nan=True) + "\n"
    _atomic_write(Path(path), lambda fh: fh.write(text.encode("utf-8")))


def write_arrays(path: Path, arrays: dict[str, np.ndarray]) -> None:
    _atomic_write(Path(path), lambda fh: np.savez_compressed(fh, **arrays))


def create_run_dir(out: str | Path, kind: str, seed: int, config: dict) -> Path:
    """Create a new run folder at ``out`` and mark it running.

    ``out`` must not exist or be an empty folder: an existing run is never overwritten.
    """
    out = Path(out)
    if out.exists():
        if not out.is_dir():
            raise RunError(f"{out}: exists and is not a folder; choose another --out")
        if any(out.iterdir()):
            raise RunError(f"{out}: folder is not empty; refusing to overwrite it (choose another --out)")
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "config.json", config)
    write_json(out / RUN_FILE, {"kind": kind, "status": "running", "seed": seed,
                                "version": __version__})
    return out


def mark(run_dir: Path, status: str, **extra) -> None:
    """Set the run's status (``complete`` or ``interrupted``)."""
    if status not in STATUSES:
        raise ValueError(f"status must be one of {STATUSES}")
    info = _read_json(Path(run_dir) / RUN_FILE)
    info.update(status=status, **extra)
    write_json(Path(run_dir) / RUN_FILE, info)


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RunError(f"{path}: missing; is {path.parent} a run folder?") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RunError(f"{path}: corrupt JSON ({exc})") from None


def read_json(path: str | Path) -> Any:
    """Read a JSON file of a run folder; a missing or corrupt file raises :class:`RunError`."""
    return _read_json(Path(path))


@dataclass
class Run:
    """A saved run, as loaded by :func:`load_run`."""

    path: Path
    info: dict
    config: dict
    summary: dict
    arrays: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    events: list = field(default_factory=list)

    @property
    def kind(self) -> str:
        return self.info.get("kind", "")

    @property
    def complete(self) -> bool:
        return self.info.get("status") == "complete"

    @property
    def phases(self) -> list[str]:
        """Names of the closed-loop phases saved in this run, in the order they ran."""
        order = list(self.config.get("experiment", {}).get("phases", {}))
        saved = [k[len("phase_"):] for k in self.arrays if k.startswith("phase_")]
        return [p for p in order if p in saved] + [p for p in saved if p not in order]

    def phase(self, name: str) -> dict[str, np.ndarray]:
        return self[f"phase_{name}"]

    def phase_offsets(self) -> dict[str, float]:
        """Start time (s) of each phase when the phases are laid one after another."""
        out, offset = {}, 0.0
        for ph in self.phases:
            out[ph] = offset
            t = self.phase(ph)["tick_t"]
            if len(t):
                offset += float(t[-1] + (t[1] - t[0] if len(t) > 1 else 0.0))
        return out

    def timeline(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Per-tick array ``tick_<name>`` of every phase, one after another, with its times."""
        offsets = self.phase_offsets()
        ts = [self.phase(ph)["tick_t"] + offsets[ph] for ph in self.phases]
        vs = [self.phase(ph)[f"tick_{name}"] for ph in self.phases]
        if not ts:
            return np.zeros(0), np.zeros(0)
        return np.concatenate(ts), np.concatenate(vs)

    def spikes(self, phase: str) -> dict[str, np.ndarray]:
        """Spike times (s from the phase start) of every neuron of a phase, by name."""
        d = self.phase(phase)
        names = [str(n) for n in d["neuron_names"]]
        return {n: d["spike_t"][d["spike_i"] == k] for k, n in enumerate(names)}

    def __getitem__(self, name: str) -> dict[str, np.ndarray]:
        try:
            return self.arrays[name]
        except KeyError:
            raise KeyError(f"{self.path}: no array file {name}.npz (has {sorted(self.arrays)})") from None


def load_run(folder: str | Path) -> Run:
    """Load a run folder: its info, config, summary and every ``.npz`` array file."""
    folder = Path(folder)
    if not folder.is_dir():
        raise RunError(f"{folder}: not a folder")
    info = _read_json(folder / RUN_FILE)
    if not isinstance(info, dict) or info.get("status") not in STATUSES:
        raise RunError(f"{folder / RUN_FILE}: corrupt (no valid 'status')")
    config = _read_json(folder / "config.json")
    summary = _read_json(folder / "summary.json") if (folder / "summary.json").exists() else {}
    arrays = {}
    for npz in sorted(folder.glob("*.npz")):
        try:
            with np.load(npz, allow_pickle=False) as data:
                arrays[npz.stem] = {k: data[k] for k in data.files}
        except Exception as exc:  # zipfile.BadZipFile, ValueError, OSError, EOFError
            raise RunError(f"{npz}: corrupt array file ({type(exc).__name__}: {exc})") from None
    events = _read_json(folder / "events.json") if (folder / "events.json").exists() else []
    return Run(path=folder, info=info, config=config, summary=summary, arrays=arrays, events=events)
