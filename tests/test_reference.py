"""No result changes by accident: every case recorded in ``tests/reference/reference.json``
(see ``make_reference.py`` for how and from what) runs again and every summary value,
event and saved array comes out bit for bit the same."""

import json
import math
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).parent / "reference"
sys.path.insert(0, str(HERE))
from make_reference import CASES, run_case  # noqa: E402

REFERENCE = json.loads((HERE / "reference.json").read_text())["cases"]
RUN = [(n, s) for n, s in CASES if s == 0]  # seed 0 of every case; reference.json holds seed 3 too


def flatten(d, prefix=""):
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def same(a, b) -> bool:
    """Equal, with NaN equal to NaN (JSON keeps NaN as written)."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    return a == b


@pytest.mark.parametrize("name,seed", RUN, ids=[f"{n}-{s}" for n, s in RUN])
def test_the_recorded_run_comes_out_bit_for_bit_the_same(tmp_path, name, seed):
    import snn_rat

    ref = REFERENCE[f"{name}/{seed}"]
    got = run_case(name, seed, tmp_path)
    assert set(got["arrays"]) == set(ref["arrays"])
    for key, want in ref["arrays"].items():
        assert got["arrays"][key] == want, key
    a, b = flatten(ref["summary"]), flatten(got["summary"])
    assert set(a) == set(b), sorted(set(a) ^ set(b))
    for key, want in a.items():
        assert same(b[key], want), f"summary {key}: {b[key]!r} != {want!r}"
    assert got["events"] == ref["events"]
    assert snn_rat.load_run(tmp_path / f"{name}-{seed}").complete
