"""The spatial-memory pieces: the cause of an avoidance by delivered charge, the blue zone,
the cues going off mid-phase, lesions, and their bad inputs."""

import math

import numpy as np
import pytest

from snn_rat.control.avoidance import AvoidanceController, attribute
from snn_rat.control.behaviour import BehaviourSpec
from snn_rat.core.config import ConfigError
from snn_rat.experiment import load_experiment
from snn_rat.model.circuit import load_circuit
from snn_rat.tasks.closed_loop import lesioned, phase_weights
from snn_rat.worlds.spec import load_arena


def test_cause_is_vibration_first_then_the_larger_charge():
    idx = {"vibration": (0,), "color": (1,), "place": (2, 3)}
    w = np.array([1.5, 0.9, 1.4, 0.05, 0.0])
    assert attribute(np.array([1, 5, 5, 0, 1]), w, idx) == "vibration"
    assert attribute(np.array([0, 1, 1, 0, 1]), w, idx) == "place"      # 1.4 > 0.9
    assert attribute(np.array([0, 2, 1, 0, 1]), w, idx) == "color"      # 1.8 > 1.4
    assert attribute(np.array([0, 0, 0, 9, 1]), w, idx) == "place"      # 0.45 > 0
    assert attribute(np.array([0, 0, 0, 0, 1]), w, idx) == "other"


def test_controller_reads_the_weights_onto_motion_from_the_circuit():
    c = load_circuit("spatial_memory")
    ctl = AvoidanceController.for_circuit(c, "motion", {}, spec=BehaviourSpec(), cruise_m_s=0.2,
                                          wheel_separation_m=0.2)
    pw = np.arange(len(c.plastic), dtype=float)
    w = ctl.weights_in(pw)
    assert w[c.index("vibration")] == 1.5
    for j, lab in enumerate(c.plastic_labels()):
        assert w[c.index(lab.split("->")[0])] == j
    assert w[c.index("grid_1")] == 0.0


def test_zone_entries_count_crossings_from_t0_not_a_stay_under_way():
    from snn_rat.tasks.closed_loop import entries_from

    t = np.arange(10) * 1.0
    inside = np.array([1, 1, 0, 0, 1, 1, 0, 0, 0, 1], dtype=bool)
    assert entries_from(inside, t) == 2            # starting inside is not an entry
    assert entries_from(inside, t, 5.0) == 1       # inside at t0 = 5 s: only the entry at 9 s
    assert entries_from(inside, t, 2.0) == 2
    assert entries_from(inside, t, 20.0) == 0


def test_blue_zone_stands_in_front_of_the_blue_arc_with_the_red_zones_shape():
    a = load_arena("two_cues")
    assert a.zones() == ("red_zone", "blue_zone")
    red, blue = np.array(a.zone_polygon("red_zone")), np.array(a.zone_polygon("blue_zone"))
    np.testing.assert_allclose(np.sort(blue[:, 0]), np.sort(-red[:, 0]), atol=1e-12)
    np.testing.assert_allclose(np.sort(blue[:, 1]), np.sort(red[:, 1]), atol=1e-12)
    assert a.in_zone(-0.7, 0.0, "blue_zone") and not a.in_zone(-0.7, 0.0)
    assert a.distance_to_zone(0.0, 0.0) == pytest.approx(0.31) and a.distance_to_zone(0.7, 0.0) == 0.0
    assert load_arena("open_field").zones() == ("red_zone",)


def test_a_zone_on_an_arc_that_does_not_exist_names_the_key():
    with pytest.raises(ConfigError, match="blue_zone.arc"):
        load_arena("two_cues", ("arena.blue_zone.arc=5",))


def test_cues_go_off_at_the_time_asked_and_the_camera_sees_white():
    from snn_rat.perception.color import color_mask

    def color_fraction(img, c):
        return float(color_mask(img, c).mean())
    from snn_rat.worlds.pybullet.world import World

    with World("two_cues") as w:
        obs, _ = w.reset(0, {"bumpers": False, "cues_off_at_s": 0.2})
        seen = [color_fraction(obs.camera.image, "red")]
        for _ in range(6):
            obs, _ = w.step(0.0, 0.0)
            seen.append(color_fraction(obs.camera.image, "red"))
        assert seen[0] > 0.2 and seen[3] > 0.2          # t = 0, 0.15 s: the red arc in front
        assert seen[4] == 0.0 and seen[6] == 0.0        # from t = 0.2 s: a white wall
        for bad in (-1.0, "abc", True, float("nan")):
            with pytest.raises(ValueError, match="cues_off_at_s"):
                w.reset(0, {"cues_off_at_s": bad})
        obs, _ = w.step(0.0, 0.0)  # a refused reset leaves the world as it was
        assert obs.t == pytest.approx(0.35)


def test_lesion_puts_the_named_plastic_synapses_back_at_their_initial_weights():
    cfg, _, _ = load_experiment("spatial_memory")
    c = load_circuit("spatial_memory")
    learned = np.array(c.initial_weights()) + 0.5
    w = phase_weights(cfg.phases["place_lesion"], c, learned)
    init = c.initial_weights()
    hit = lesioned(c, ("place->motion",))
    places = [n.name for n in c.neurons if n.group == "place"]
    assert len(places) >= 6 and [c.synapses[k].pre for k in hit] == places
    for k in range(len(init)):
        assert w[k] == (init[k] if k in hit else learned[k])
    assert phase_weights(cfg.phases["intact"], c, learned).tolist() == learned.tolist()


@pytest.mark.parametrize("override, key", [
    ("phases.place_lesion.lesion=['hippocampus->motion']", "phases.place_lesion.lesion[0]"),
    ("phases.place_lesion.lesion=['place']", "lesion[0]"),
    ("phases.cue_hidden.cue_off_after_s=500", "cue_off_after_s"),
    ("phases.cue_hidden.cue_off_after_s=-1", "cue_off_after_s"),
    ("phases.cue_hidden.cue_off_after_s=20.05", "phases.cue_hidden.cue_off_after_s"),
    ("phases.training.respond_to=['vibration', 'smell']", "phases.training.respond_to"),
])
def test_bad_spatial_memory_phase_keys_name_the_file_and_key(override, key):
    with pytest.raises(ConfigError) as e:
        load_experiment("spatial_memory", (override,))
    assert key in str(e.value) and "spatial_memory.toml" in str(e.value)


def test_turning_away_from_a_place_memory_needs_place_neurons_and_names_the_key():
    ok = load_experiment("two_colours")[0]
    assert ok.behaviour.place_turn == "back"
    with pytest.raises(ConfigError) as e:
        load_experiment("two_colours", ('behaviour.place_turn="away_from_memory"',))
    assert "behaviour.place_turn" in str(e.value) and "two_colours.toml" in str(e.value)
    assert "no place neuron" in str(e.value)


def test_spatial_memory_circuit_has_one_field_per_place_cell_in_the_rate_model():
    """The grid sets of the bindings put exactly one firing centre of all three lattices on
    each place cell's centre inside the arena (the rate model of eq. 1-3, 7)."""
    from scipy import ndimage

    from snn_rat.interface.bindings import load_bindings
    from snn_rat.spatial.grid import GridCell, grid_rate

    c, b = load_circuit("spatial_memory"), load_bindings("spatial_memory")
    xs = np.linspace(-1.25, 1.25, 201)
    X, Y = np.meshgrid(xs, xs)
    P = np.stack([X, Y], -1)
    inside = X ** 2 + Y ** 2 < 1.2 ** 2
    for place in (n.name for n in c.neurons if n.group == "place"):
        pre = [s.pre for s in c.synapses if s.post == place]
        assert len(pre) == 3
        tot = sum(grid_rate(P, GridCell.from_vector([v if i != 1 else math.radians(v) for i, v in
                                                     enumerate(b.inputs[g].grid)])) for g in pre) / 3
        assert ndimage.label((tot > 0.7) & inside)[1] == 1, place


def test_spatial_memory_run_scores_from_cue_off_lesions_and_draws_its_memory(tmp_path):
    """A short run of the real experiment (Brian2, pybullet): the cue-hidden phase's
    measures start when the cues go off and the camera sees no colour from then on; the
    lesioned phase starts with the place weights at their initial values and the others as
    learned; the summary and figures carry the spatial-memory measures."""
    import snn_rat

    phases = ("training", "cue_hidden", "place_lesion", "intact", "control", "extinction")
    short = {"training": 10, "cue_hidden": 8, "place_lesion": 3, "intact": 3, "control": 3, "extinction": 3}
    over = [f"phases.{p}.duration_s={short[p]}" for p in phases]
    over += ["phases.cue_hidden.cue_off_after_s=4", "phases.control.cue_off_after_s=1",
             "record_sensors=false", "parallel=false"]
    run = snn_rat.run_experiment("spatial_memory", out=tmp_path / "r", seed=2, overrides=tuple(over),
                                 figures=False)
    s = run.summary["phases"]
    ch = run.phase("cue_hidden")
    t = ch.t
    assert s["cue_hidden"]["scored_from_s"] == 4.0 and s["intact"]["scored_from_s"] == 0.0
    colours = ch.stream("red_fraction") + ch.stream("blue_fraction")
    assert np.all(colours[t >= 4.0] == 0.0)
    # onsets from the first tick driven by what the sensors read once the cues were off
    assert s["cue_hidden"]["avoidances_total"] == sum(1 for e in run.events
                                                      if e["phase"] == "cue_hidden" and e["t"] >= 4.05 - 1e-9)
    labels = run.config["circuit"]["plastic"]
    ends = s["training"]["weights_end"]
    learned = [ends[f"{p['pre']}->{p['post']}"] for p in labels]
    lesion0 = run.phase("place_lesion").stream("plastic_weights")[0]
    intact0 = run.phase("intact").stream("plastic_weights")[0]
    for j, p in enumerate(labels):
        if p["pre"].startswith("place"):
            assert lesion0[j] == 0.05 and intact0[j] == learned[j]
        else:
            assert lesion0[j] == learned[j]
    for name in phases:
        assert set(s[name]["weights_end"]) == {f"{p['pre']}->{p['post']}" for p in labels}
        assert "blue_zone_entries" in s[name] and "place" in s[name]["avoidances"]
    assert s["training"]["plastic_unchanged_until_first_bump"] is True
    from snn_rat.plots.closed_loop import plot_memory_map, plot_test_phases

    ax = plot_memory_map(run)
    assert len(ax.collections) > 8 and "Spatial memory after training" in ax.get_title()
    # the centre its place avoidances turn away from: the fields' centres weighted by the learned weights
    from snn_rat.control.avoidance import memory_centre
    from snn_rat.interface.bindings import load_bindings
    from snn_rat.interface.encoder import Encoder, place_field_centres

    c, b = load_circuit("spatial_memory"), load_bindings("spatial_memory")
    w_in = np.zeros(len(c.neurons))
    for p in labels:
        w_in[c.index(p["pre"])] = ends[f"{p['pre']}->{p['post']}"]
    want = memory_centre(place_field_centres(c, b, Encoder.from_bindings(c, b), 1.3), w_in)
    marks = [ln for ln in ax.get_lines() if ln.get_label().startswith("memory centre")]
    assert len(marks) == 1 and tuple(np.ravel(marks[0].get_xydata())) == pytest.approx(want)
    fig = plot_test_phases(run)
    assert [a.get_title().split(" (")[0] for a in fig.axes] == ["cue_hidden", "place_lesion", "intact", "control"]


def test_a_phase_that_responds_to_bumps_only_ignores_what_red_fires(tmp_path):
    """Real Brian2 and pybullet: with ``red -> motion`` strong from the start, the robot
    that drives towards red turns away from it, unless the phase responds to bumps only;
    then red still fires the motion neuron (and Oja's rule still learns from it), but no
    colour avoidance starts and the robot drives on into the bump area."""
    import snn_rat

    synapses = load_circuit("spatial_memory").synapses
    k = next(i for i, syn in enumerate(synapses) if (syn.pre, syn.post) == ("color_red", "motion"))
    exp = tmp_path / "respond.toml"
    phase = ('duration_s = 12.0\nbumpers = false\nvibration = false\nplasticity = true\nweight = "initial"\n'
             'streams = "same"\n')
    exp.write_text('kind = "closed_loop"\nname = "respond"\narena = "two_cues"\ncircuit = "spatial_memory"\n'
                   'bindings = "spatial_memory"\nparallel = false\nrecord_sensors = false\n'
                   f'[phases.every_cause]\n{phase}[phases.bumps_only]\n{phase}respond_to = ["vibration"]\n')
    run = snn_rat.run_experiment(str(exp), out=tmp_path / "r", seed=0, figures=False,
                                 overrides=(f"circuit.synapses[{k}].weight=2.0",))
    s = run.summary["phases"]
    assert s["every_cause"]["avoidances"]["color"] >= 1
    assert s["bumps_only"]["avoidances_total"] == 0
    assert len(run.phase("bumps_only").spike_trains()["motion"]) > 0
    assert s["bumps_only"]["red_zone_entries"] >= 1
    labels = [f"{p['pre']}->{p['post']}" for p in run.config["circuit"]["plastic"]]
    red = labels.index("color_red->motion")
    assert run.phase("bumps_only").stream("plastic_weights")[-1][red] != 0.05


def test_the_avoidance_experiment_is_spatial_memory_but_for_its_training():
    """spatial_memory trains with the robot acting on its bumps only, with the colour post
    trace and fraction_min of its circuit and bindings, and turns away from its place
    memory; spatial_memory_avoidance differs in nothing but that its robot acts on every
    cause in training, turns back from a place, and those four keys."""
    from dataclasses import replace

    from snn_rat.interface.bindings import load_bindings

    a, b = (load_experiment(n)[0] for n in ("spatial_memory", "spatial_memory_avoidance"))
    assert a.phases["training"].respond_to == ("vibration",) and b.phases["training"].respond_to is None
    assert replace(a.phases["training"], respond_to=None) == b.phases["training"]
    assert {k: v for k, v in b.phases.items() if k != "training"} == {k: v for k, v in a.phases.items()
                                                                      if k != "training"}
    assert a.behaviour.place_turn == "away_from_memory" and b.behaviour.place_turn == "back"
    assert replace(a.behaviour, place_turn="back") == b.behaviour
    assert (b.arena, b.circuit, b.bindings) == (a.arena, a.circuit, a.bindings)
    assert a.set == () and b.set == ("circuit.plastic[0].tau_post_s=0.5", "circuit.plastic[1].tau_post_s=0.5",
                                     "bindings.inputs.color_red.fraction_min=0.3",
                                     "bindings.inputs.color_blue.fraction_min=0.3")
    c = load_circuit("spatial_memory")
    assert [(p.pre, p.tau_post_s) for p in c.plastic[:2]] == [("color_red", 0.2), ("color_blue", 0.2)]
    bind = load_bindings("spatial_memory")
    assert [bind.inputs[n].fraction_min for n in ("color_red", "color_blue")] == [0.25, 0.25]
