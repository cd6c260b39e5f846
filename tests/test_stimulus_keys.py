"""The stimulus keys of the conditioning designs: arcs in a band of the wall (a compound
cue, sim/arenas/compound.toml), the colours a phase shows (``phases.NAME.cues``), and
contexts (``[contexts.NAME]``: the floor's colour and a realigned spatial map)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from snn_rat.core.config import ConfigError
from snn_rat.perception.color import detect_colors
from snn_rat.worlds import Pose, make_world
from snn_rat.worlds.arena import WallArc
from snn_rat.worlds.spec import load_arena, load_robot

ENGINES = ["kinematic", "pybullet",
           pytest.param("mujoco", marks=pytest.mark.skipif(
               __import__("importlib").util.find_spec("mujoco") is None, reason="mujoco is not installed"))]
AHEAD = {"start": Pose(0.0, 0.0, 0.0), "bumpers": False}   # at the centre, facing the compound at 0 deg


@pytest.fixture(scope="module")
def robot():
    return load_robot("rat_bot")


def frame(engine, robot, arena, **options):
    world = make_world(engine, arena, *robot, parallel=False)
    try:
        obs, _ = world.reset(0, {**AHEAD, **options})
    finally:
        world.close()
    return obs


def fractions(obs, rows=slice(None)):
    found = detect_colors(obs.camera.image[rows], ("red", "blue", "green"), obs.camera.hfov_deg)
    return {c: b.fraction for c, b in found.items()}


@pytest.mark.parametrize("engine", ENGINES)
def test_each_element_of_the_compound_is_seen_alone_or_with_the_other(engine, robot):
    compound = load_arena("compound")
    seen = {key: fractions(frame(engine, robot, compound, **opts)) for key, opts in (
        ("red", {"cues": ["red"]}), ("blue", {"cues": ["blue"]}), ("both", {"cues": ["red", "blue"]}),
        ("unset", {}), ("none", {"cues": []}))}
    assert seen["red"]["red"] > 0 and seen["red"]["blue"] == 0
    assert seen["blue"]["blue"] > 0 and seen["blue"]["red"] == 0
    assert seen["both"]["red"] > 0 and seen["both"]["blue"] > 0
    assert seen["unset"] == seen["both"]
    assert seen["none"]["red"] == 0 and seen["none"]["blue"] == 0
    # an element looks the same alone as in the compound
    assert seen["red"]["red"] == pytest.approx(seen["both"]["red"], abs=0.01)
    assert seen["blue"]["blue"] == pytest.approx(seen["both"]["blue"], abs=0.01)
    # the lower band is about half of a full-height red arc at the same pose
    full = fractions(frame(engine, robot, load_arena("open_field")))["red"]
    assert 0.4 < seen["red"]["red"] / full < 0.6


@pytest.mark.parametrize("engine", ENGINES)
def test_bands_do_not_change_the_lidar(engine, robot):
    compound = load_arena("compound")
    plain = replace(compound, arcs=(WallArc("red", 0.0, 60.0),))
    for start in (Pose(0.0, 0.0, 0.0), Pose(0.3, -0.2, 2.0)):
        scans = [frame(engine, robot, a, start=start).lidar.ranges for a in (compound, plain)]
        assert np.array_equal(scans[0], scans[1])


@pytest.mark.parametrize("engine", ENGINES)
def test_a_contexts_floor_colour_is_seen_below_the_wall(engine, robot):
    arena = load_arena("compound")
    lower = slice(-8, None)   # the bottom rows of the frame look at the floor
    assert fractions(frame(engine, robot, arena), lower)["green"] == 0
    green = fractions(frame(engine, robot, arena, floor_color="green"), lower)["green"]
    assert green > 0.9
    # the next reset without the option has the arena's floor again (a world is reused across phases)
    world = make_world(engine, arena, *robot, parallel=False)
    try:
        world.reset(0, {**AHEAD, "floor_color": "green"})
        obs, _ = world.reset(0, AHEAD)
    finally:
        world.close()
    assert fractions(obs, lower)["green"] == 0


def test_bad_reset_options_are_refused(robot):
    world = make_world("kinematic", load_arena("compound"), *robot)
    with pytest.raises(ValueError, match="floor_color"):
        world.reset(0, {"floor_color": "mauve"})
    with pytest.raises(ValueError, match="cues"):
        world.reset(0, {"cues": "red"})


def test_arc_bands_are_checked_naming_the_file_and_key():
    with pytest.raises(ConfigError, match=r"compound.toml.*arena\.arcs\[1\]\.band .*shares bearings with arcs\[0\]"):
        load_arena("compound", ("arena.arcs[1].band=lower",))
    with pytest.raises(ConfigError, match=r"arena\.arcs\[1\]\.band"):
        load_arena("compound", ("arena.arcs[1].band=full",))
    with pytest.raises(ConfigError, match=r"arena\.arcs\[0\]\.band must be one of full, lower, upper"):
        load_arena("compound", ("arena.arcs[0].band=middle",))
    with pytest.raises(ConfigError, match=r"two_cues.toml.*arena\.arcs\[1\]\.band"):
        load_arena("two_cues", ("arena.arcs[1].center_deg=30",))  # two full arcs may not overlap
    load_arena("two_cues", ("arena.arcs[1].center_deg=60",))       # arcs that only touch may


def test_cues_and_contexts_are_checked_naming_the_key():
    from snn_rat.experiment import prepare

    def refused(*overrides):
        with pytest.raises(ConfigError) as err:
            prepare("spatial_memory", overrides)
        return err.value.key

    assert refused('phases.intact.cues=["green"]') == "phases.intact.cues[0]"
    assert refused('phases.intact.cues=["red", "red"]') == "phases.intact.cues"
    assert refused('phases.intact.context="B"') == "phases.intact.context"
    assert refused('phases.intact.context="B"', 'contexts.B.floor_colour="green"') == "contexts.B.floor_colour"
    assert refused('phases.intact.context="B"', 'contexts.B.floor_color="mauve"') == "contexts.B.floor_color"
    cfg = prepare("spatial_memory", ('phases.intact.context="B"', 'contexts.B.floor_color="green"',
                                     'phases.intact.cues=["blue"]')).cfg
    assert cfg.contexts["B"].map_rotation_deg == 0 and cfg.contexts["B"].map_shift_m == (0.0, 0.0)
    assert cfg.phases["intact"].cues == ("blue",)


def test_a_phase_gives_the_world_its_cues_and_its_contexts_floor():
    from snn_rat.tasks.closed_loop.config import ContextSpec, PhaseSpec
    from snn_rat.tasks.closed_loop.phases import world_options

    assert world_options(PhaseSpec(10.0)) == {"bumpers": True}
    opts = world_options(PhaseSpec(10.0, cues=("red",)), ContextSpec(floor_color="green"))
    assert opts == {"bumpers": True, "cues": ["red"], "floor_color": "green"}
    assert ContextSpec(floor_color="green").map_transform() is None   # the identity map: the pose as it is


def test_a_context_realigns_every_grid_input_and_remaps_the_place_fields():
    from snn_rat.interface.bindings import load_bindings
    from snn_rat.interface.encoder import Encoder, place_grid_inputs
    from snn_rat.model.circuit import load_circuit
    from snn_rat.tasks.closed_loop.config import ContextSpec

    circuit, bindings = load_circuit("spatial_memory"), load_bindings("spatial_memory")
    enc = Encoder.from_bindings(circuit, bindings)
    t = ContextSpec(map_rotation_deg=60.0, map_shift_m=(0.25, -0.1)).map_transform()
    p = (0.4, -0.3)
    a = math.radians(60.0)
    moved = (math.cos(a) * p[0] - math.sin(a) * p[1] + 0.25, math.sin(a) * p[0] + math.cos(a) * p[1] - 0.1)
    assert t.apply(p) == pytest.approx(moved)
    under = enc.rates(p, 0.0, {}, map_transform=t)
    there = enc.rates(moved, 0.0, {})
    here = enc.rates(p, 0.0, {})
    assert np.allclose(under[enc.grid_idx], there[enc.grid_idx], rtol=0, atol=1e-9)
    assert not np.allclose(under[enc.grid_idx], here[enc.grid_idx])
    weight = {(s.pre, s.post): s.weight for s in circuit.synapses}
    k, pre = next(iter(place_grid_inputs(circuit, bindings).items()))
    post = circuit.neurons[k].name

    def drive(rates):   # the place neuron's input: its grid inputs' rates through their weights
        return sum(weight[(g, post)] * rates[circuit.index(g)] for g in pre)

    assert abs(drive(under) - drive(here)) > 0.05 * max(abs(drive(here)), abs(drive(under)))


def test_a_phase_in_a_context_drives_the_grid_inputs_from_the_realigned_pose():
    from snn_rat.experiment import prepare
    from snn_rat.tasks.closed_loop import make_loop, run_phase

    p = prepare("spatial_memory", ("world=kinematic", 'phases.intact.context="B"', "contexts.B.map_rotation_deg=90",
                                   "contexts.B.map_shift_m=[0.2, 0.1]", 'contexts.B.floor_color="green"',
                                   'phases.intact.cues=["blue"]'))
    exp, name = p.cfg, "intact"
    phase = replace(exp.phases[name], duration_s=1.0, start="arena", weight="initial", lesion=())
    ctx = exp.contexts["B"]
    loop, files = make_loop(exp, 0, parallel=False, files=p.files)
    try:
        rec = run_phase(loop, files, name, phase, 0, context=ctx)
    finally:
        loop.close()
    tk = rec.ticks
    t = ctx.map_transform()
    enc = loop.encoder
    for k in (0, len(tk["t"]) - 1):
        xy = (tk["pose_x"][k], tk["pose_y"][k])
        assert np.allclose(tk["rates"][k][enc.grid_idx], enc.rates(t.apply(xy), 0.0, {})[enc.grid_idx], atol=1e-3)
        assert not np.allclose(tk["rates"][k][enc.grid_idx], enc.rates(xy, 0.0, {})[enc.grid_idx], atol=1e-3)
    assert np.all(tk["red_fraction"] == 0)   # cues = ["blue"]: the red arc is white in this phase
