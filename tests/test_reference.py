"""No result changes by accident: every case recorded in ``tests/reference/reference.json``
(see ``make_reference.py`` for how and from what) runs again and comes out the same:
every discrete value (spike trains, events, counts, flags, the summary's integers and
strings) exactly on any machine; every float bit for bit on the platform that recorded
the references and within the tolerances of ``reference_compare.py`` on any other."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).parent / "reference"
sys.path.insert(0, str(HERE))
from make_reference import CASES, KEEP_ARRAYS, arrays_file, folder_arrays, load_arrays, platform, run_case  # noqa: E402
from reference_compare import compare_run  # noqa: E402

RECORDED = json.loads((HERE / "reference.json").read_text())
REFERENCE = RECORDED["cases"]
RUN = [(n, s) for n, s in CASES if s in KEEP_ARRAYS]  # seed 0 of every case; reference.json holds seed 3 too


@pytest.fixture(scope="module")
def bitwise() -> bool:
    """Floats bit for bit only where the references were recorded (same fingerprint)."""
    return platform() == RECORDED["platform"]


@pytest.mark.parametrize("name,seed", RUN, ids=[f"{n}-{s}" for n, s in RUN])
def test_the_recorded_run_comes_out_the_same(tmp_path, name, seed, bitwise):
    import snn_rat

    got = run_case(name, seed, tmp_path)
    ref_arrays = load_arrays(arrays_file(name, seed))
    problems = compare_run(REFERENCE[f"{name}/{seed}"], ref_arrays, got, folder_arrays(tmp_path / f"{name}-{seed}"),
                           bitwise)
    mode = "bit for bit" if bitwise else "within tolerance (recorded on another platform)"
    assert not problems, f"{name} seed {seed}, floats compared {mode}:\n" + "\n".join(problems[:12])
    assert snn_rat.load_run(tmp_path / f"{name}-{seed}").complete


def test_every_recorded_array_is_kept_and_matches_its_digest():
    """The arrays kept beside reference.json are the ones its digests describe."""
    from make_reference import array_digest

    for name, seed in CASES:
        if seed not in KEEP_ARRAYS:
            assert not arrays_file(name, seed).exists(), (name, seed)
            continue
        case = REFERENCE[f"{name}/{seed}"]
        kept = load_arrays(arrays_file(name, seed))
        assert set(kept) == set(case["arrays"]), (name, seed)
        for key, a in kept.items():
            assert array_digest(np.asarray(a)) == case["arrays"][key], (name, seed, key)
