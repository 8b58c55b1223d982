"""Scenario files (taichi_seg.scenarios.schema): the shipped ones load, a user file extends one,
and every malformed file is one ConfigError naming the file and the key."""

import pytest

from taichi_seg.errors import ConfigError
from taichi_seg.params import config_path
from taichi_seg.scenarios import list_scenarios, load_scenario, resolve, scenario_from_dict, shipped_scenarios


def test_shipped_scenarios_load():
    assert {"c1", "c2", "c2-light"} <= set(shipped_scenarios())
    c1, c2, light = (load_scenario(n) for n in ("c1", "c2", "c2-light"))
    assert (c1.n_smooth, c1.n_rough, c1.arrangement, c1.seconds) == (1000, 1000, "segregated", 960.0)
    assert c1.snapshot_times == (60.0, 360.0, 960.0)
    assert (c2.n_smooth, c2.n_rough, c2.arrangement, c2.replicas, c2.seconds) == (50, 50, "mixed", 4, 600.0)
    assert set(c2.variants) == {"no-sliding", "no-rolling-friction"}
    assert c2.variants["no-sliding"].overrides == {"substrate.sliding": False}
    assert [g.n_smooth for g in light.groups] == [25, 50, 75, 100]
    assert all(g.n_rough == 0 for g in light.groups)
    assert light.config == "c2" and light.variants.keys() == c2.variants.keys()  # inherited via extends
    names = [n for n, _, _ in list_scenarios()]
    assert names == shipped_scenarios()


def test_user_scenario_file(tmp_path):
    (tmp_path / "mine.toml").write_text(
        'extends = "c2"\ndescription = "mine"\nseconds = 5.0\n[spheres]\nn_smooth = 7\nn_rough = 3\n'
        '[overrides]\n"drive.amplitude" = 0.02\n[variants.wet]\ndescription = "e lower"\n'
        'overrides = { "contact.restitution" = 0.5 }\n')
    sc = load_scenario(tmp_path / "mine.toml")
    assert (sc.name, sc.seconds, sc.n_smooth, sc.n_rough) == ("mine", 5.0, 7, 3)
    plan = resolve(sc, variant="wet", overrides={"drive.frequency": 2.0})
    p = plan.params()
    assert (p.drive.amplitude, p.contact.restitution, p.drive.frequency, p.hill.height) == (0.02, 0.5, 2.0, 0.0022)
    (tmp_path / "bad.toml").write_text('config = "c2"\nsecnds = 5\n')
    with pytest.raises(ConfigError, match="unknown key 'secnds'"):
        load_scenario(tmp_path / "bad.toml")
    with pytest.raises(ConfigError, match="no such file"):
        load_scenario(tmp_path / "missing.toml")


GOOD = {"config": "c2", "spheres": {"n_smooth": 2, "n_rough": 2}}


@pytest.mark.parametrize("change, match", [
    ({"secnds": 5}, "mine.toml: unknown key 'secnds'"),
    ({"spheres": {"n_smooth": 2, "colour": 1}}, "unknown key 'spheres.colour'"),
    ({"start": 3}, r"\[start\] must be a table"),
    ({"config": ""}, "config must name a parameter config"),
    ({"snapshot_times": [1.0, -2.0]}, "snapshot_times must be a list of non-negative seconds"),
    ({"spheres": {"arrangement": "stripes"}}, "spheres.arrangement must be one of segregated, mixed"),
    ({"start": {"fill": "hexagonal"}}, "start.fill must be one of random, compact, disordered"),
    ({"overrides": 1}, r"\[overrides\] must be a table"),
    ({"variants": {"wet": {"overrides": {}, "colour": 1}}}, "variants.wet must hold only"),
    ({"variants": {"wet": {"overrides": 2}}}, "variants.wet.overrides must be a table"),
    ({"groups": {"n_smooth": 1}}, r"groups must be an array of tables"),
    ({"groups": [{"n_smooth": 1, "size": 2}]}, r"groups\[0\] may hold only"),
    ({"groups": [{"n_smooth": -1}]}, "n_smooth must be an integer >= 0"),
    ({"seconds": 0}, "seconds must be positive"),
    ({"replicas": 0}, "replicas must be an integer >= 1"),
    ({"sample_every": "1"}, "sample_every must be a number"),
    ({"start": {"x": [0.5, 0.2]}}, r"start.x must be \[lo, hi\]"),
    ({"start": {"spacing": 1.005}}, r"start.spacing must be >= 1.01"),
])
def test_a_malformed_scenario_is_one_line_naming_the_file_and_key(change, match):
    with pytest.raises(ConfigError, match=match) as info:
        scenario_from_dict({**GOOD, **change}, name="mine", source="mine.toml")
    assert str(info.value).startswith("mine.toml: ") and "\n" not in str(info.value)


def test_defaults_of_a_minimal_scenario():
    sc = scenario_from_dict(GOOD, name="mine")
    assert (sc.seconds, sc.replicas, sc.equilibration, sc.sample_every, sc.snapshot_every) == (60.0, 1, 1.5, 1.0, 0.0)
    assert (sc.arrangement, sc.fill, sc.start_x, sc.start_y, sc.spacing, sc.speed_rms) == \
        ("mixed", "random", (0.0, 1.0), (0.0, 1.0), 1.05, 0.25)
    assert sc.groups == () and sc.variants == {} and sc.source == "<dict>"


def test_groups_take_the_scenario_counts_where_they_give_none():
    sc = scenario_from_dict({**GOOD, "groups": [{"n_smooth": 5}, {"n_rough": 7}]}, name="g")
    assert [(g.n_smooth, g.n_rough) for g in sc.groups] == [(5, 2), (2, 7)]
    assert sc.groups[0].label == {"n0": 7, "n_smooth": 5, "n_rough": 2}


def test_nested_and_dotted_overrides_are_the_same(tmp_path):
    (tmp_path / "a.toml").write_text('config = "c2"\n[overrides.drive]\namplitude = 0.02\n')
    (tmp_path / "b.toml").write_text('config = "c2"\n[overrides]\n"drive.amplitude" = 0.02\n')
    assert load_scenario(tmp_path / "a.toml").overrides == load_scenario(tmp_path / "b.toml").overrides \
        == {"drive.amplitude": 0.02}


def test_extends_cycles_and_unknown_names(tmp_path):
    (tmp_path / "a.toml").write_text('extends = "b.toml"\nconfig = "c2"\n')
    (tmp_path / "b.toml").write_text('extends = "a.toml"\n')
    with pytest.raises(ConfigError, match="'extends' forms a cycle"):
        load_scenario(tmp_path / "a.toml")
    (tmp_path / "c.toml").write_text("extends = 3\n")
    with pytest.raises(ConfigError, match="extends must be a scenario name or path"):
        load_scenario(tmp_path / "c.toml")
    with pytest.raises(ConfigError, match="unknown scenario 'c9'"):
        load_scenario("c9")


def test_a_relative_config_is_relative_to_the_file_that_names_it(tmp_path):
    sub = tmp_path / "sub"
    sub.mkdir()
    (tmp_path / "cfg.toml").write_text(config_path("c2").read_text())
    (sub / "mine.toml").write_text('config = "../cfg.toml"\n[spheres]\nn_smooth = 1\n')
    sc = load_scenario(sub / "mine.toml")
    assert sc.config == str((tmp_path / "cfg.toml").resolve())
    assert resolve(sc).params().drive.amplitude == 0.018
