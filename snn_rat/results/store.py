"""The run folder: save, and load lazily as a typed result.

A run is a folder::

    run.json        kind, status (running | complete | interrupted | failed), seed, package
                    version, the hash of the resolved config; for a run cut short, where
                    it stopped and why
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

RUN_FILE = "run.json"
RUN_FILES = (RUN_FILE, "config.json", "summary.json", "events.json", "schema.json", "timing.json", "circuit.nir")
STATUSES = ("running", "complete", "interrupted", "failed")
RUN_FILE_RESERVE = 8192
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


class RunError(ValueError):
    """A run folder is missing, incomplete in a way that cannot be read, or corrupt."""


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


def create_run_dir(out: str | Path, kind: str, seed: int, config: dict, config_hash: str | None = None) -> Path:
    """Create a new run folder at ``out`` and mark it running; ``config_hash`` (of the
    resolved config, :func:`snn_rat.experiment.config_hash`) goes into ``run.json``.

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
    if config_hash is not None:
        info["config_hash"] = config_hash
    _write_run_file(out, info)
    return out


def mark(run_dir: Path, status: str, **extra) -> None:
    """Set the run's status (``complete``, ``interrupted`` or ``failed``) and add ``extra``
    (where it stopped, the error); works on a full disk (see :data:`RUN_FILE_RESERVE`)."""
    if status not in STATUSES:
        raise ValueError(f"status must be one of {STATUSES}")
    info = _read_json(Path(run_dir) / RUN_FILE)
    info.update(status=status, **extra)
    _write_run_file(Path(run_dir), info)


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


class PhaseView:
    """One saved phase, read from its ``.npz`` on first access.  ``view[key]`` is the raw
    array (``tick_x``); :meth:`stream` gives a tick stream by its schema name."""

    def __init__(self, path: Path):
        self.path = path
        self._data: dict[str, np.ndarray] | None = None

    def _load(self) -> dict[str, np.ndarray]:
        if self._data is None:
            try:
                with np.load(self.path, allow_pickle=False) as data:
                    self._data = {k: data[k] for k in data.files}
            except Exception as exc:  # zipfile.BadZipFile, ValueError, OSError, EOFError
                raise RunError(f"{self.path}: corrupt array file ({type(exc).__name__}: {exc})") from None
        return self._data

    def __getitem__(self, key: str) -> np.ndarray:
        data = self._load()
        try:
            return data[key]
        except KeyError:
            raise KeyError(f"{self.path}: no array {key!r}") from None

    def __contains__(self, key: str) -> bool:
        return key in self._load()

    def keys(self):
        return self._load().keys()

    def items(self):
        return self._load().items()

    def __iter__(self):
        return iter(self._load())

    def stream(self, name: str) -> np.ndarray:
        """Tick stream ``name`` (``x``, ``red_fraction``, ``plastic_weights``, ...)."""
        return self[f"tick_{name}"]

    @property
    def t(self) -> np.ndarray:
        return self["tick_t"]

    @property
    def complete(self) -> bool:
        """Whether the phase ran to its end (``False``: cut by a stop or a failure)."""
        return bool(self["complete"]) if "complete" in self else True

    @property
    def names(self) -> list[str]:
        return [str(n) for n in self["neuron_names"]]

    def spike_trains(self) -> dict[str, np.ndarray]:
        """Spike times (s from the phase start) of every neuron, by name."""
        i, t = self["spike_i"], self["spike_t"]
        return {n: t[i == k] for k, n in enumerate(self.names)}

    def column(self, stream: str, label: str) -> np.ndarray:
        """One column of a 2-D tick stream: ``counts``/``rates`` by neuron name,
        ``plastic_weights`` by ``pre->post``."""
        labels = self.names if stream in ("counts", "rates") else [str(x) for x in self["plastic_labels"]]
        if label not in labels:
            raise KeyError(f"{self.path}: {stream} has no column {label!r} (has {labels})")
        return self.stream(stream)[:, labels.index(label)]


class Run:
    """A saved run, as loaded by :func:`load_run`: ``info``, ``config``, ``summary``,
    ``events`` and ``schema`` are read at once, array files on first access."""

    def __init__(self, path: Path, info: dict, config: dict, summary: dict, files: dict[str, Path],
                 events: list, schema: dict, present: tuple[str, ...] | None = None,
                 cut: tuple[str, ...] = ()):
        self.path = path
        self.info = info
        self.config = config
        self.summary = summary
        self.events = events
        self.schema = schema
        self._views = {name: PhaseView(p) for name, p in files.items()}
        self._present = set(RUN_FILES if present is None else present)  # the JSON files found
        self._cut = tuple(cut)  # array files that say their phase was cut short

    @property
    def kind(self) -> str:
        return self.info.get("kind", "")

    @property
    def status(self) -> str:
        """``running`` (the process ended without saying why, or still runs),
        ``complete``, ``interrupted`` or ``failed``; see :attr:`info` for where and why."""
        return self.info.get("status", "")

    @property
    def complete(self) -> bool:
        """Whether the run is whole: ``run.json`` says ``complete`` and the folder holds every
        file its config names (:meth:`missing` is empty)."""
        return not self.missing()

    @property
    def named_phases(self) -> list[str]:
        """The closed-loop phases the run's config names, in order (saved or not)."""
        return list(_phases_of(self.config))

    def missing(self) -> list[str]:
        """What keeps the run from being whole, one short phrase each (empty for a whole
        run): a status other than ``complete``, ``summary.json`` missing, a phase of the
        config without its ``phase_<name>.npz`` (or cut short, or one it does not name),
        and for a closed-loop run ``events.json`` or ``schema.json`` missing."""
        out = []
        if self.status != "complete":
            out.append(f"{RUN_FILE} says {self.status!r}")
        if "summary.json" not in self._present:
            out.append("summary.json missing")
        named = self.named_phases
        for ph in named:
            if f"phase_{ph}" not in self._views:
                out.append(f"phase_{ph}.npz missing")
            elif f"phase_{ph}" in self._cut:
                out.append(f"phase_{ph}.npz cut short")
        for stem in self._views:
            if stem.startswith("phase_") and stem[len("phase_"):] not in named:
                out.append(f"{stem}.npz is of a phase the config does not name")
        if named:
            out.extend(f"{name} missing" for name in ("events.json", "schema.json") if name not in self._present)
        return out

    def phase_status(self) -> dict[str, bool]:
        """Each saved phase, in order, and whether it ran to its end."""
        return {ph: self.phase(ph).complete for ph in self.phases}

    @property
    def arrays(self) -> dict[str, PhaseView]:
        """Every array file of the run, by stem (``phase_training``, ``world``)."""
        return dict(self._views)

    @property
    def phases(self) -> list[str]:
        """Names of the closed-loop phases saved in this run, in the order they ran."""
        order = list(self.config.get("experiment", {}).get("phases", {}))
        saved = [k[len("phase_"):] for k in self._views if k.startswith("phase_")]
        return [p for p in order if p in saved] + [p for p in saved if p not in order]

    def phase(self, name: str) -> PhaseView:
        return self[f"phase_{name}"]

    def phase_config(self, name: str) -> dict:
        """The resolved config of phase ``name``."""
        return self.config.get("experiment", {}).get("phases", {}).get(name, {})

    def phase_offsets(self) -> dict[str, float]:
        """Start time (s) of each phase when the phases are laid one after another."""
        out, offset = {}, 0.0
        for ph in self.phases:
            out[ph] = offset
            t = self.phase(ph).t
            if len(t):
                offset += float(t[-1] + (t[1] - t[0] if len(t) > 1 else 0.0))
        return out

    def timeline(self, name: str, column: str | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Tick stream ``name`` (one ``column`` of a 2-D stream) of every phase, one after
        another, with its times."""
        offsets = self.phase_offsets()
        ts, vs = [], []
        for ph in self.phases:
            view = self.phase(ph)
            ts.append(view.t + offsets[ph])
            vs.append(view.column(name, column) if column is not None else view.stream(name))
        if not ts:
            return np.zeros(0), np.zeros(0)
        return np.concatenate(ts), np.concatenate(vs)

    def spikes(self, phase: str) -> dict[str, np.ndarray]:
        """Spike times (s from the phase start) of every neuron of a phase, by name."""
        return self.phase(phase).spike_trains()

    def unit(self, stream: str) -> str:
        """The unit of a recorded stream, from ``schema.json``."""
        try:
            return self.schema["streams"][stream]["unit"]
        except KeyError:
            raise KeyError(f"{self.path}: schema.json declares no stream {stream!r}") from None

    def __getitem__(self, name: str) -> PhaseView:
        try:
            return self._views[name]
        except KeyError:
            raise KeyError(f"{self.path}: no array file {name}.npz (has {sorted(self._views)})") from None


def _check_npz(npz: Path) -> bool:
    """Open the archive's index (cheap) so a corrupt file is reported at load time; whether
    the file says its phase ran to its end (its ``complete`` flag, true without one)."""
    if npz.is_file() and not zipfile.is_zipfile(npz):  # np.load would take it for a pickle
        raise RunError(f"{npz}: corrupt array file (not a zip archive)")
    try:
        with np.load(npz, allow_pickle=False) as data:
            return bool(data["complete"]) if "complete" in data.files else True
    except Exception as exc:
        raise RunError(f"{npz}: corrupt array file ({type(exc).__name__}: {exc})") from None


def _phases_of(config) -> dict:
    exp = config.get("experiment", {}) if isinstance(config, dict) else {}
    phases = exp.get("phases", {}) if isinstance(exp, dict) else {}
    return phases if isinstance(phases, dict) else {}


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


def load_run(folder: str | Path) -> Run:
    """Load a run folder: info, config, summary, events and schema; array files lazily."""
    folder = Path(folder)
    if not folder.is_dir():
        raise RunError(f"{folder}: not a folder")
    info = _read_json(folder / RUN_FILE)
    if not isinstance(info, dict) or info.get("status") not in STATUSES:
        raise RunError(f"{folder / RUN_FILE}: corrupt (no valid 'status')")
    config = _read_json(folder / "config.json")
    exp = config.get("experiment", {}) if isinstance(config, dict) else None
    if not isinstance(exp, dict) or not isinstance(exp.get("phases", {}), dict):
        raise RunError(f"{folder / 'config.json'}: corrupt (not a run's config: no mapping "
                       f"{'experiment' if not isinstance(exp, dict) else 'experiment.phases'})")
    summary = _read_json(folder / "summary.json") if (folder / "summary.json").exists() else {}
    files, cut = {}, []
    for npz in sorted(folder.glob("*.npz")):
        if not _check_npz(npz):
            cut.append(npz.stem)
        files[npz.stem] = npz
    events = _read_json(folder / "events.json") if (folder / "events.json").exists() else []
    schema = _read_json(folder / "schema.json") if (folder / "schema.json").exists() else {}
    for name, value, kind in (("summary.json", summary, dict), ("events.json", events, list),
                              ("schema.json", schema, dict)):
        if not isinstance(value, kind):
            raise RunError(f"{folder / name}: corrupt (not a JSON {'object' if kind is dict else 'list'})")
    present = tuple(name for name in RUN_FILES if (folder / name).is_file())
    return Run(path=folder, info=info, config=config, summary=summary, files=files, events=events,
               schema=schema, present=present, cut=tuple(cut))
