"""Digests of every value a run saves, for the experiments whose results must not change
by accident.

``python tests/reference/make_reference.py OUT.json [COMMIT]`` runs each case below through
the public API (``snn_rat.run_experiment``, the same call on every version of the package)
and writes, per case, the summary and events with the wall-clock fields left out and, for
every array of every ``.npz`` file, its dtype, shape and SHA-256.
``tests/test_reference.py`` runs the same cases on the current code and compares.

History of ``reference.json``: first made from 2886f07, against which the layered redesign
was shown to change no result.  Re-made when the spatial code changed on purpose (the
landmark-corrected pose and single-field place cells: grid and place spikes, counts and
rates changed; every event, trajectory, weight and the vibration, colour and motion spikes
stayed bit for bit the same, checked when re-made).  Re-made when the rate code began to
aim each threshold crossing half a step after the period (every spike train of a driven
neuron, and so the behaviour, changed) and a phase's record began to keep the IMU samples
of the step after its last tick.  Re-made when the summary gained the spatial-memory
measures (place avoidances, scored_from_s, time to the first red-zone entry, weights_end):
every array, event and earlier summary value stayed bit for bit the same, checked when
re-made; only keys were added.  Re-made when a phase's end weights became the weights
after its last tick (what the next phase is handed) instead of the last tick's record,
one tick earlier: ``weight_end`` and ``plastic_weights_end`` of associative_learning and
quantisation seed 3, which fire the motion neuron in training's last tick, changed
(0.8564 -> 0.8694); nothing else did.
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

# the closed-loop cases keep no raw sensors (record_sensors): the reference pins what the
# loop computes, which recording the raw readings leaves as it is
NO_RAW = ["record_sensors=false"]
SHORT = {
    "associative_learning": ["phases.training.duration_s=60", "phases.test.duration_s=30",
                             "phases.control.duration_s=30"] + NO_RAW,
    "vibration_avoidance": ["phases.avoidance.duration_s=60"] + NO_RAW,
    "quantisation": ["phases.training.duration_s=60"]
    + [f"phases.{p}.duration_s=30" for p in ("test_float", "test_8bit", "test_6bit", "test_4bit", "control")]
    + NO_RAW,
    "grid_cell_fields": ["walk.duration_s=120"],
}
SEEDS = (0, 3)
# the world demo ran through the command line (`snn-rat world --out DIR --seed N`) at 2886f07
CASES = [(name, seed) for name in (*SHORT, "world_demo") for seed in SEEDS]
# measured on the wall clock, so never the same twice
WALL_CLOCK = ("real_time_factor", "wall_s")


def strip_wall_clock(obj):
    if isinstance(obj, dict):
        return {k: strip_wall_clock(v) for k, v in obj.items() if k not in WALL_CLOCK}
    if isinstance(obj, list):
        return [strip_wall_clock(v) for v in obj]
    return obj


def array_digest(a: np.ndarray) -> dict:
    a = np.ascontiguousarray(a)
    return {"dtype": a.dtype.str, "shape": list(a.shape), "sha256": hashlib.sha256(a.tobytes()).hexdigest()}


def digest_folder(folder: Path) -> dict:
    """Digests of a run folder as saved: summary, events, every array (wall-clock ones out)."""
    folder = Path(folder)
    summary = json.loads((folder / "summary.json").read_text())
    events_path = folder / "events.json"
    events = json.loads(events_path.read_text()) if events_path.exists() else []
    arrays = {}
    for npz in sorted(folder.glob("*.npz")):
        with np.load(npz, allow_pickle=False) as data:
            for key in sorted(data.files):
                if key.startswith("timing_") or key in WALL_CLOCK:
                    continue
                arrays[f"{npz.stem}/{key}"] = array_digest(data[key])
    return {"summary": strip_wall_clock(summary), "events": events, "arrays": arrays}


def run_case(name: str, seed: int, root: Path) -> dict:
    out = Path(root) / f"{name}-{seed}"
    if name == "world_demo":
        from snn_rat.cli import main

        assert main(["world", "--out", str(out), "--seed", str(seed)]) == 0
    else:
        import snn_rat

        snn_rat.run_experiment(name, out=out, seed=seed, overrides=SHORT[name], figures=False)
    return digest_folder(out)


def main(path: str, commit: str = "working tree") -> None:
    result = {"made_from": commit, "cases": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for name, seed in CASES:
            result["cases"][f"{name}/{seed}"] = run_case(name, seed, Path(tmp))
            print(f"{name} seed {seed}: done", flush=True)
    Path(path).write_text(json.dumps(result, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    main(*sys.argv[1:3])
