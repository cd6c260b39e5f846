"""The circuit as data: the bundled file loads, and every bad value names the file and key."""

import pytest

from snn_rat.model.circuit import load_circuit
from snn_rat.core.config import ConfigError
from snn_rat.core.resources import resolve


def test_bundled_circuit_has_its_sixteen_named_neurons():
    c = load_circuit("associative")
    assert len(c.neurons) == 16  # 10 grid, 3 place (3 grid inputs each), vibration, colour, motion
    assert {"vibration", "color", "motion"} <= set(c.names)
    pops = c.populations()
    assert [c.names[i] for i in pops["grid"]] == [f"grid_{k}" for k in range(10)]
    assert len(pops["place"]) == 3 and list(pops) == ["grid", "place", "vibration", "color", "motion"]
    assert [(p.pre, p.post) for p in c.plastic] == [("color", "motion")]
    assert c.initial_weights()[c.plastic_indices()[0]] == pytest.approx(0.05)
    assert c.dt_s == 0.001
    assert c.driven() == {"place_0", "place_1", "place_2", "motion"}  # the rest take sensor input


@pytest.mark.parametrize("override,key,words", [
    ("circuit.synapses[0].pre=grid_99", "circuit.synapses[0].pre", "names no neuron"),
    ("circuit.neurons[15].name=motor", "circuit.synapses[9].post", "names no neuron"),
    ("circuit.lif.tau_m_s=-0.02", "circuit.lif.tau_m_s", "must be > 0"),
    ("circuit.neurons[4].tau_m_s=-1.0", "circuit.neurons[4].tau_m_s", "must be > 0"),
    ("circuit.neurons[1].name=grid_0", "circuit.neurons[1].name", "duplicates"),
    ("circuit.plastic[0].pre=grid_0", "circuit.plastic[0]", "not in [[synapses]]"),
    ("circuit.plastic[0].tau_pre_s=0", "circuit.plastic[0].tau_pre_s", "must be > 0"),
    ("circuit.synapses[0].delay_s=0.0015", "circuit.synapses[0].delay_s", "whole number of dt_s"),
    ("circuit.neurons[0].population=1cortex", "circuit.neurons[0].population", "must be an identifier"),
    ("circuit.neurons[0].kind=grid", "circuit.neurons[0].kind", "not a known key"),
    ("circuit.no_such_key=1", "circuit.no_such_key", "not a known key"),
    ("circuit.coding.vibration_saturation_m_s2=4", "circuit.coding", "not a known key"),
])
def test_bad_circuit_values_name_the_file_and_the_key(override, key, words):
    with pytest.raises(ConfigError) as err:
        load_circuit("associative", (override,))
    msg = str(err.value)
    assert "associative.toml" in msg and key in msg and words in msg, msg


def test_unknown_neuron_in_a_file(tmp_path):
    src = resolve("associative", "circuits").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(src.replace('pre = "vibration"', 'pre = "vibrissa"'))
    with pytest.raises(ConfigError, match=r"bad.toml: circuit.synapses\[9\].pre names no neuron \('vibrissa'"):
        load_circuit(bad)
