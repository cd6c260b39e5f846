"""The circuit figure is drawn from the circuit file: every neuron and every synapse."""

import pytest

from snn_rat.core.resources import data_dir
from snn_rat.interface.bindings import load_bindings
from snn_rat.model.circuit import load_circuit
from snn_rat.plots.circuit import draw_circuit, layout, main

PAIRS = [("associative", "associative"), ("associative_turns", "associative_turns"),
         ("spatial_memory", "spatial_memory"), ("spatial_turns", "spatial_turns"), ("two_colours", "two_colours"),
         ("conditioning", "conditioning"), ("conditioning_error", "conditioning")]


@pytest.mark.parametrize("circuit,bindings", PAIRS)
def test_every_neuron_and_synapse_is_drawn_with_the_motor_neurons_last(circuit, bindings):
    spec, b = load_circuit(circuit), load_bindings(bindings)
    lay = layout(spec, b)
    assert set(lay.position) == set(spec.names)
    assert len(set(lay.position.values())) == len(spec.names)          # no two neurons on one spot
    last = max(x for x, _ in lay.position.values())
    assert {n for n, (x, _) in lay.position.items() if x == last} >= set(b.outputs)
    for s in spec.synapses:                                              # feed-forward: left to right
        assert lay.position[s.pre][0] < lay.position[s.post][0], (s.pre, s.post)
    assert set(lay.sensor) == set(b.inputs) and set(lay.actuator) == set(b.outputs)
    fig = draw_circuit(spec, b)
    ax = fig.axes[0]
    teachers = {(p.teacher, p.post) for p in spec.plastic if p.teacher}   # an error rule's third factor
    assert len(ax.patches) == len(spec.synapses) + len(teachers)
    assert sum(t.get_text() == "teacher (third factor)" for t in ax.texts) == len(teachers)
    assert sum(len(c.get_offsets()) for c in ax.collections) == len(spec.neurons)
    assert ax.get_title().startswith(f"{spec.name}: {len(spec.neurons)} neurons, {len(spec.synapses)} synapses "
                                      f"({len(spec.plastic)} plastic")


def test_the_command_writes_the_figure_and_keeps_a_file_it_did_not_make(tmp_path, capsys):
    out = tmp_path / "c.png"
    assert main(["associative_turns", "--bindings", "associative_turns", "-o", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    out.write_bytes(b"mine")
    assert main(["associative_turns", "-o", str(out)]) == 2
    assert out.read_bytes() == b"mine" and "--force" in capsys.readouterr().err
    assert main(["no_such_circuit", "-o", str(tmp_path / "d.png")]) == 2
    assert "no_such_circuit" in capsys.readouterr().err


def test_every_bundled_circuit_is_drawn_here():
    bundled = {p.stem for p in data_dir("circuits").glob("*.toml")}
    assert {c for c, _ in PAIRS} == bundled
