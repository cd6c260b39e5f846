"""What the run exporters (NWB, MCAP, the viewer) share: checks of the input run and the
output file, atomic writes through a path, and the run laid on one time base.

One time base: the phases of a run are laid one after another
(:meth:`snn_rat.results.store.Run.phase_offsets`), so ``t = 0`` is the start of the first
phase and every timestamp is in seconds of robot (simulated) time, never the wall clock.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import tempfile
from pathlib import Path

import numpy as np

from ..results.store import Run, RunError, file_mode


class ExportError(ValueError):
    """Bad input to an exporter: a run it cannot export or an output it must not replace."""


def check_output(path: str | Path, force: bool) -> Path:
    """The output path; an existing file is refused unless ``force``."""
    path = Path(path)
    if path.exists() and not force:
        raise ExportError(f"{path} exists; use --force to replace it")
    if path.is_dir():
        raise ExportError(f"{path} is a folder, not a file")
    return path


def require_phases(run: Run) -> list[str]:
    """The run's closed-loop phases, each with ticks; a run without raises naming its folder."""
    phases = [p for p in run.phases if len(run.phase(p).t) > 0]
    if not phases:
        raise ExportError(f"{run.path}: no closed-loop phase with recorded ticks (phase_<name>.npz); "
                          "nothing to export")
    for p in phases:
        view = run.phase(p)
        for key in ("tick_t", "tick_x", "tick_y", "spike_i", "spike_t", "neuron_names"):
            if key not in view:
                raise RunError(f"{view.path}: no array {key!r}; not a closed-loop phase file")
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
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}")
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, file_mode())
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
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
