"""The run folder: save, and load lazily as a typed result.

A run is a folder::

    run.json        kind, status (running | complete | interrupted | failed), seed, package
                    version, the hash of the resolved config with and without the seed
                    (config_hash, setup_hash), the package's commit when it runs from a
                    git checkout; for a run cut short, where it stopped and why
    timing.json     wall-clock time of each phase and of the parts of its tick
    config.json     the resolved configuration (every key, after overrides)
    schema.json     every recorded stream with its unit and rate (closed-loop runs)
    <name>.npz      arrays, by name (a closed-loop phase: phase_<name>.npz)
    events.json     behavioural events (closed-loop runs)
    summary.json    metrics
    figures/        PNG figures drawn from the saved data

Every file is written atomically (a temporary file in the same folder, then
``os.replace``), so a crash never leaves half a file, and with the permissions the
process's umask gives (0644 under umask 022).  Array files are zip archives written with
fixed entry dates, so the same data gives the same bytes.  A folder that already holds
files is never written into: :func:`create_run_dir` refuses it, so nothing saved is lost.

``run.json`` is written with room to spare (padded to :data:`RUN_FILE_RESERVE` bytes), so
that :func:`mark` can still record ``failed`` in place when the disk is full.

This module writes a run; :mod:`snn_rat.results.reading` reads one back
(:func:`load_run`, :class:`Run`) and :mod:`snn_rat.results.folder` holds the folder's names
(:data:`RUN_FILES`, :class:`RunError`, :func:`read_json`); every name of the two is
importable from here.
"""

from __future__ import annotations

import errno
import json
import os
import secrets
import tempfile
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from .folder import RUN_FILE, RUN_FILE_RESERVE, RUN_FILES, STATUSES, RunError, is_run_file, read_json
from .reading import PhaseView, Run, load_run

_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def _umask() -> int:
    """The process's umask, read without changing it where the system allows."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except OSError:
        pass
    old = os.umask(0o022)
    os.umask(old)
    return old


def file_mode() -> int:
    """Permissions of a new file under the process's umask (0644 under umask 022)."""
    return 0o666 & ~_umask()


def atomic_write(path: Path, write) -> None:
    """Write ``path`` through a temporary file in its folder (``write(fh)`` fills the
    binary file), then ``os.replace``; an ``OSError`` (no space, no permission, a
    file-size limit) names ``path`` and leaves the old file, if any, as it was."""
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        exc.filename = str(path)
        raise
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; a run is shared as any file
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError) and exc.filename in (None, tmp):
            exc.filename = str(path)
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
    atomic_write(Path(path), lambda fh: fh.write(text.encode("utf-8")))


def _savez(fh, arrays: dict[str, np.ndarray]) -> None:
    """``numpy.savez_compressed``, with a fixed date on every entry (numpy stamps the
    wall clock), so the same arrays make the same file; ``numpy.load`` reads it."""
    with zipfile.ZipFile(fh, mode="w", compression=zipfile.ZIP_DEFLATED, allowZip64=True) as zf:
        for key, value in arrays.items():
            info = zipfile.ZipInfo(f"{key}.npy", date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            with zf.open(info, "w", force_zip64=True) as out:
                np.lib.format.write_array(out, np.asanyarray(value), allow_pickle=False)


def write_arrays(path: Path, arrays: dict[str, np.ndarray]) -> None:
    atomic_write(Path(path), lambda fh: _savez(fh, arrays))


def _run_file_text(info: dict) -> bytes:
    data = json.dumps(info, indent=2, default=_json_default, allow_nan=True).encode("utf-8")
    return data.ljust(RUN_FILE_RESERVE - 1) + b"\n"


def _write_run_file(run_dir: Path, info: dict) -> None:
    """``run.json``, atomically; when the disk refuses a new file, in place within the
    room reserved at creation (the status of a run must survive a full disk)."""
    path = Path(run_dir) / RUN_FILE
    data = _run_file_text(info)
    try:
        atomic_write(path, lambda fh: fh.write(data))
    except OSError as exc:
        if exc.errno not in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG) or not path.exists():
            raise
        if len(data) > max(path.stat().st_size, RUN_FILE_RESERVE):
            info = {**info, "error": str(info.get("error", ""))[:1000]}
            info.pop("traceback", None)
            data = _run_file_text(info)
        size = path.stat().st_size
        with open(path, "r+b") as fh:
            fh.write(data + b" " * max(0, size - len(data)))
            fh.flush()
            os.fsync(fh.fileno())


def unique_run_dir(name: str, root: str | Path = "runs") -> Path:
    """A new, empty folder ``root/<name>-<date>-<time>-<6 hex digits>``, created here and
    now (``mkdir`` fails if it exists), so runs started in the same second, in parallel
    processes, never share a folder."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    Path(root).mkdir(parents=True, exist_ok=True)
    while True:
        out = Path(root) / f"{name}-{stamp}-{secrets.token_hex(3)}"
        try:
            out.mkdir()
            return out
        except FileExistsError:
            continue


def create_run_dir(out: str | Path, kind: str, seed: int, config: dict, config_hash: str | None = None,
                   setup_hash: str | None = None, commit: str | None = None) -> Path:
    """Create a new run folder at ``out`` and mark it running.  ``run.json`` keeps
    ``config_hash`` (of the resolved config and the seed,
    :func:`snn_rat.experiment.config_hash`), ``setup_hash`` (the same without the seed,
    :func:`snn_rat.experiment.setup_hash`) and ``commit`` (the package's checkout,
    :func:`snn_rat.core.provenance.package_commit`), each where given.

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
    info = {"kind": kind, "status": "running", "seed": seed, "version": __version__}
    for key, value in (("config_hash", config_hash), ("setup_hash", setup_hash), ("commit", commit)):
        if value is not None:
            info[key] = value
    _write_run_file(out, info)
    return out


def mark(run_dir: Path, status: str, **extra) -> None:
    """Set the run's status (``complete``, ``interrupted`` or ``failed``) and add ``extra``
    (where it stopped, the error); works on a full disk (see :data:`RUN_FILE_RESERVE`)."""
    if status not in STATUSES:
        raise ValueError(f"status must be one of {STATUSES}")
    info = read_json(Path(run_dir) / RUN_FILE)
    info.update(status=status, **extra)
    _write_run_file(Path(run_dir), info)


__all__ = ["RUN_FILE", "RUN_FILES", "RUN_FILE_RESERVE", "STATUSES", "PhaseView", "Run", "RunError", "atomic_write",
           "create_run_dir", "file_mode", "is_run_file", "load_run", "mark", "read_json", "unique_run_dir",
           "write_arrays", "write_json"]
