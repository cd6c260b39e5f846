"""A saved run read back lazily as a typed result: :func:`load_run` checks the folder and
reads its JSON files at once, :class:`Run` and its :class:`PhaseView` s read each array
file on first access."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from .folder import RUN_FILE, RUN_FILES, STATUSES, RunError, read_json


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


def load_run(folder: str | Path) -> Run:
    """Load a run folder: info, config, summary, events and schema; array files lazily."""
    folder = Path(folder)
    if not folder.is_dir():
        raise RunError(f"{folder}: not a folder")
    info = read_json(folder / RUN_FILE)
    if not isinstance(info, dict) or info.get("status") not in STATUSES:
        raise RunError(f"{folder / RUN_FILE}: corrupt (no valid 'status')")
    config = read_json(folder / "config.json")
    exp = config.get("experiment", {}) if isinstance(config, dict) else None
    if not isinstance(exp, dict) or not isinstance(exp.get("phases", {}), dict):
        raise RunError(f"{folder / 'config.json'}: corrupt (not a run's config: no mapping "
                       f"{'experiment' if not isinstance(exp, dict) else 'experiment.phases'})")
    summary = read_json(folder / "summary.json") if (folder / "summary.json").exists() else {}
    files, cut = {}, []
    for npz in sorted(folder.glob("*.npz")):
        if not _check_npz(npz):
            cut.append(npz.stem)
        files[npz.stem] = npz
    events = read_json(folder / "events.json") if (folder / "events.json").exists() else []
    schema = read_json(folder / "schema.json") if (folder / "schema.json").exists() else {}
    for name, value, kind in (("summary.json", summary, dict), ("events.json", events, list),
                              ("schema.json", schema, dict)):
        if not isinstance(value, kind):
            raise RunError(f"{folder / name}: corrupt (not a JSON {'object' if kind is dict else 'list'})")
    present = tuple(name for name in RUN_FILES if (folder / name).is_file())
    return Run(path=folder, info=info, config=config, summary=summary, files=files, events=events,
               schema=schema, present=present, cut=tuple(cut))
