"""No result changes by accident: every case recorded in ``tests/reference/reference.json``
(see ``make_reference.py`` for how and from what) runs again and comes out the same:
every discrete value (spike trains, events, counts, flags, the summary's integers and
strings) exactly on any machine; every float bit for bit on the platform that recorded
the references and within the tolerances of ``reference_compare.py`` on any other."""

import json
import math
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
    from snn_rat.core.machine import same_platform

    return same_platform(platform(), RECORDED["platform"])


@pytest.mark.parametrize("name,seed", RUN, ids=[f"{n}-{s}" for n, s in RUN])
def test_the_recorded_run_comes_out_the_same(tmp_path, name, seed, bitwise):
    import snn_rat

    got = run_case(name, seed, tmp_path)
    ref_arrays = load_arrays(arrays_file(name, seed))
    problems = compare_run(REFERENCE[f"{name}/{seed}"], ref_arrays, got, folder_arrays(tmp_path / f"{name}-{seed}"),
                           bitwise)
    mode = "bit for bit" if bitwise else "within tolerance (recorded on another platform)"
    if problems:
        more = f"\n... and {len(problems) - 12} more" if len(problems) > 12 else ""
        pytest.fail(f"{name} seed {seed} differs from its reference (floats compared {mode}):\n"
                    + "\n".join(problems[:12]) + more, pytrace=False)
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


def _case(spike_t, spike_i, pose_x, weight=0.5, count=3):
    from make_reference import array_digest

    arrays = {"phase_a/spike_t": np.asarray(spike_t, dtype=float), "phase_a/spike_i": np.asarray(spike_i),
              "phase_a/neuron_names": np.array(["vibration", "motion"]),
              "phase_a/tick_t": np.array([0.0, 0.05, 0.1]), "phase_a/tick_pose_x": np.asarray(pose_x, dtype=float)}
    digest = {"arrays": {k: array_digest(a) for k, a in arrays.items()},
              "summary": {"weight_end": weight, "spikes": {"motion": count}}, "events": [{"t": 0.05, "cause": "x"}]}
    return digest, arrays


def test_the_comparison_names_a_moved_spike_and_a_float_out_of_tolerance():
    ref = _case([0.001, 0.002, 0.004], [0, 1, 1], [0.1, 0.2, 0.3])
    assert compare_run(*ref, *ref, bitwise=True) == []
    moved = _case([0.001, 0.003, 0.004], [0, 1, 1], [0.1, 0.2, 0.3])
    (first,) = [p for p in compare_run(*ref, *moved, bitwise=False) if "spikes differ" in p]
    assert "first at spike 1: recorded motion at 0.002 s, now motion at 0.003 s" in first
    extra = _case([0.001, 0.002, 0.004, 0.005], [0, 1, 1, 0], [0.1, 0.2, 0.3])
    assert any("then spike 3 only now: vibration at 0.005 s" in p for p in compare_run(*ref, *extra, bitwise=False))
    wider = (ref[0], dict(ref[1], **{"phase_a/spike_i": ref[1]["phase_a/spike_i"].astype(np.int32)}))
    assert compare_run(*ref, *wider, bitwise=True) == ["phase_a/spike_i: <i4 where <i8 was recorded"]
    # a last-bit difference: refused bit for bit, accepted within the pose tolerance
    ulp = _case([0.001, 0.002, 0.004], [0, 1, 1], [0.1, np.nextafter(0.2, 1.0), 0.3])
    assert any("not bit for bit" in p and "index 1 (t = 0.050 s)" in p for p in compare_run(*ref, *ulp, bitwise=True))
    assert compare_run(*ref, *ulp, bitwise=False) == []
    from reference_compare import float_moves, value_moves

    (key, (largest, rel, n)), = float_moves(ref[1], ulp[1]).items()
    assert key == "phase_a/tick_pose_x" and n == 1 and 0 < largest < 1e-15 and 0 < rel < 1e-15
    assert float_moves(ref[1], ref[1]) == {}
    far = _case([0.001, 0.002, 0.004], [0, 1, 1], [0.1, 0.2 + 1e-6, 0.3])
    assert any("beyond the pose tolerance" in p for p in compare_run(*ref, *far, bitwise=False))
    # the summary: an integer exactly, a float within its tolerance elsewhere
    count = _case([0.001, 0.002, 0.004], [0, 1, 1], [0.1, 0.2, 0.3], count=4)
    assert compare_run(*ref, *count, bitwise=False) == ["summary.spikes.motion: recorded 3, now 4"]
    w = _case([0.001, 0.002, 0.004], [0, 1, 1], [0.1, 0.2, 0.3], weight=0.5 + 1e-15)
    assert compare_run(*ref, *w, bitwise=False) == []
    assert [k for k, _, _ in value_moves(ref[0]["summary"], w[0]["summary"])] == ["weight_end"]
    assert compare_run(*ref, *w, bitwise=True) == [f"summary.weight_end: recorded 0.5, now {0.5 + 1e-15!r}"]
    # infinities: exactly, in the summary and in the arrays (a last bit beside an inf is found where it is)
    inf = _case([0.001, 0.002, 0.004], [0, 1, 1], [0.1, 0.2, 0.3], weight=math.inf)
    neg = _case([0.001, 0.002, 0.004], [0, 1, 1], [0.1, 0.2, 0.3], weight=-math.inf)
    assert compare_run(*inf, *inf, bitwise=False) == []
    assert compare_run(*inf, *neg, bitwise=False) == ["summary.weight_end: recorded inf, now -inf"]
    with_inf = _case([0.001, 0.002, 0.004], [0, 1, 1], [math.inf, 0.2, 0.3])
    moved = _case([0.001, 0.002, 0.004], [0, 1, 1], [math.inf, 0.2, np.nextafter(0.3, 1.0)])
    (msg,) = compare_run(*with_inf, *moved, bitwise=True)
    assert "(1 values; first at index 2 (t = 0.100 s)" in msg
