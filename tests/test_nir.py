"""NIR export: round trip, conventions, learned weights, quantisation."""


import nir
import numpy as np
import pytest

from snn_rat.results import store as record
from snn_rat.export.nir import decode_metadata, read, run_snapshot, to_nir, write
from snn_rat.model.quantize import quantize, quantize_spec_weights
from snn_rat.model.circuit import load_circuit
from snn_rat.cli import main
from snn_rat.experiment import run_experiment

SPEC = load_circuit("associative")


def node_arrays(node):
    return {k: v for k, v in node.to_dict().items() if isinstance(v, np.ndarray)}


@pytest.mark.parametrize("inputs, layout", [("spikes", "single"), ("spikes", "populations"),
                                           ("drives", "populations")])
def test_round_trip_keeps_every_array_and_metadata_entry(tmp_path, inputs, layout):
    g = to_nir(SPEC, inputs=inputs, layout=layout, weight_bits=None)
    path = write(tmp_path / "c.nir", g)
    back = read(path)
    assert set(back.nodes) == set(g.nodes)
    assert sorted(back.edges) == sorted(g.edges)
    for name, node in g.nodes.items():
        assert type(back.nodes[name]) is type(node)
        a, b = node_arrays(node), node_arrays(back.nodes[name])
        assert set(a) == set(b), name
        for k in a:
            assert np.array_equal(a[k], b[k]), (name, k)
    m0, m1 = decode_metadata(g.metadata), decode_metadata(back.metadata)
    assert set(m0) == set(m1)
    for k in m0:
        if isinstance(m0[k], np.ndarray):
            assert np.array_equal(m0[k], np.asarray(m1[k])), k
        else:
            assert m0[k] == m1[k], k


def test_graph_shapes_names_and_conventions():
    g = to_nir(SPEC, layout="populations")
    meta = decode_metadata(g.metadata)
    assert meta["dt_s"] == 0.001 and meta["inputs"] == "spikes"
    assert meta["populations"]["motion"] == ["motion"] and meta["populations"]["grid"][0] == "grid_0"
    assert isinstance(g.nodes["grid"], nir.Input) and isinstance(g.nodes["motion"], nir.LIF)
    assert isinstance(g.nodes["motion_output"], nir.Output)
    assert g.nodes["grid_to_place"].weight.shape == (3, 10)  # (n_out, n_in)
    assert np.allclose(g.nodes["motion"].tau, 0.02) and np.allclose(g.nodes["place"].tau, 0.1)
    # W = jump * tau_post / r
    assert g.nodes["vibration_to_motion"].weight[0, 0] == pytest.approx(1.5 * 0.02)
    assert g.nodes["grid_to_place"].weight[0, 1] == pytest.approx(0.11 * 0.1)  # grid_1 -> place_0
    assert g.nodes["grid_to_place"].weight[0, 0] == 0.0                       # grid_0 !-> place_0
    (oja,) = meta["plasticity"]
    assert oja["pre"] == "color" and oja["post"] == "motion" and oja["node"] == "color_to_motion"
    assert oja["sum_of_products"] == "dw = eta*y0*x1 - eta*y0*y1*w"
    assert oja["tau_pre_s"] == 0.5 and oja["eta"] == pytest.approx(3e-4)

    assert "Loihi2FLearningRule" in oja["lava_loihi2"] and "x1_tau=500" in oja["lava_loihi2"]
    assert meta["refractory_s"]["motion"] == 0.002
    assert "Dirac" in meta["convention"]["spike"]

def test_single_layout_has_one_input_and_one_output_with_the_same_weights():
    g, pops = to_nir(SPEC), to_nir(SPEC, layout="populations")
    kinds = sorted(type(n).__name__ for n in g.nodes.values())
    assert kinds == ["Input", "LIF", "Linear", "Output"]
    assert g.edges[-1] == ("neurons", "neurons_output")     # last: Norse returns the last node it runs
    meta = decode_metadata(g.metadata)
    assert meta["layout"] == "single"
    sensors, neurons = meta["channels"]["sensors"], meta["channels"]["neurons"]
    assert sensors == [f"grid_{i}" for i in range(10)] + ["vibration", "color"]
    assert neurons == ["place_0", "place_1", "place_2", "motion"]
    W = g.nodes["sensors_to_neurons"].weight
    assert W.shape == (4, 12)
    # every entry is the populations layout's, in its place
    assert np.array_equal(W[:3, :10], pops.nodes["grid_to_place"].weight)
    assert W[3, 10] == pops.nodes["vibration_to_motion"].weight[0, 0]
    assert W[3, 11] == pops.nodes["color_to_motion"].weight[0, 0]
    assert np.count_nonzero(W) == np.count_nonzero(pops.nodes["grid_to_place"].weight) + 2
    assert np.allclose(g.nodes["neurons"].tau, [0.1, 0.1, 0.1, 0.02])
    (oja,) = meta["plasticity"]
    assert (oja["node"], oja["row"], oja["col"]) == ("sensors_to_neurons", 3, 11)
    with pytest.raises(ValueError, match="populations"):
        to_nir(SPEC, inputs="drives", layout="single")
    with pytest.raises(ValueError, match="layout"):
        to_nir(SPEC, layout="stacked")


def test_single_layout_loops_synapses_between_neurons_through_three_nodes():
    from snn_rat.core.config import apply_overrides, build, load_toml
    from snn_rat.core.resources import resolve
    from snn_rat.model.circuit import CircuitSpec

    raw = load_toml(resolve("associative", "circuits"))
    raw["synapses"].append({"pre": "place_0", "post": "motion", "weight": 0.4})
    spec = build(CircuitSpec, apply_overrides(raw, [], "", "test"), "test")
    g = to_nir(spec)
    assert ("neurons", "neurons_to_neurons") in g.edges and ("neurons_hop", "neurons") in g.edges
    assert np.array_equal(g.nodes["neurons_hop"].weight, np.eye(4))
    assert g.nodes["neurons_to_neurons"].weight[3, 0] == pytest.approx(0.4 * 0.02)
    assert g.edges[-1] == ("neurons", "neurons_output")


def test_quantisation_uses_few_bits_and_a_shared_exponent():
    w = np.array([0.05, 0.2, 1.5, -0.7])
    for bits in (8, 6, 4):
        q, e = quantize(w, bits)
        m = q / 2.0 ** e
        assert np.allclose(m, np.round(m)) and np.max(np.abs(m)) <= 2 ** (bits - 1) - 1
        assert np.max(np.abs(q - w)) <= 2.0 ** e / 2 + 1e-12
    q8 = quantize_spec_weights(SPEC, np.array([s.weight for s in SPEC.synapses]), 8)
    (k,) = SPEC.plastic_indices()
    assert q8[k] == pytest.approx(0.05, rel=0.01)  # its own group: a small weight survives
    g = to_nir(SPEC, weight_bits=4)
    assert decode_metadata(g.metadata)["weight_bits"] == 4
    with pytest.raises(ValueError):
        quantize(w, 1)


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "trained"
    return run_experiment("associative_learning", out=out, seed=3, figures=False,
                          overrides=("phases.training.duration_s=30", "phases.test.duration_s=5",
                                     "phases.control.duration_s=5"))


def test_export_from_a_trained_run_carries_the_learned_weight(trained_run, tmp_path):
    spec, w, source = run_snapshot(trained_run, "end")
    learned = trained_run.summary["phases"]["training"]["plastic_weights_end"]["color->motion"]  # after the last tick
    (k,) = spec.plastic_indices()
    w0 = spec.initial_weights()[k]
    assert learned > w0 + 0.05 and w[k] == learned
    out = tmp_path / "trained.nir"
    assert main(["export", "nir", "--run", str(trained_run.path), "-o", str(out)]) == 0
    g = read(out)
    tau = float(g.nodes["neurons"].tau[3])
    assert g.nodes["sensors_to_neurons"].weight[3, 11] == pytest.approx(learned * tau)
    assert decode_metadata(g.metadata)["source"]["at"] == "end"
    start = tmp_path / "start.nir"
    assert main(["export", "nir", "--run", str(trained_run.path), "--at", "start", "--layout", "populations",
                 "-o", str(start)]) == 0
    assert read(start).nodes["color_to_motion"].weight[0, 0] == pytest.approx(w0 * tau)
    # a time inside training gives the weight of that moment
    spec, w_mid, _ = run_snapshot(trained_run, "1.0")
    assert w_mid[k] == pytest.approx(w0)


def test_a_circuit_with_two_plastic_synapses_exports_a_rule_for_each():
    spec = load_circuit("two_colours")
    g = to_nir(spec, layout="populations")
    meta = decode_metadata(g.metadata)
    assert [r["node"] for r in meta["plasticity"]] == ["color_red_to_motion", "color_blue_to_motion"]
    for r in meta["plasticity"]:
        assert isinstance(g.nodes[r["node"]], nir.Linear)
    assert isinstance(g.nodes["color"], nir.Input) and list(g.nodes["color"].input_type.values())[0].tolist() == [2]


def test_export_refuses_to_overwrite_and_rejects_bad_times(trained_run, tmp_path, capsys):
    out = tmp_path / "x.nir"
    out.write_bytes(b"keep me")
    assert main(["export", "nir", "-o", str(out)]) == 2
    assert out.read_bytes() == b"keep me"
    assert main(["export", "nir", "--run", str(trained_run.path), "--at", "9999", "-o",
                 str(tmp_path / "y.nir")]) == 2
    assert "outside the run" in capsys.readouterr().err
    assert not (tmp_path / "y.nir").exists()
    assert record.load_run(trained_run.path).complete
