"""The error-driven rule (snn_rat.model.error_rule): the Brian2 backend against the
event-by-event reference, its Rescorla-Wagner behaviour (acquisition stops where the
post neuron predicts the teacher; extinction), the fixed_point backend beside it, and the
circuit file's checks."""

import numpy as np
import pytest

from snn_rat.backends.brian2 import Brian2Backend
from snn_rat.core.config import ConfigError, build
from snn_rat.model.circuit import CircuitSpec
from snn_rat.model.error_rule import equilibrium_post_hz, error_rate, error_spikes

CS, US, CR = 0, 1, 2
ETA = 0.002


def circuit(rule: str = "error", **plastic) -> CircuitSpec:
    """A conditioned stimulus ``cs`` plastic onto ``cr``; ``us`` the teacher (error rule)
    or, for Oja's rule, a synapse driving ``cr`` (its Hebbian teacher)."""
    synapses = [{"pre": "cs", "post": "cr", "weight": 0.3}]
    rule_keys = {"rule": rule, "eta": ETA, "w_min": 0.0, "w_max": 3.0, **plastic}
    if rule == "error":
        rule_keys.setdefault("teacher", "us")
    else:
        synapses.append({"pre": "us", "post": "cr", "weight": 1.5})
    data = {"name": "t", "dt_s": 0.001, "neurons": [{"name": "cs"}, {"name": "us"}, {"name": "cr"}],
            "synapses": synapses, "plastic": [{"pre": "cs", "post": "cr", **rule_keys}]}
    return build(CircuitSpec, data, "test circuit")


def drive(t: float, teach: bool) -> np.ndarray:
    """``cs`` at ~100 Hz throughout; ``us`` at ~40 Hz in the first second of every four
    while ``teach``."""
    return np.array([3.0, 1.5 if teach and (t % 4.0) < 1.0 else 0.0, 0.0])


def run(backend, seconds: int, teach: bool = True) -> tuple[list[float], object]:
    """Weights after each second, and all spikes."""
    ws, spikes = [], []
    for _ in range(seconds):
        sp = backend.run(1.0, lambda t: backend.set_drives(drive(t, teach)))
        spikes.append((sp.i, sp.t + backend.t - 1.0))
        ws.append(float(backend.plastic_weights()[0]))
    i = np.concatenate([s[0] for s in spikes])
    t = np.concatenate([s[1] for s in spikes])
    return ws, (i, t)


def test_the_brian2_synapse_follows_the_spike_reference_exactly():
    b = Brian2Backend(circuit(), tick_period_s=0.05)
    b.reset(learning=True)
    ws, (i, t) = run(b, 12)
    times = {k: t[i == k] for k in (CS, US, CR)}
    assert all(len(v) > 20 for v in times.values())   # every neuron fires: the test means something
    pre_t, w_ref = error_spikes(0.3, times[CS], times[US], times[CR], ETA, 0.5, 0.5, 1.0, 0.0, 3.0)
    for second, w in enumerate(ws, start=1):
        k = np.searchsorted(pre_t, second - 1e-9) - 1
        assert w == pytest.approx(w_ref[k], abs=1e-9)
    assert min(ws) < 0.2 and max(ws) > 0.6        # it both learns and unlearns within each cycle


def test_acquisition_stops_where_the_post_neuron_predicts_the_teacher():
    """Teacher on for 1 s of every 4: the weight settles where ``cr`` fires, over a cycle,
    as often as the teacher (gain 1, equal time constants): Rescorla-Wagner's asymptote."""
    b = Brian2Backend(circuit(eta=0.0005), tick_period_s=0.05)
    b.reset(learning=True)
    _, (i, t) = run(b, 80)
    late = t > 40.0
    n_us, n_cr = np.sum((i == US) & late), np.sum((i == CR) & late)
    assert n_us > 300
    assert n_cr == pytest.approx(equilibrium_post_hz(n_us, 0.5, 0.5), rel=0.35)


def test_extinction_the_weight_falls_without_the_teacher_where_oja_keeps_it():
    out = {}
    for rule in ("error", "oja"):
        b = Brian2Backend(circuit(rule), tick_period_s=0.05)
        b.reset(weights=np.array([1.2] + ([1.5] if rule == "oja" else [])), learning=True)
        ws, (i, t) = run(b, 20, teach=False)
        out[rule] = (ws, np.sum(i == CR))
    ws, n_cr = out["error"]
    assert ws[-1] < 0.6 < 1.2 and n_cr > 0    # the response itself was the error: it fell
    assert ws == sorted(ws, reverse=True)      # monotonically: no teacher, only the prediction
    ws_oja, _ = out["oja"]
    assert ws_oja[-1] > 1.0                    # Oja's rule has no error term: it does not extinguish


def test_with_decay_the_brian2_synapse_follows_the_reference_and_extinguishes_below_threshold():
    """The cue's own weight in the prediction (``decay``): Brian2 against the reference
    event by event; without the teacher the weight falls on past the one at which ``cr``
    stops firing, where with ``decay = 0`` it stops there."""
    b = Brian2Backend(circuit(decay=5.0), tick_period_s=0.05)
    b.reset(learning=True)
    ws, (i, t) = run(b, 12)
    times = {k: t[i == k] for k in (CS, US, CR)}
    assert all(len(v) > 20 for v in times.values())
    pre_t, w_ref = error_spikes(0.3, times[CS], times[US], times[CR], ETA, 0.5, 0.5, 1.0, 0.0, 3.0, decay=5.0)
    for second, w in enumerate(ws, start=1):
        k = np.searchsorted(pre_t, second - 1e-9) - 1
        assert w == pytest.approx(w_ref[k], abs=1e-9)
    # a weight that no longer fires cr (0.3: cs alone stays below threshold), no teacher:
    # with decay 0 nothing changes; with decay 5 it falls on towards w_min
    ends = {}
    for decay in (0.0, 5.0):
        b = Brian2Backend(circuit(decay=decay), tick_period_s=0.05)
        b.reset(weights=np.array([0.3]), learning=True)
        ws, (i, t) = run(b, 10, teach=False)
        assert np.sum(i == CR) == 0 and np.sum(i == CS) > 500
        ends[decay] = ws[-1]
    assert ends[0.0] == 0.3
    assert ends[5.0] < 0.1


def test_the_rate_form_with_decay_falls_without_teacher_or_response():
    w = error_rate(0.5, [40.0] * 10, [0.0] * 10, [0.0] * 10, 0.1, ETA, 0.5, 0.5, decay=5.0)
    assert np.all(np.diff(w) < 0)
    assert w[-1] == pytest.approx(0.5 * np.prod([1 - 0.1 * ETA * 40.0 * 5.0] * 10))
    # a cue absent learns and unlearns nothing
    assert np.all(error_rate(0.5, [0.0] * 10, [0.0] * 10, [0.0] * 10, 0.1, ETA, 0.5, 0.5, decay=5.0) == 0.5)


def test_the_rate_form_is_rescorla_wagner():
    # no teacher, the post neuron silent: nothing changes; a cue absent learns nothing
    w = error_rate(0.5, [40.0] * 10, [0.0] * 10, [0.0] * 10, 0.1, ETA, 0.5, 0.5)
    assert np.all(w == 0.5)
    w = error_rate(0.5, [0.0] * 10, [50.0] * 10, [0.0] * 10, 0.1, ETA, 0.5, 0.5)
    assert np.all(w == 0.5)
    # the teacher above the prediction: up; below: down
    up = error_rate(0.5, [40.0] * 10, [50.0] * 10, [10.0] * 10, 0.1, ETA, 0.5, 0.5)
    down = error_rate(0.5, [40.0] * 10, [10.0] * 10, [50.0] * 10, 0.1, ETA, 0.5, 0.5)
    assert up[-1] > 0.5 > down[-1]


@pytest.mark.parametrize("decay", [0.0, 5.0])
def test_the_fixed_point_backend_runs_the_rule_as_brian2_does(decay):
    from snn_rat.backends.fixed_point import FixedPointBackend, FixedPointFormat
    from snn_rat.export.nir import roundtrip

    spec = circuit(decay=decay)
    b = Brian2Backend(spec, tick_period_s=0.05)
    b.reset(learning=True)
    f = FixedPointBackend(spec, graph=roundtrip(spec), tick_period_s=0.05,
                          fmt=FixedPointFormat(weight_bits=12, trace_bits=12))
    f.reset(learning=True)
    wb, _ = run(b, 12)
    wf, _ = run(f, 12)
    assert np.max(np.abs(np.array(wb) - np.array(wf))) < 0.15
    assert max(wf) > 0.6 and min(wf) < 0.2


def test_the_nir_file_carries_the_rule_and_the_loihi2_preset_maps_it():
    from snn_rat.backends.fixed_point.nir_circuit import parse_nir
    from snn_rat.backends.loihi2.mapping import map_circuit
    from snn_rat.export.nir import roundtrip
    from snn_rat.model.nir_meta import decode_metadata

    g = roundtrip(circuit(gain=1.5, tau_teacher_s=0.25))
    rule = decode_metadata(g.metadata)["plasticity"][0]
    assert (rule["rule"], rule["teacher"], rule["gain"], rule["tau_teacher_s"]) == ("error", "us", 1.5, 0.25)
    c = parse_nir(g)
    assert c.plastic[0]["teacher"] == US and c.plastic[0]["rule"] == "error"
    rule = next(d.rule for d in map_circuit(c).denses if d.rule is not None)
    assert rule.kind == "error" and rule.teacher_tau == 250      # tests/test_loihi2.py has the rest


@pytest.mark.parametrize("rule, extra, key", [
    ("error", {"teacher": None}, "plastic[0].teacher"),
    ("error", {"teacher": "nobody"}, "plastic[0].teacher"),
    ("error", {"teacher": "cr"}, "plastic[0].teacher"),
    ("oja", {"teacher": "us"}, "plastic[0].teacher"),
    ("oja", {"gain": 2.0}, "plastic[0].gain"),
    ("oja", {"tau_teacher_s": 0.3}, "plastic[0].tau_teacher_s"),
    ("error", {"gain": 0.0}, "plastic[0].gain"),
    ("hebb", {}, "plastic[0].rule"),
])
def test_a_bad_rule_is_refused_naming_its_key(rule, extra, key):
    with pytest.raises(ConfigError, match=key.replace("[", r"\[").replace("]", r"\]")):
        circuit(rule, **extra)
