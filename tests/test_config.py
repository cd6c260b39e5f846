"""Strict config loading: every bad value fails with its file and dotted key."""

import pytest

from snn_rat.core.config import ConfigError, apply_overrides
from snn_rat.worlds.spec import load_arena, load_robot

BAD_ARENA_VALUES = [
    ("arena.bumpers[0].height_m=-0.01", "arena.bumpers[0].height_m", "must be > 0"),
    ("arena.bumpers[0].distance_m=1.25", "arena.bumpers[0]", "outside the arena"),
    ("arena.no_such_key=1", "arena.no_such_key", "not a known key"),
    ("arena.arcs[0].width_deg=400", "arena.arcs[0].width_deg", "(0, 360]"),
    ("arena.radius_m=-1", "arena.radius_m", "must be > 0"),
    ("arena.wall_height_m=0.1", "arena.wall_height_m", ">= 0.3"),
    ("arena.segments=12", "arena.segments", ">= 48"),
    ("arena.arcs[0].color=purple", "arena.arcs[0].color", "must be one of"),
    ("arena.bumpers[0].count=1.5", "arena.bumpers[0].count", "must be an integer"),
    ("arena.bumpers[3].height_m=0.02", "arena.bumpers[3].height_m", "past the end"),
]


@pytest.mark.parametrize("override,key,words", BAD_ARENA_VALUES)
def test_bad_arena_override_names_file_and_key(override, key, words):
    with pytest.raises(ConfigError) as err:
        load_arena("open_field", [override])
    msg = str(err.value)
    assert "open_field.toml" in msg
    assert key in msg
    assert words in msg
    assert err.value.key == key


def test_bad_value_in_a_file_names_that_file(tmp_path):
    bad = tmp_path / "my_arena.toml"
    bad.write_text('radius_m = 1.3\n[[bumpers]]\nheight_m = -0.02\n')
    with pytest.raises(ConfigError) as err:
        load_arena(bad)
    assert str(bad) in str(err.value)
    assert "arena.bumpers[0].height_m must be > 0" in str(err.value)


def test_unknown_nested_key_in_file(tmp_path):
    bad = tmp_path / "a.toml"
    bad.write_text('[start]\nx_m = 0.0\nheading = 3\n')
    with pytest.raises(ConfigError, match=r"arena\.start\.heading is not a known key"):
        load_arena(bad)


def test_toml_syntax_error_names_file(tmp_path):
    bad = tmp_path / "broken.toml"
    bad.write_text("radius_m = = 2\n")
    with pytest.raises(ConfigError, match="broken.toml.*not valid TOML"):
        load_arena(bad)


def test_missing_file_lists_bundled_names():
    with pytest.raises(ConfigError, match="open_field"):
        load_arena("no_such_arena")


def test_overrides_change_values_and_leave_defaults():
    a = load_arena("open_field", ["arena.radius_m=1.5", "arena.bumpers_enabled=false",
                                  "arena.arcs[0].center_deg=90", "robot.cruise_speed_m_s=0.1"])
    assert a.radius_m == 1.5 and a.bumpers_enabled is False and a.arcs[0].center_deg == 90.0
    assert load_arena("open_field").radius_m == 1.3


def test_apply_overrides_does_not_mutate_input():
    raw = {"a": {"b": 1}}
    out = apply_overrides(raw, ["x.a.b=2"], "x", "f.toml")
    assert raw == {"a": {"b": 1}} and out == {"a": {"b": 2}}


def test_override_without_equals_sign():
    with pytest.raises(ConfigError, match="KEY=VALUE"):
        load_arena("open_field", ["arena.radius_m"])


def test_robot_time_steps_must_be_whole_multiples():
    with pytest.raises(ConfigError, match=r"robot\.physics\.control_period_s must be a whole number"):
        load_robot("rat_bot", ["robot.physics.control_period_s=0.0525"])
    with pytest.raises(ConfigError, match=r"robot\.lidar\.period_s"):
        load_robot("rat_bot", ["robot.lidar.period_s=0.075"])


def test_negative_noise_rejected():
    with pytest.raises(ConfigError, match=r"robot\.lidar\.noise_std_m must be >= 0"):
        load_robot("rat_bot", ["robot.lidar.noise_std_m=-0.1"])


def test_segment_colors_paint_the_arc():
    a = load_arena("open_field")
    colors = a.segment_colors()
    assert len(colors) == 72
    assert colors.count("red") == 12  # 60 deg of 360 in 5 deg segments
    assert colors[0] == "red" and colors[-1] == "red" and colors[36] == "white"


def test_extra_arcs_for_discrimination():
    a = load_arena("open_field", ['arena.arcs=[{color="red", center_deg=0, width_deg=60}, '
                                  '{color="blue", center_deg=180, width_deg=40}]'])
    assert a.segment_colors().count("blue") == 8


def test_the_setup_hash_leaves_out_the_seed_and_nothing_else():
    """Runs of one set-up on two seeds (the run's or the file's) share a setup hash and
    differ in their config hash; another phase length, or another circuit, is another
    set-up."""
    from snn_rat.experiment import config_hash, prepare, setup_hash

    p = prepare("conditioning_acquisition", ("circuit=conditioning_error",))
    assert setup_hash(p.cfg, p.files) == setup_hash(prepare("conditioning_acquisition", (
        "circuit=conditioning_error", "seed=7")).cfg, p.files)
    assert config_hash(p.cfg, p.files, 0) != config_hash(p.cfg, p.files, 1)
    other = prepare("conditioning_acquisition", ("circuit=conditioning_error", "phases.test.duration_s=60"))
    assert setup_hash(other.cfg, other.files) != setup_hash(p.cfg, p.files)
    oja = prepare("conditioning_acquisition", ("circuit=conditioning",))
    assert setup_hash(oja.cfg, oja.files) != setup_hash(p.cfg, p.files)
