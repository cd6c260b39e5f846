"""What the run exporters (NWB, MCAP, the viewer) share: checks of the input run and the
output file, atomic writes through a path, and the run laid on one time base.

One time base: the phases of a run are laid one after another
(:meth:`snn_rat.results.store.Run.phase_offsets`), so ``t = 0`` is the start of the first
phase and every timestamp is in seconds of robot (simulated) time, never the wall clock.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import tempfile
from pathlib import Path

import numpy as np

from ..results.store import Run, RunError, file_mode, is_run_file


class ExportError(ValueError):
    """Bad input to an exporter: a run it cannot export or an output it must not replace."""


class OutputError(ExportError):
    """The output file cannot be written (no permission, a parent that is a file, a
    read-only file system); ``exit_code`` 2 for a bad path, 1 for a full disk or an I/O error."""

    def __init__(self, message: str, exit_code: int = 2):
        super().__init__(message)
        self.exit_code = exit_code


_NO_ROOM = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO)


def output_error(path: str | Path, exc: OSError) -> OutputError:
    """An :class:`OutputError` naming ``path`` and what the system said."""
    what = exc.strerror or str(exc)
    where = f" ({exc.filename})" if exc.filename and str(exc.filename) != str(path) else ""
    return OutputError(f"{path}: cannot be written: {what}{where}; nothing written",
                       exit_code=1 if exc.errno in _NO_ROOM else 2)


def check_output(path: str | Path, force: bool, run_dir: str | Path | None = None) -> Path:
    """The output path; an existing file is refused unless ``force``, a file of the run
    being read (``run_dir``: its ``run.json``, ``*.npz``, ``figures/``, ...) always, and so
    is a path whose folder cannot be made or written (a parent that is a file, no
    permission), before anything is read."""
    path = Path(path)
    if str(path) == "" or path.name in ("", ".", ".."):
        raise ExportError(f"{str(path)!r} is not a file name")
    if run_dir is not None and Path(run_dir).is_dir() and path.resolve() == Path(run_dir).resolve():
        raise ExportError(f"{path} is the run folder being read, not a file")
    if run_dir is not None and Path(run_dir).is_dir() and is_run_file(run_dir, path):
        raise ExportError(f"{path} is a file of the run {run_dir} being read; refusing to write over it "
                          "(choose an output outside the run's own files)")
    if path.is_dir():
        raise ExportError(f"{path} is a folder, not a file")
    if (path.exists() or path.is_symlink()) and not force:
        raise ExportError(f"{path} exists; use --force to replace it")
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        if parent.is_symlink():  # a link to nowhere
            break
        parent = parent.parent
    if parent.exists() and not parent.is_dir():
        raise ExportError(f"{path}: cannot be written: {parent} is not a folder; nothing written")
    if parent.is_dir() and not os.access(parent, os.W_OK | os.X_OK):
        raise ExportError(f"{path}: cannot be written: no permission to write in {parent}; nothing written")
    return path


def held_phases(run: Run) -> list[str]:
    """The run's phases that hold recorded ticks, in order (what an export of it holds)."""
    return [p for p in run.phases if "tick_t" in run.phase(p) and len(run.phase(p).t)]


def require_whole(run: Run, partial: bool, need_phases: bool = True) -> list[str]:
    """What the run lacks (:meth:`Run.missing`); a run that lacks anything is refused
    unless ``partial``, naming what is missing and the phases it holds.  With
    ``need_phases``, a run without a phase of recorded ticks is refused, ``partial`` or not."""
    missing = run.missing()
    held = require_phases(run) if need_phases else held_phases(run)
    if missing and not partial:
        raise ExportError(f"{run.path}: not a whole run: {'; '.join(missing)}; nothing written "
                          f"(--partial exports what it holds: phases {', '.join(held) or 'none'})")
    return missing


def partial_note(run: Run, phases: list[str]) -> str:
    """One sentence for a partial export: the phases it holds of those the config names,
    and what the run lacks; empty for a whole run."""
    missing = run.missing()
    if not missing:
        return ""
    named = run.named_phases
    of = f" (its config names {', '.join(named)})" if named else ""
    return f"PARTIAL RUN: holds phases {', '.join(phases) or 'none'}{of}; not whole: {'; '.join(missing)}."


def require_phases(run: Run) -> list[str]:
    """The run's closed-loop phases, each with ticks; a run without raises naming its folder."""
    for p in run.phases:
        view = run.phase(p)
        for key in ("tick_t", "tick_x", "tick_y", "spike_i", "spike_t", "neuron_names"):
            if key not in view:
                raise RunError(f"{view.path}: no array {key!r}; not a closed-loop phase file")
    phases = held_phases(run)
    if not phases:
        raise ExportError(f"{run.path}: no closed-loop phase with recorded ticks (phase_<name>.npz); "
                          "nothing to export" + (f" (not a whole run: {'; '.join(run.missing())})"
                                                 if run.missing() else ""))
    return phases


def has_sensors(run: Run, phase: str) -> bool:
    """Whether the phase kept its raw sensor readings (``record_sensors``)."""
    return "lidar_ranges" in run.phase(phase)


@contextlib.contextmanager
def atomic_path(path: Path):
    """Yield a temporary path beside ``path`` (with its suffix, which some writers check); when the block ends without an error the
    file is synced and renamed onto ``path`` (with the umask's permissions), otherwise
    removed, so an existing ``path`` is never left half written."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}")
    except OSError as exc:
        raise output_error(path, exc) from None
    os.close(fd)
    try:
        try:
            yield Path(tmp)
            os.chmod(tmp, file_mode())
            with open(tmp, "rb") as fh:
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        except OSError as exc:
            raise output_error(path, exc) from exc
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def jpeg_frames(view) -> list[bytes]:
    """The JPEG bytes of every recorded camera frame of a saved phase."""
    data, off = view["camera_jpeg"], view["camera_jpeg_offsets"]
    return [data[off[i]:off[i + 1]].tobytes() for i in range(len(off) - 1)]


def population(name: str, circuit: dict) -> str:
    """A neuron's population from the run's resolved circuit: its ``population`` key, else
    its name less a ``_<number>`` tail (``place_2`` -> ``place``)."""
    for n in circuit.get("neurons", []):
        if n.get("name") == name and n.get("population"):
            return n["population"]
    return re.sub(r"_\d+$", "", name)


def period_s(run: Run, phase: str) -> float:
    """The control period (s) of a phase, from its tick times (the robot file's otherwise)."""
    t = run.phase(phase).t
    if len(t) > 1:
        return float(t[1] - t[0])
    return float(run.config.get("robot", {}).get("physics", {}).get("control_period_s", 0.05))


def colors(run: Run, phase: str) -> list[str]:
    view = run.phase(phase)
    return [str(c) for c in view["colors"]] if "colors" in view else []


def plastic_labels(run: Run, phase: str) -> list[str]:
    view = run.phase(phase)
    return [str(x) for x in view["plastic_labels"]] if "plastic_labels" in view else []


def thresholds(run: Run) -> dict:
    """The decision thresholds of the run's bindings: ``vibration`` (m/s^2) and, per
    colour, the fraction at which its neuron starts to be driven (``fraction_min``)."""
    out = {"vibration": None, "colors": {}}
    for spec in run.config.get("bindings", {}).get("inputs", {}).values():
        if spec.get("channel") == "vibration" and spec.get("threshold_m_s2") is not None:
            out["vibration"] = float(spec["threshold_m_s2"])
        if spec.get("channel") == "color" and spec.get("fraction_min") is not None:
            out["colors"][spec.get("color") or "red"] = float(spec["fraction_min"])
    return out


def config_json(run: Run) -> str:
    """The run's resolved config as canonical JSON (sorted keys): the same run, the same text."""
    return json.dumps(run.config, sort_keys=True, default=_plain)


def _plain(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    return str(obj)
