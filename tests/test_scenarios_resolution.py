"""The one resolver (taichi_seg.scenarios.resolution): merge order, the plan and its record, and
errors that name the argument at fault in the library's words (the CLI puts its flags in)."""

import math

import pytest

from taichi_seg.cli.flags import cli_flags
from taichi_seg.errors import ConfigError
from taichi_seg.params import load_params
from taichi_seg.scenarios import RunPlan, resolve, shipped_scenarios

#: The keys of a plan's record (manifest "plan", part of the run identity's digest): fixed.
PLAN_KEYS = {"scenario", "variant", "config", "overrides", "seconds", "equilibration", "groups", "group_labels",
             "seeds", "arrangement", "start_x", "start_y", "fill", "spacing", "speed_rms", "snapshot_times",
             "snapshot_every", "sample_every"}


@pytest.mark.parametrize("name", shipped_scenarios())
def test_the_plan_keeps_the_params_it_checked_and_records_only_the_plan(name):
    plan = resolve(name, overrides={"drive.amplitude": 0.0173, "numerics.profile": "fast"})
    assert plan.params() is plan.resolved
    assert plan.params() == load_params(plan.config, plan.overrides)  # what a plan read back loads
    record = plan.to_dict()
    assert set(record) == PLAN_KEYS
    back = RunPlan.from_dict(record)
    assert back == plan and back.resolved is None and back.params() == plan.params()


def test_overrides_merge_scenario_then_variant_then_caller(tmp_path):
    (tmp_path / "mine.toml").write_text(
        'config = "c2"\n[spheres]\nn_smooth = 2\n[overrides]\n"drive.amplitude" = 0.02\n"drive.frequency" = 2.5\n'
        '[variants.strong]\noverrides = { "drive.amplitude" = 0.03 }\n')
    path = tmp_path / "mine.toml"
    assert resolve(path).params().drive.amplitude == 0.02
    assert resolve(path, variant="strong").params().drive.amplitude == 0.03
    plan = resolve(path, variant="strong", overrides={"drive.amplitude": 0.04})
    assert plan.overrides == {"drive.amplitude": 0.04, "drive.frequency": 2.5}
    assert (plan.params().drive.amplitude, plan.params().drive.frequency) == (0.04, 2.5)
    with pytest.raises(ConfigError, match="has no variant 'weak' \\(variants: strong\\)"):
        resolve(path, variant="weak")


def test_replicas_seeds_and_snapshot_times():
    light = resolve("c2-light", replicas=2, seed=3)
    assert light.seeds == tuple(range(3, 11))
    assert [g.n_smooth for g in light.groups] == [25, 25, 50, 50, 75, 75, 100, 100]  # group-major
    plan = resolve("c2", seconds=10, snapshot_times=[5, 1, 5, 20, 0])
    assert plan.snapshot_times == (0.0, 1.0, 5.0)  # sorted, once each, within the driven time
    counts, groups = resolve("c2", n_smooth=4, n_rough=1), resolve("c2", groups=[(4, 1)])
    assert counts.groups == groups.groups and len(counts.groups) == 4  # c2's 4 replicas each
    assert counts.group_labels == ({},) * 4  # no groups: no labels
    assert groups.group_labels == ({"n0": 5, "n_smooth": 4, "n_rough": 1},) * 4


#: (resolve's keywords, the argument named, the library's message, the message on the command line)
ERRORS = [
    ({"seconds": 0}, "seconds", "seconds must be a positive number (got 0)", "--seconds must be"),
    ({"seconds": math.inf}, "seconds", "seconds must be a positive number (got inf)", "--seconds must be"),
    ({"replicas": 0}, "replicas", "replicas must be a positive integer (got 0)", "--replicas must be"),
    ({"seed": -1}, "seed", "seed must be a non-negative integer (got -1)", "--seed must be"),
    ({"n_smooth": -1}, "n_smooth", "n_smooth must be a non-negative integer (got -1)", "--n-smooth must be"),
    ({"groups": [(1,)]}, "groups", "groups must be sphere counts (got (1,))", "--groups must be"),
    ({"sample_every": 0}, "sample_every", "sample_every must be positive", "--sample-every must be positive"),
    ({"snapshot_every": -1}, "snapshot_every", "snapshot_every must be a non-negative number of seconds (got -1)",
     "--snapshot-every must be"),
    ({"equilibration": math.nan}, "equilibration", "equilibration must be a non-negative number of seconds",
     "--equilibration must be"),
    ({"overrides": {"drive.amplitude": "a"}}, "overrides", "overrides: drive.amplitude must be a number (got 'a')",
     "--set: drive.amplitude must be a number (got 'a')"),
    ({"overrides": {"drive.amplitud": 1}}, "overrides", "overrides: unknown parameter 'drive.amplitud'",
     "--set: unknown parameter 'drive.amplitud'"),
]


@pytest.mark.parametrize("kwargs, argument, library, cli", ERRORS)
def test_errors_name_the_argument_and_the_cli_names_its_flag(kwargs, argument, library, cli):
    with pytest.raises(ConfigError) as info:
        resolve("c2", **kwargs)
    message = str(info.value)
    assert message.startswith(library) and info.value.argument == argument
    assert "--" not in message and "c2.toml" not in message  # no CLI flag, not the config file's fault

    @cli_flags()
    def command(args):
        resolve("c2", **kwargs)

    with pytest.raises(ConfigError) as info:
        command(None)
    assert str(info.value).startswith(cli)


def test_cli_flags_maps_an_argument_to_the_commands_own_option():
    @cli_flags(overrides="--fix")
    def calibrate(args):
        resolve("c2", overrides={"drive.amplitude": "a"})

    with pytest.raises(ConfigError, match="^--fix: drive.amplitude must be a number"):
        calibrate(None)

    @cli_flags()
    def other(args):
        raise ConfigError("scenario 'c9' is unknown")  # no argument: the message passes unchanged

    with pytest.raises(ConfigError, match="^scenario 'c9' is unknown$"):
        other(None)


def test_a_scenario_with_groups_takes_no_sphere_counts():
    with pytest.raises(ConfigError, match="scenario 'c2-light' has replica groups") as info:
        resolve("c2-light", n_smooth=3)
    assert "--" not in str(info.value)


def test_cost_and_fit_are_checked_before_a_plan_exists():
    with pytest.raises(ConfigError, match="time steps"):
        resolve("c2", seconds=1e12)
    with pytest.raises(ConfigError, match="replicas, past the limit"):
        resolve("c2", replicas=10**6)
    with pytest.raises(ConfigError, match="c2.toml: 6000 spheres do not fit in the start region"):
        resolve("c2", n_smooth=3000, n_rough=3000)
