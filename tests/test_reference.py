"""The redesign changed no result: every case recorded at 2886f07 (tests/reference/) runs
again and every summary value, event and saved array comes out bit for bit the same.

Deliberate changes, each checked here rather than skipped:

- the plastic weight trace ``tick_weight`` is now ``tick_plastic_weights``, one column per
  plastic synapse; its one column must equal the old trace bit for bit;
- the last row of ``tick_counts`` (the spikes of the last control period) was never
  filled and stayed zero; it now holds those spikes.  With it zeroed the array must equal
  the old one bit for bit, and the row must equal the spikes of that period;
- the wall-clock arrays (``wall_s``, ``timing_*``) moved to ``timing.json``;
- new arrays (``plastic_labels``, ``colors``, ``tick_plastic_weights``) and new summary
  keys (``plastic_weights_end`` per phase, and the zone / colour highlights of every
  phase without plasticity, not only of ``test`` and ``control``) are listed in ADDED;
  nothing else may appear.
"""

import json
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).parent / "reference"
sys.path.insert(0, str(HERE))
from make_reference import CASES, array_digest, run_case  # noqa: E402

REFERENCE = json.loads((HERE / "reference.json").read_text())["cases"]
RENAMED = {"tick_weight": ("tick_plastic_weights", 0)}   # old 1-D array -> (new array, column)
ADDED_ARRAYS = re.compile(r"phase_\w+/(plastic_labels|colors|tick_plastic_weights)$")
ADDED_SUMMARY = re.compile(r"^(phases\.\w+\.plastic_weights_end"
                           r"|\w+_(red_zone_entries|closest_to_red_wall_m|color_avoidances))$")


def flatten(d, prefix=""):
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v and not key.endswith("plastic_weights_end"):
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


@pytest.mark.parametrize("name,seed", CASES, ids=[f"{n}-{s}" for n, s in CASES])
def test_redesign_reproduces_the_recorded_run_bit_for_bit(tmp_path, name, seed):
    import snn_rat

    ref = REFERENCE[f"{name}/{seed}"]
    got = run_case(name, seed, tmp_path)
    out = tmp_path / f"{name}-{seed}"
    for key, want in ref["arrays"].items():
        stem, _, array = key.partition("/")
        if array in RENAMED:
            new, col = RENAMED[array]
            with np.load(out / f"{stem}.npz") as data:
                assert array_digest(data[new][:, col]) == want, key
        elif array == "tick_counts":
            with np.load(out / f"{stem}.npz") as data:
                counts, t, i, t_s = data["tick_counts"], data["tick_t"], data["spike_i"], data["spike_t"]
            old = counts.copy()
            old[-1] = 0
            assert array_digest(old) == want, key
            period = t[1] - t[0]
            last = np.bincount(i[t_s >= t[-1] - 1e-9], minlength=counts.shape[1])
            assert np.array_equal(counts[-1], last) and t_s.max() < t[-1] + period, key
        else:
            assert got["arrays"].get(key) == want, key
    extra = set(got["arrays"]) - set(ref["arrays"])
    assert all(ADDED_ARRAYS.match(k) for k in extra), sorted(k for k in extra if not ADDED_ARRAYS.match(k))
    a, b = flatten(ref["summary"]), flatten(got["summary"])
    for key, want in a.items():
        assert key in b, f"summary lost {key}"
        assert same(b[key], want), f"summary {key}: {b[key]!r} != {want!r}"
    added = set(b) - set(a)
    assert all(ADDED_SUMMARY.match(k) for k in added), sorted(k for k in added if not ADDED_SUMMARY.match(k))
    assert got["events"] == ref["events"]
    assert snn_rat.load_run(out).complete
