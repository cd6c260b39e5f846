"""The recorded results of the experiments whose results must not change by accident.

``python tests/reference/make_reference.py [OUT.json] [COMMIT]`` runs each case below
through the public API (``snn_rat.run_experiment``, the same call on every version of the
package) and writes ``reference.json`` (default: beside this file) with, per case, the
summary and events with the wall-clock fields left out and, for every array of every
``.npz`` file, its dtype, shape and SHA-256; the arrays of seed 0 (the seed the test
runs) go, compressed, to ``arrays/<case>-0.npz`` beside it (about 6 MB in all), and the platform they were computed on
(:func:`platform`: CPU, numpy and its SIMD dispatch, BLAS and its core type, Brian2's
build flags) to the file's ``platform``.  ``python tests/reference/make_reference.py
--platform`` prints how this machine differs from the recorded one.
``tests/test_reference.py`` runs the same cases on the current code and compares them
(:mod:`reference_compare`): discrete values exactly everywhere, floats bit for bit on the
recording platform and within stated tolerances elsewhere.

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
(0.8564 -> 0.8694); nothing else did.  Re-made with the arrays and the platform when the
small products of the loop stopped going through BLAS (:mod:`snn_rat.core.linalg`); what
moved is listed in that commit's message.  Re-made when every angle wrap became the one
exact wrap to ``(-pi, pi]`` of :mod:`snn_rat.core.angles`: the pose estimate's arrays (by at
most 7.1e-15), the heading and position error measures of the summaries (at most 3e-13
deg) and 16 bins of the grid-field walk map (1.8e-15) moved; every spike, count, rate,
event and discrete value stayed the same.
Extended when every closed-loop phase's summary gained its cost report
(``phases.<name>.cost``, :mod:`snn_rat.analysis.cost`): the new key of each phase of the
associative_learning, vibration_avoidance and quantisation cases was added to the recorded
summaries and nothing else was rewritten; a fresh run of those six cases gave every array
digest, event and earlier summary value as recorded (one float of quantisation seed 3
differs in its last bits, as this platform's floats may).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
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
# the seeds whose arrays are kept (the test runs seed 0); the others keep their digests
KEEP_ARRAYS = (0,)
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
    arrays = {key: array_digest(a) for key, a in folder_arrays(folder).items()}
    return {"summary": strip_wall_clock(summary), "events": events, "arrays": arrays}


def run_case(name: str, seed: int, root: Path, overrides=None, experiment=None) -> dict:
    """Run case ``name`` into ``root/<name>-<seed>`` and return its digests: the bundled
    experiment ``name`` (or the file ``experiment``) with ``overrides`` (by default the
    case's :data:`SHORT` ones); the world demo through the command line, as it has always run."""
    out = Path(root) / f"{name}-{seed}"
    if name == "world_demo":
        from snn_rat.cli import main

        assert main(["world", "--out", str(out), "--seed", str(seed)]) == 0
    else:
        import snn_rat

        snn_rat.run_experiment(experiment or name, out=out, seed=seed, figures=False,
                               overrides=SHORT[name] if overrides is None else list(overrides))
    return digest_folder(out)


def dump_case(name: str, seed: int, root: Path, overrides=None, experiment=None, with_platform: bool = False) -> None:
    """:func:`run_case`, keeping in ``root`` its digests (``digest.json``, with this
    process's :func:`platform` if asked) and its arrays (``arrays.npz``)."""
    root = Path(root)
    digest = run_case(name, seed, root, overrides, experiment)
    save_arrays(root / "arrays.npz", folder_arrays(root / f"{name}-{seed}"))
    if with_platform:
        digest["platform"] = platform()
    (root / "digest.json").write_text(json.dumps(digest))


def run_case_elsewhere(name: str, seed: int, root: Path, *, overrides=None, experiment=None,
                       with_platform: bool = False, env: dict | None = None, cwd=None) -> tuple[dict, dict]:
    """:func:`dump_case` in a fresh interpreter (environment ``env``, working directory
    ``cwd``: another numpy dispatch, a ``brian_preferences`` file, another checkout on
    ``PYTHONPATH``), then ``(digests, arrays)`` read back."""
    import subprocess

    args = json.dumps([name, seed, str(root), overrides, None if experiment is None else str(experiment),
                       with_platform])
    code = (f"import json, sys; sys.path.insert(0, {str(HERE)!r}); from make_reference import dump_case; "
            "dump_case(*json.loads(sys.argv[1]))")
    subprocess.run([sys.executable, "-c", code, args], env=env, cwd=cwd, check=True, stdout=subprocess.DEVNULL)
    return json.loads((Path(root) / "digest.json").read_text()), load_arrays(Path(root) / "arrays.npz")



def platform() -> dict:
    """The platform a float result depends on (:func:`snn_rat.core.machine.fingerprint`),
    with Brian2's build (version and compile flags) and the versions of the packages
    whose compiled code computes the world and the camera."""
    import cv2
    import pybullet
    import scipy.linalg  # noqa: F401  (loads scipy's BLAS, so that the fingerprint lists it)

    from snn_rat.backends.brian2 import build_fingerprint
    from snn_rat.core.machine import fingerprint

    out = fingerprint()
    out["brian2_build"] = build_fingerprint()
    out["packages"] = {"pybullet": getattr(pybullet, "__version__", None) or _dist_version("pybullet"),
                       "opencv": cv2.__version__, "scipy": _dist_version("scipy")}
    return out


def _dist_version(name: str):
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(name)
    except PackageNotFoundError:
        return None


def folder_arrays(folder: Path) -> dict[str, np.ndarray]:
    """Every array of a run folder's ``.npz`` files as ``{"<file>/<key>": array}``, the
    wall-clock ones left out (the keys of :func:`digest_folder`)."""
    out = {}
    for npz in sorted(Path(folder).glob("*.npz")):
        with np.load(npz, allow_pickle=False) as data:
            for key in sorted(data.files):
                if key.startswith("timing_") or key in WALL_CLOCK:
                    continue
                out[f"{npz.stem}/{key}"] = data[key]
    return out


def arrays_file(name: str, seed: int, root: Path = HERE) -> Path:
    return Path(root) / "arrays" / f"{name}-{seed}.npz"


def save_arrays(path: Path, arrays: dict[str, np.ndarray]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    # "/" is kept in the member names; np.load gives the same keys back
    np.savez_compressed(path, **arrays)


def load_arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="make_reference.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("out", nargs="?", default=str(HERE / "reference.json"))
    ap.add_argument("commit", nargs="?", default="working tree")
    ap.add_argument("--platform", action="store_true",
                    help="print how this machine's platform differs from the recorded one")
    args = ap.parse_args(argv)
    out = Path(args.out)
    if args.platform:
        from snn_rat.core.machine import differences, same_platform

        here = platform()
        recorded = json.loads(out.read_text()).get("platform", {}) if out.exists() else {}
        diff = differences(recorded, here)
        verdict = ("recorded on this platform: floats are compared bit for bit" if same_platform(recorded, here)
                   else "recorded on another platform: floats are compared within tolerance")
        print(f"{out}: {verdict}" + ("; differences:\n  " + "\n  ".join(diff) if diff else ""))
        return 0
    result = {"made_from": args.commit, "platform": platform(), "cases": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for name, seed in CASES:
            result["cases"][f"{name}/{seed}"] = run_case(name, seed, Path(tmp))
            if seed in KEEP_ARRAYS:
                save_arrays(arrays_file(name, seed, out.parent), folder_arrays(Path(tmp) / f"{name}-{seed}"))
            print(f"{name} seed {seed}: done", flush=True)
    out.write_text(json.dumps(result, indent=1, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
