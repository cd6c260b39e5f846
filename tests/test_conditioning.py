"""The conditioning battery: its designs load for both rules, its circuits differ only in
the rule, a circuit bound to ``escape`` alone decides when to avoid (not which way), and
the table command's measures and verdicts on runs."""

import glob
import json
import re
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from snn_rat.experiment import load_experiment
from snn_rat.model.circuit import load_circuit
from snn_rat.tasks.closed_loop import conditioning as cond

DESIGNS = sorted(glob.glob(str(Path(__file__).parents[1] / "experiments" / "conditioning_*.toml")))


def test_every_design_loads_for_both_rules_and_names_its_table_phases():
    assert len(DESIGNS) == 6
    names = set()
    for path in DESIGNS:
        for circuit in ("conditioning", "conditioning_error"):
            cfg = load_experiment(path, (f"circuit={circuit}",))[0]
        names.add(cfg.name)
        for ph in cond.PHENOMENA:
            if ph.experiment == cfg.name:
                for phase in (ph.design, ph.control):
                    assert phase.split(":")[0] in cfg.phases, (cfg.name, phase)
    assert {ph.experiment for ph in cond.PHENOMENA} == names


def test_the_two_circuits_differ_only_in_the_rule_and_its_teacher():
    oja, err = load_circuit("conditioning"), load_circuit("conditioning_error")
    assert oja.names == err.names
    assert {(s.pre, s.post) for s in oja.synapses} - {(s.pre, s.post) for s in err.synapses} == {("vibration", "avoid")}
    assert [(p.pre, p.post) for p in oja.plastic] == [(p.pre, p.post) for p in err.plastic]
    assert {p.rule for p in oja.plastic} == {"oja"} and {p.rule for p in err.plastic} == {"error"}
    assert {p.teacher for p in err.plastic} == {"vibration"}


def test_a_circuit_bound_to_escape_alone_decides_when_and_the_controller_draws_the_side():
    from snn_rat.control import behaviour as bh
    from snn_rat.control.motor import MotorController
    from snn_rat.interface.bindings import load_bindings

    circuit, bindings = load_circuit("conditioning"), load_bindings("conditioning")
    assert bindings.decides_direction
    ctl = MotorController.for_circuit(circuit, bindings, {}, spec=bh.BehaviourSpec(), cruise_m_s=0.2,
                                      wheel_separation_m=0.1)
    assert sorted(ctl.motor_idx) == sorted([circuit.index("escape"), circuit.index("avoid")])
    counts = np.zeros(len(circuit.neurons))
    counts[circuit.index("avoid")] = 2
    sides = set()
    for seed in range(12):
        rng = np.random.default_rng(seed)
        state, _, _, spikes = ctl.decide(bh.BehaviourState(), counts, (0.0, 0.0), 0.05, rng)
        assert spikes == 2 and state.mode != "explore"
        sides.add(state.turn_sign)
    assert sides == {1.0, -1.0}                 # both sides, drawn by the controller's own stream
    quiet = np.zeros(len(circuit.neurons))
    quiet[circuit.index("color_red")] = 50      # an input neuron alone starts nothing
    assert ctl.decide(bh.BehaviourState(), quiet, (0.0, 0.0), 0.05, np.random.default_rng(0))[3] == 0


def fake_run(seed, design_rate, control_rate, rule="error", design="test", control="control"):
    phases = {design: {"duration_s": 60.0, "scored_from_s": 0.0, "avoidances_total": design_rate,
                       "avoidances": {"color": design_rate}},
              control: {"duration_s": 60.0, "scored_from_s": 0.0, "avoidances_total": control_rate,
                        "avoidances": {"color": control_rate}}}
    return SimpleNamespace(summary={"phases": phases}, events=[], info={"seed": seed}, path=Path(f"seed-{seed}"),
                           config={"circuit": {"plastic": [{"rule": rule}]}, "experiment": {"phases": {}}})


ACQ = cond.PHENOMENA[0]


def test_a_consistent_effect_in_the_predicted_direction_is_shown_and_its_reverse_is_opposite():
    up = {s: fake_run(s, 8 + s % 3, 1) for s in range(10)}
    e = cond.effect(ACQ, up)
    assert e["verdict"] == "shown" and e["paired"].median_difference > 0 and e["paired"].wilcoxon_p < 0.05
    down = {s: fake_run(s, 1, 8 + s % 3) for s in range(10)}
    assert cond.effect(ACQ, down)["verdict"] == "opposite"
    mixed = {s: fake_run(s, 5 + (1 if s % 2 else -1), 5) for s in range(10)}
    assert cond.effect(ACQ, mixed)["verdict"] == "not shown"
    assert cond.effect(ACQ, {}) is None


def test_no_difference_in_any_seed_is_not_shown_and_says_why_it_has_no_p_value():
    """Every seed the same on both sides (a cue that fires avoid at every chance in the
    design and in its control): the signed-rank test has nothing to rank, and the cell says
    so instead of printing p = nan."""
    same = {s: fake_run(s, 6, 6) for s in range(10)}
    e = cond.effect(ACQ, same)
    assert e["verdict"] == "not shown" and e["paired"].median_difference == 0
    cell = cond._cell(e)
    assert "no test (every difference 0)" in cell and "nan" not in cell


def test_both_directions_ask_the_same_evidence():
    """A sign -1 phenomenon (blocking: blue after red gains less): the data of a shown
    effect reversed are opposite, and an interval that excludes 0 with p >= 0.05 (nine
    seeds a little one way, one far the other) is not shown either way."""
    blocking = next(ph for ph in cond.PHENOMENA if ph.name == "blocking")
    assert blocking.sign == -1
    less = {s: fake_run(s, 1, 8 + s % 3, design="test_blue", control="test_blue_control") for s in range(10)}
    assert cond.effect(blocking, less)["verdict"] == "shown"
    more = {s: fake_run(s, 8 + s % 3, 1, design="test_blue", control="test_blue_control") for s in range(10)}
    assert cond.effect(blocking, more)["verdict"] == "opposite"
    d = cond.effect(ACQ, {s: fake_run(s, 2 if s < 9 else 0, 1 if s < 9 else 20) for s in range(10)})["paired"]
    assert d.ci_low > 0 and d.wilcoxon_p >= 0.05
    assert cond.verdict(d.ci_low, d.ci_high, d.wilcoxon_p, +1) == "not shown"
    assert cond.verdict(-d.ci_high, -d.ci_low, d.wilcoxon_p, -1) == "not shown"


def test_a_third_of_a_phase_counts_its_own_events_per_minute():
    run = fake_run(0, 0, 0)
    run.summary["phases"]["extinction"] = {"duration_s": 90.0, "scored_from_s": 0.0}
    run.events = ([{"phase": "extinction", "t": t, "cause": "color"} for t in (1.0, 2.0, 29.0)]
                  + [{"phase": "extinction", "t": 75.0, "cause": "place"}, {"phase": "test", "t": 75.0, "cause": "color"}])
    assert cond.per_minute(run, "extinction:first", "all") == pytest.approx(6.0)
    assert cond.per_minute(run, "extinction:last", "all") == pytest.approx(2.0)
    assert cond.per_minute(run, "extinction:last", "color") == 0.0


def test_the_command_reads_real_runs_and_refuses_what_it_must(tmp_path, capsys):
    from snn_rat.cli import main as cli

    design = [d for d in DESIGNS if d.endswith("conditioning_acquisition.toml")][0]
    folder = tmp_path / "sweep"
    run_dir = folder / "runs" / "circuit=conditioning_error" / "seed-0"
    short = ["--set", "phases.training.duration_s=4.0", "--set", "phases.test.duration_s=2.0",
             "--set", "phases.control.duration_s=2.0", "--set", "circuit=conditioning_error",
             "--set", "record_sensors=false", "--set", "parallel=false"]
    assert cli(["run", design, "--out", str(run_dir), *short]) == 0
    out = tmp_path / "table.md"
    assert cond.main([str(folder), "--out", str(out)]) == 0
    text = out.read_text()
    assert "| acquisition (Pavlovian) |" in text and "seeds 0-0" in text
    assert "not run" in text                       # the designs with no runs say so
    assert "| Pavlovian | error-driven | 0 |" in text
    assert cond.main([str(folder), "--out", str(out)]) == 2      # no --force: kept
    assert "exists" in capsys.readouterr().err
    assert cond.main([str(tmp_path / "nothing")]) == 2
    assert "not a sweep folder" in capsys.readouterr().err
    # one seed twice, or one design and rule from two set-ups (here another gain): refused
    assert cond.main([str(folder), str(folder)]) == 2
    assert "seed 0 of conditioning_acquisition (error-driven rule) twice" in capsys.readouterr().err
    info = json.loads((run_dir / "run.json").read_text())
    assert len(info["setup_hash"]) == 64 and info["setup_hash"] != info["config_hash"]

    def another_seed(name, edit_config, setup_hash):
        other = tmp_path / name / "runs" / "circuit=conditioning_error" / "seed-1"
        shutil.copytree(run_dir, other)
        config = json.loads((other / "config.json").read_text())
        edit_config(config)
        (other / "config.json").write_text(json.dumps(config))
        (other / "run.json").write_text(json.dumps({**info, "seed": 1, "setup_hash": setup_hash}))
        return str(tmp_path / name)

    def double_gain(config):
        config["circuit"]["plastic"][0]["gain"] *= 2

    def moved(config):                   # the same files, read from another checkout
        config["source"] = "/elsewhere/" + Path(config["source"]).name

    assert cond.main([str(folder), another_seed("gain", double_gain, "0" * 64)]) == 2
    assert "different set-ups" in capsys.readouterr().err
    pooled = tmp_path / "pooled.md"
    assert cond.main([str(folder), another_seed("moved", moved, info["setup_hash"]), "--out", str(pooled)]) == 0
    assert "seeds 0-1" in pooled.read_text()
    # the README's block is replaced, the rest of the file kept; no block: refused
    readme = tmp_path / "README.md"
    readme.write_text(f"# top\n\n{cond.README_BEGIN}\nold\n{cond.README_END}\n\n## after\n")
    assert cond.main([str(folder), "--readme", str(readme)]) == 0
    text = readme.read_text()
    assert text.startswith("# top\n") and text.endswith("## after\n") and "old" not in text
    assert "| acquisition (Pavlovian) | not run | " in text and "(partial: 1 of 10 seeds)" in text
    row = next(ln for ln in text.splitlines() if ln.startswith("| acquisition (Pavlovian) |"))
    verdict = "(shown|not shown|opposite)"
    assert re.search(rf"\| {verdict}; {verdict} \(partial: 1 of 10 seeds\) \|$", row), row   # behaviour; weights
    readme.write_text("# no block\n")
    assert cond.main([str(folder), "--readme", str(readme)]) == 2
    assert readme.read_text() == "# no block\n"
    # the design's figure: a PNG per sweep folder
    from snn_rat.plots.conditioning import main as figures

    assert figures([str(folder), "-o", str(tmp_path / "figs")]) == 0
    assert (tmp_path / "figs" / "conditioning_acquisition.png").read_bytes()[:4] == b"\x89PNG"     # one per design
    json.loads((run_dir / "summary.json").read_text())


def extinction_run(seed, first, last, rule="error"):
    """An extinction run: ``first`` / ``last`` avoidances in those thirds of 240 s of
    extinction, two and two in its frozen control's; the red weight 0.8 -> 0.3."""
    run = fake_run(seed, 0, 0, rule=rule)
    events = [{"phase": "extinction", "t": 10.0 + i, "cause": "color"} for i in range(first)]
    events += [{"phase": "extinction", "t": 170.0 + i, "cause": "color"} for i in range(last)]
    events += [{"phase": "extinction_control", "t": t, "cause": "color"} for t in (1.0, 2.0, 200.0, 201.0)]
    test = {"duration_s": 60.0, "scored_from_s": 0.0, "avoidances_total": 3, "avoidances": {"color": 1, "place": 2},
            "plastic_weights_end": {"color_red->avoid": 0.3}}
    run.summary["phases"].update({
        "acquisition": {"plastic_weights_end": {"color_red->avoid": 0.8}},
        "extinction": {"duration_s": 240.0, "scored_from_s": 0.0, "plastic_weights_end": {"color_red->avoid": 0.3}},
        "extinction_control": {"duration_s": 240.0, "scored_from_s": 0.0,
                               "plastic_weights_end": {"color_red->avoid": 0.8}},
        "test_renewal": test, "test_after_pause": test,
        "test_extinguished": dict(test, avoidances={"color": 0, "place": 1})})
    run.events = events
    return run


def test_extinction_is_read_against_its_frozen_control_and_its_fade_seed_by_seed():
    ext = next(ph for ph in cond.PHENOMENA if ph.name == "extinction")
    assert (ext.design, ext.control, ext.sign) == ("extinction:last", "extinction_control:last", -1)
    runs = {s: extinction_run(s, 8, 1 + s % 3) for s in range(10)}
    # a fade within the phase (8 avoidances in its first third, 1-3 in its last) that its frozen
    # control matches at the end (0.75-2.25 / min against 1.5) is not extinction
    assert cond.effect(ext, runs)["verdict"] == "not shown"
    fading = {s: extinction_run(s, 8, s % 2) for s in range(10)}      # 0 or 1 against the control's 2
    assert cond.effect(ext, fading)["verdict"] == "shown"
    lines = cond.extinction_rows({("conditioning_extinction", False, "error"): fading})
    assert "| error-driven | 0 | 6.00 / 0.00 | 1.50 / 1.50 | 0.00 | 0.800 / 0.300 | 1 + 2 | 0 + 1 |" in lines
    summary = [ln for ln in lines if ln.startswith("| error-driven | 10 of 10 |")]
    assert len(summary) == 1 and summary[0].endswith("| 10 |")     # every seed's fade <= 1/2
    # read in the weights: red's fell (0.3 at the end of extinction, 0.8 at the end of its control)
    w = cond.effect(ext, runs, "weight")
    assert w["verdict"] == "shown" and w["paired"].median_difference == pytest.approx(-0.5)
    assert ext.cue == "color_red" and next(ph for ph in cond.PHENOMENA if ph.name == "blocking").cue == "color_blue"
    table = cond.weight_table({("conditioning_extinction", False, "error"): runs})
    row = next(ln for ln in table if ln.startswith("| extinction |"))
    assert "**shown**: 0.300 vs 0.800; difference -0.500" in row and row.count("not run") == 1    # Oja's cell
    none = cond.extinction_rows({("conditioning_extinction", False, "oja"): {0: extinction_run(0, 0, 3, "oja")}})
    assert any("no seed avoided in the first third" in ln for ln in none)


def test_no_rise_before_the_first_bump_reads_the_training_weight_up_to_the_first_contact():
    class Phase:
        def __init__(self, w, contact):
            self.w, self.contact = np.array(w, dtype=float), np.array(contact, dtype=float)

        def column(self, stream, label):
            assert (stream, label) == ("plastic_weights", "color_red->avoid")
            return self.w

        def stream(self, name):
            assert name == "bumper_contact"
            return self.contact

    class Run:
        def __init__(self, w, contact):
            self._p = Phase(w, contact)

        def phase(self, name):
            assert name == "training"
            return self._p

    f = cond.no_rise_before_first_bump
    # a tick's row holds the weights at its start: the bump's own tick still the old one
    assert f(Run([0.05, 0.05, 0.05, 0.6], [0, 0, 1, 0]))         # held, then a step at the bump
    assert f(Run([0.05, 0.04, 0.03, 0.6], [0, 0, 1, 0]))         # the decay lowered it: no rise
    assert not f(Run([0.05, 0.06, 0.06, 0.6], [0, 0, 1, 0]))     # rose from the cue alone
    assert not f(Run([0.05, 0.05, 0.06], [0, 0, 0]))             # no bump at all: the whole phase
