"""Where the bundled data folders (``circuits/``, ``sim/``, ``experiments/``) live.

In a source checkout (and an editable install) they are the folders at the top of the
repository.  A wheel carries the same folders as ``snn_rat/_data/<folder>``; the build
copies them from the repository, so there is one source of truth.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

from .config import ConfigError

FOLDERS = ("circuits", "sim", "experiments")
_PKG = Path(__file__).resolve().parents[1]  # the snn_rat package folder


def data_dir(folder: str) -> Path:
    """The directory holding the bundled ``folder`` (one of :data:`FOLDERS`)."""
    if folder not in FOLDERS:
        raise ValueError(f"unknown data folder {folder!r}; expected one of {FOLDERS}")
    for candidate in (_PKG / "_data" / folder, _PKG.parent / folder):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(
        f"bundled data folder {folder!r} not found in {_PKG / '_data'} or {_PKG.parent}"
    )


def resolve(name: str | Path, folder: str, suffix: str = ".toml") -> Path:
    """Find a data file given as a path or as a bundled name.

    ``name`` may be an existing path, or a name relative to the bundled ``folder`` with or
    without ``suffix``: ``resolve("open_field", "sim/arenas")`` finds
    ``sim/arenas/open_field.toml``.
    """
    path = Path(name)
    if path.is_file():
        return path
    top, _, sub = folder.partition("/")
    base = data_dir(top) / sub if sub else data_dir(top)
    for candidate in (base / path, base / path.with_suffix(suffix), base / path.name,
                      base / Path(path.name).with_suffix(suffix)):
        if candidate.is_file():
            return candidate
    available = sorted(p.stem for p in base.glob(f"*{suffix}")) if base.is_dir() else []
    raise ConfigError(str(name), "", f"file not found (bundled {folder}: {', '.join(available) or 'none'})")


def load_spec(cls: type, name: str | Path, folder: str, namespace: str, overrides: Iterable[str] = ()):
    """The one loader of the data files: ``(spec, path)`` for the file ``name`` (a path or
    a bundled name in ``folder``, :func:`resolve`), read strictly as TOML, with the
    ``--set NAMESPACE.KEY=VALUE`` overrides of ``namespace`` applied, built into the
    dataclass ``cls`` and validated (:func:`snn_rat.core.config.build`); errors name the
    file and the overrides that were applied."""
    from .config import apply_overrides, build, load_toml

    overrides = tuple(overrides)
    path = resolve(name, folder)
    raw = apply_overrides(load_toml(path), overrides, namespace, str(path))
    used = [o for o in overrides if o.split("=", 1)[0].strip().startswith(namespace + ".")]
    source = f"{path} (with --set {' --set '.join(used)})" if used else str(path)
    return build(cls, raw, source, namespace), path
