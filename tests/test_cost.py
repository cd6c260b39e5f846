"""The cost report's metrics on a four-neuron circuit whose every count is worked out by
hand below, the chip table's widths against the backends', and the command on a saved
run made by hand."""

import dataclasses
import json

import numpy as np
import pytest

from snn_rat.analysis import chips, cost
from snn_rat.model.circuit import CircuitSpec, NeuronSpec, OjaSpec, SynapseSpec

# a_0, a_1: the input population a; b_0: population b; c: population c.
# Layers: a_to_b (1 x 2, both nonzero), b_to_c (1 x 1), a_to_c (1 x 2: a_0 plastic, a_1
# zero): 5 entries, 1 zero.
SPEC = CircuitSpec(
    name="tiny", dt_s=0.001,
    neurons=(NeuronSpec("a_0"), NeuronSpec("a_1"), NeuronSpec("b_0"), NeuronSpec("c")),
    synapses=(SynapseSpec("a_0", "b_0", 0.5), SynapseSpec("a_1", "b_0", 0.3), SynapseSpec("b_0", "c", 1.0),
              SynapseSpec("a_0", "c", 0.2)),
    plastic=(OjaSpec("a_0", "c"),))
# 10 steps of 1 ms.  a_0 spikes in steps 0 and 3; a_1 in step 1 (twice: one activation);
# b_0 in step 2; c in step 4.
SPIKE_I = np.array([0, 1, 1, 2, 0, 3])
SPIKE_T = np.array([0.0, 0.0010, 0.0015, 0.002, 0.003, 0.004])
DURATION = 0.010


def test_layers_are_the_population_pairs_and_the_plastic_synapse():
    ls = {lay.name: lay for lay in cost.layers(SPEC)}
    assert sorted(ls) == ["a_to_b", "a_to_c", "b_to_c"]
    np.testing.assert_array_equal(ls["a_to_b"].weights, [[0.5, 0.3]])
    np.testing.assert_array_equal(ls["a_to_c"].weights, [[0.2, 0.0]])
    assert ls["a_to_c"].plastic == ((0, 0, 0),)
    assert cost.lif_neurons(SPEC) == [2, 3]


def test_plastic_synapses_of_one_pair_share_its_layer():
    spec = dataclasses.replace(SPEC, synapses=SPEC.synapses + (SynapseSpec("a_1", "c", 0.1),),
                               plastic=(OjaSpec("a_0", "c"), OjaSpec("a_1", "c")))
    ls = {lay.name: lay for lay in cost.layers(spec)}
    assert sorted(ls) == ["a_to_b", "a_to_c", "b_to_c"]
    np.testing.assert_array_equal(ls["a_to_c"].weights, [[0.2, 0.1]])
    assert ls["a_to_c"].plastic == ((0, 0, 0), (0, 1, 1))
    assert cost.connection_sparsity(list(ls.values())) == 0.0


def test_connection_sparsity_is_zeros_over_entries():
    assert cost.connection_sparsity(cost.layers(SPEC)) == pytest.approx(1 / 5)
    assert cost.connection_sparsity(cost.layers(SPEC, [0.5, 0.0, 1.0, 0.0])) == pytest.approx(3 / 5)


def test_synaptic_operations_count_fan_out_per_spike():
    ls = cost.layers(SPEC)
    idx, steps = cost.spike_steps(SPIKE_I, SPIKE_T, 0.001, 10)
    ops = cost.synaptic_operations(ls, idx, steps, 10, 0.001)
    # dense: 10 steps x 5 entries; effective: a_0 2 x (b, c) + a_1 1 x (b) + b_0 1 x (c) = 6
    assert ops == {"dense": 50, "effective_acs": 6, "effective_macs": 0}
    # the plastic weight is 0 from the tick at 2 ms: a_0's spike in step 3 reaches b only
    ops = cost.synaptic_operations(ls, idx, steps, 10, 0.001, tick_t=[0.0, 0.002], plastic_w=[[0.2], [0.0]])
    assert ops["effective_acs"] == 5


def test_activation_sparsity_and_population_spikes():
    idx, steps = cost.spike_steps(SPIKE_I, SPIKE_T, 0.001, 10)
    assert len(idx) == 5  # a_1's two spikes in one step are one activation
    late, _ = cost.spike_steps(np.append(SPIKE_I, 2), np.append(SPIKE_T, 0.010), 0.001, 10)
    assert len(late) == 5  # step 10 is after the phase's 10 steps
    assert cost.activation_sparsity([2, 3], idx, 10) == pytest.approx(1 - 2 / 20)
    assert cost.activation_sparsity([0, 1, 2, 3], idx, 10) == pytest.approx(1 - 5 / 40)
    assert cost.population_spikes(SPEC, idx) == {"a": 3, "b": 1, "c": 1}


@pytest.mark.parametrize("backend, total", [
    ("brian2", 5 * 8 + 2 * 7 * 8 + 7 * 8),                                  # 208
    ("fixed_point", (5 * 4 + 2 * (24 + 24 + 12) + (7 + 7 + 12 + 12 + 8 + 8)) / 8),  # 24.25
    ("loihi2", (5 * 8 + 2 * (24 + 24 + 17 + 12 + 12 + 16) + 2 * 7) / 8),     # 33
])
def test_footprint_in_each_format(backend, total):
    fp = cost.footprint(SPEC, cost.layers(SPEC), backend)
    assert fp["total"] == pytest.approx(total)
    assert fp["weights"] + fp["neurons"] + fp["plastic"] == pytest.approx(fp["total"])


def test_footprint_follows_the_fixed_point_table():
    fp = cost.footprint(SPEC, cost.layers(SPEC), "fixed_point", {"weight_bits": 8})
    assert fp["weights"] == pytest.approx(5 * 8 / 8)


def test_phase_cost_rates_and_energy():
    c = cost.phase_cost(SPEC, None, SPIKE_I, SPIKE_T, DURATION)
    assert c["steps"] == 10
    assert c["dense_per_s"] == pytest.approx(50 / DURATION)
    assert c["effective_acs_per_s"] == pytest.approx(6 / DURATION)
    assert c["rate_hz"]["a"] == pytest.approx(3 / (2 * DURATION))
    assert c["energy"]["loihi"]["synaptic_W"] == pytest.approx(600 * 23.6e-12)
    assert c["energy"]["truenorth"]["synaptic_W"] == pytest.approx(600 * 26e-12)
    assert c["energy"]["loihi"]["neuron_W"] is None  # no checked figure: left out, not guessed
    with pytest.raises(cost.CostError, match="no duration"):
        cost.phase_cost(SPEC, None, SPIKE_I, SPIKE_T, 0.0)


def test_chip_widths_are_the_backends():
    from snn_rat.backends.fixed_point import FixedPointFormat
    from snn_rat.backends.loihi2 import mapping

    for key, value in chips.FIXED_POINT_DEFAULTS.items():
        assert getattr(FixedPointFormat(), key) == value
    assert chips.LOIHI2_WIDTHS == {"weight": mapping.WEIGHT_BITS, "u": mapping.UV_BITS, "v": mapping.UV_BITS,
                                   "vth": mapping.VTH_BITS, "du": mapping.DECAY_SHIFT, "dv": mapping.DECAY_SHIFT,
                                   "bias": mapping.BIAS_MANT_BITS + mapping.BIAS_EXP_MAX.bit_length(),
                                   "trace": mapping.TRACE_BITS}


def _run(folder, phases=("training",)):
    folder.mkdir()
    config = {"experiment": {"phases": {p: {} for p in phases}, "circuit_backend": "brian2",
                             "fixed_point": {"weight_bits": 4}},
              "circuit": json.loads(json.dumps(dataclasses.asdict(SPEC)))}
    (folder / "config.json").write_text(json.dumps(config))
    np.savez(folder / "phase_training.npz", spike_i=SPIKE_I, spike_t=SPIKE_T, tick_t=np.array([0.0, 0.005]),
             tick_plastic_weights=np.array([[0.2], [0.2]]))
    return folder


def test_run_cost_and_the_command(tmp_path, capsys):
    run = _run(tmp_path / "run")
    c = cost.run_cost(run)["phases"]["training"]
    assert c["synops"]["effective_acs"] == 6 and c["duration_s"] == pytest.approx(DURATION)
    assert cost.run_cost(run, "fixed_point")["phases"]["training"]["footprint_bytes"]["total"] == pytest.approx(24.25)
    out = tmp_path / "cost.md"
    assert cost.main([str(run), "--out", str(out)]) == 0
    text = out.read_text()
    assert text.splitlines()[0] == "# Cost of `tiny` per phase"
    assert "Made by `python -m snn_rat.analysis.cost" in text and "| training | 0.01 | 208 |" in text
    assert cost.main([str(run), "--out", str(out)]) == 2  # exists, no --force
    assert cost.main([str(run), "--out", str(out), "--force"]) == 0


def test_bad_run_folders_name_the_file(tmp_path):
    with pytest.raises(cost.CostError, match="config.json: missing"):
        cost.run_cost(tmp_path)
    run = _run(tmp_path / "run", phases=("training", "test"))
    with pytest.raises(cost.CostError, match=r"phase_test.npz: missing"):
        cost.run_cost(run)
    with pytest.raises(cost.CostError, match="has no phase 'nope'"):
        cost.run_cost(run, phases=["nope"])
    (run / "config.json").write_text(json.dumps({"experiment": {}}))
    with pytest.raises(cost.CostError, match="no 'experiment.phases'"):
        cost.run_cost(run)


def test_the_associative_circuit_counted_by_hand():
    from snn_rat.model.circuit import load_circuit

    spec = load_circuit("associative")
    # grid_to_place 3 x 10 with 9 synapses (grid_0 projects nowhere), vibration_to_motion
    # and color_to_motion 1 x 1 each: 32 entries, 21 zeros; place (3) and motion (1) are
    # the spiking layers
    ls = cost.layers(spec)
    assert sum(lay.weights.size for lay in ls) == 32
    assert cost.connection_sparsity(ls) == pytest.approx(21 / 32)
    names = spec.names
    # one spike each of grid_0 (fan-out 0), grid_5, vibration, color, place_1 and motion
    fired = [names.index(n) for n in ("grid_0", "grid_5", "vibration", "color", "place_1", "motion")]
    c = cost.phase_cost(spec, None, fired, [0.0, 0.001, 0.002, 0.003, 0.004, 0.005], 1.0, "loihi2")
    assert c["synops"] == {"dense": 32 * 1000, "effective_acs": 3, "effective_macs": 0}
    assert c["activation_sparsity"] == pytest.approx(1 - 2 / (4 * 1000))
    assert c["spikes"] == {"grid": 2, "place": 1, "vibration": 1, "color": 1, "motion": 1}
    # loihi2: 32 8-bit weights, 4 LIF neurons of 105 bits, 1 plastic synapse of two 7-bit traces
    assert c["footprint_bytes"]["total"] == pytest.approx((32 * 8 + 4 * 105 + 14) / 8)


def test_a_short_closed_loop_phase_counted_by_hand_and_its_summary(export_run):
    """On the saved phases of a short default run (24 s of training with two bumps, 4 s of
    test and control): synaptic events = the sum over every spike of its neuron's fan-out
    (the synapses in the circuit file that leave it), counted here from the spike list and
    the synapse list alone; activation sparsity and dense SynOps from the step count; and
    ``summary.json``'s ``phases.<name>.cost`` is what the cost command reads back."""
    run = export_run
    spec = cost.build(CircuitSpec, json.loads((run.path / "config.json").read_text())["circuit"], "config.json",
                      "circuit")
    fan_out = {n: sum(1 for s in spec.synapses if s.pre == n and s.weight != 0) for n in spec.names}
    lif = {n.name for n in spec.neurons if n.group in ("place", "motion")}
    from_file = cost.run_cost(run.path)["phases"]
    total = 0
    for ph in ("training", "test", "control"):
        p = run.phase(ph)
        names = [str(n) for n in p["neuron_names"]]
        spikes = [names[i] for i in np.asarray(p["spike_i"])]
        plastic_w = np.asarray(p.stream("plastic_weights"))
        assert np.all(plastic_w > 0)                 # no plastic weight at 0: every spike of color counts
        steps = int(round((float(p.t[-1]) + float(p.t[1] - p.t[0])) / spec.dt_s))
        by_hand = sum(fan_out[n] for n in spikes)
        c = run.summary["phases"][ph]["cost"]
        assert c["synops"]["effective_acs"] == by_hand, ph
        assert c["synops"]["dense"] == steps * 32 and c["synops"]["effective_macs"] == 0
        assert c["activation_sparsity"] == pytest.approx(1 - sum(n in lif for n in spikes) / (4 * steps), abs=0)
        assert c["effective_acs_per_s"] == pytest.approx(by_hand / (steps * spec.dt_s))
        assert c["spikes"]["motion"] == run.summary["phases"][ph]["spikes"]["motion"]
        mine = dict(from_file[ph])
        assert mine.pop("backend") == "brian2"
        assert json.loads(json.dumps(mine)) == c, ph
        total += by_hand
    assert run.summary["phases"]["training"]["spikes"]["vibration"] > 0 and total > 0


def test_acs_over_time_by_presynaptic_population_counted_by_hand():
    from snn_rat.analysis.cost_series import acs_by_population

    # bins of 4 ms over the 10 steps: [0, 4), [4, 8), [8, 10) ms. In the first: a_0's
    # spikes in steps 0 and 3 reach b_0 and c (2 each), a_1's in step 1 reaches b_0 (1),
    # b_0's in step 2 reaches c (1); c projects nowhere and is left out
    start, width, series = acs_by_population(SPEC, None, SPIKE_I, SPIKE_T, DURATION, bin_s=0.004)
    np.testing.assert_allclose(start, [0.0, 0.004, 0.008])
    np.testing.assert_allclose(width, [0.004, 0.004, 0.002])
    assert sorted(series) == ["a", "b"]
    np.testing.assert_allclose(series["a"], [5 / 0.004, 0.0, 0.0])
    np.testing.assert_allclose(series["b"], [1 / 0.004, 0.0, 0.0])
    # the plastic weight at 0 from the tick at 2 ms: a_0's spike in step 3 reaches b_0 only
    _, _, late = acs_by_population(SPEC, None, SPIKE_I, SPIKE_T, DURATION, tick_t=[0.0, 0.002],
                                   plastic_w=[[0.2], [0.0]], bin_s=0.004)
    np.testing.assert_allclose(late["a"], [4 / 0.004, 0.0, 0.0])


def test_cost_png_of_a_short_run_draws_the_summarys_operations_and_energy(export_run, tmp_path, monkeypatch):
    """``python -m snn_rat.plots.cost RUN -o FILE`` writes a PNG; the figure's step lines
    add up, phase by phase, to ``summary.json``'s effective ACs, and its bars are the
    summary's energy per chip and phase (read back from the drawn bars and the axis unit);
    the run's figure set draws it."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import StepPatch

    from snn_rat.plots import closed_loop
    from snn_rat.plots import cost as cost_plot

    run = export_run
    out = tmp_path / "cost.png"
    assert cost_plot.main([str(run.path), "-o", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20_000
    summary = run.summary["phases"]

    fig = cost_plot.plot_cost(run)
    top, bottom = fig.axes[:2]
    assert run.path.name in fig._suptitle.get_text()
    offsets = run.phase_offsets()
    drawn = dict.fromkeys(run.phases, 0.0)
    for patch in top.patches:
        if isinstance(patch, StepPatch):
            values, edges = patch.get_data().values, patch.get_data().edges
            phase = min(offsets, key=lambda p: abs(offsets[p] - edges[0]))
            drawn[phase] += float(np.nansum(values * np.diff(edges)))
    for ph in run.phases:
        assert drawn[ph] == pytest.approx(summary[ph]["cost"]["synops"]["effective_acs"], rel=1e-9), ph
        assert drawn[ph] > 0

    prefix = bottom.get_ylabel().split("(")[1].split("W)")[0]
    factor = {"p": 1e-12, "n": 1e-9, "µ": 1e-6, "m": 1e-3, "": 1.0}[prefix]
    phases = [t.get_text() for t in bottom.get_xticklabels()]
    assert phases == run.phases
    chips = list(summary[phases[0]]["cost"]["energy"])
    for chip in chips:
        bars = [p for p in bottom.patches if p.get_gid() == f"energy:{chip}"]
        assert len(bars) == len(phases), chip
        for ph, bar in zip(phases, bars):
            assert bar.get_height() * factor == pytest.approx(summary[ph]["cost"]["energy"][chip]["total_W"],
                                                              rel=1e-9), (chip, ph)
    plt.close(fig)

    drawn_by_set = []
    monkeypatch.setattr(closed_loop, "save_all", lambda r, figs: drawn_by_set.extend(figs) or [])
    closed_loop.save_loop_figures(run)
    assert "cost" in drawn_by_set
