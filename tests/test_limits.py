"""Cost limits (taichi_seg/limits.py): a run's cost estimated from its inputs alone, the soft limits
that ``force=True`` (the CLI's --force) lifts and the hard ones it does not, each refused with one line
before anything is built.

The unit tests call :func:`estimate` and :func:`check` on the shipped C2 parameters (no Taichi);
the last ones go through ``resolve`` and the ``run`` and ``sweep`` commands.
"""

import pytest

from taichi_seg import cli, limits
from taichi_seg.cli.flags import lift_in_flags
from taichi_seg.errors import ConfigError
from taichi_seg.params import load_params
from cli_helpers import one_line as _one_line

GIB = 1 << 30


@pytest.fixture
def c2():
    return load_params("c2")


def _cost(params, **kw):
    args = dict(replicas=4.0, n_slots=100.0, seconds=10.0, equilibration=1.0, sample_every=1.0,
                snapshot_every=0.0)
    return limits.estimate(params, **{**args, **kw})


def test_estimate_counts_steps_from_the_inputs(c2):
    cost = _cost(c2)
    assert cost.dt == c2.dt
    assert cost.steps == pytest.approx(11.0 / c2.dt)  # equilibration + driven
    assert cost.sphere_steps == pytest.approx(cost.steps * 4 * 100)
    assert cost.replicas == 4.0
    assert cost.memory > limits.engine_bytes(c2, 4, 100) > 0
    # the records held in memory grow with the samples and the snapshots
    assert _cost(c2, sample_every=0.01).memory > cost.memory
    assert _cost(c2, snapshot_every=0.1).memory > cost.memory
    assert _cost(c2, replicas=8.0).memory > cost.memory


@pytest.fixture
def ram(monkeypatch):
    """This machine has 16 GiB, whatever it really has."""
    monkeypatch.setattr(limits, "physical_memory", lambda: 16 * GIB)


def test_a_cheap_run_passes(c2, ram):
    limits.check(_cost(c2), c2)


@pytest.mark.parametrize("change, needle", [
    (dict(replicas=limits.MAX_REPLICAS + 1.0), "replicas"),
    (dict(steps=limits.MAX_STEPS * 2), "time steps"),
    (dict(sphere_steps=limits.MAX_SPHERE_STEPS * 2), "sphere-steps"),
    (dict(memory=0.75 * 16 * GIB), "50% of this machine's 16 GiB"),
])
def test_a_soft_limit_is_one_line_that_force_lifts(c2, ram, change, needle):
    cost = limits.Cost(**{**_cost(c2).__dict__, **change})
    with pytest.raises(ConfigError, match="pass force=True") as info:  # the argument, not the CLI's flag
        limits.check(cost, c2)
    assert needle in str(info.value) and "\n" not in str(info.value) and "--" not in str(info.value)
    assert info.value.lifted_by == "force" and "pass --force" in lift_in_flags(info.value)
    limits.check(cost, c2, force=True)


def test_estimate_and_check_is_estimate_then_check(c2, ram):
    """The resolver's one call: the same cost as :func:`estimate`, refused as :func:`check`
    refuses it, with the driven seconds in the message and ``force`` passed on."""
    args = dict(replicas=4.0, n_slots=100.0, seconds=10.0, equilibration=1.0, sample_every=1.0, snapshot_every=0.0)
    assert limits.estimate_and_check(c2, **args) == _cost(c2)
    long = {**args, "seconds": 1e12}
    with pytest.raises(ConfigError, match="1e[+]12 s driven"):
        limits.estimate_and_check(c2, **long)
    with pytest.raises(ConfigError, match="cannot run here"):  # force lifts the step limit, not the memory
        limits.estimate_and_check(c2, force=True, **long)


def test_more_memory_than_the_machine_has_is_refused_even_with_force(c2, ram):
    cost = limits.Cost(**{**_cost(c2).__dict__, "memory": 17 * GIB})
    with pytest.raises(ConfigError, match="cannot run here"):
        limits.check(cost, c2, force=True)


def test_counts_are_checked_before_memory(c2, ram):
    """``--seconds 1e12`` is "too many time steps", though its records would not fit either."""
    cost = limits.Cost(**{**_cost(c2).__dict__, "steps": 1e15, "memory": 1e3 * GIB})
    with pytest.raises(ConfigError, match="time steps"):
        limits.check(cost, c2, seconds=1e12)


def test_the_step_limit_says_where_dt_came_from(c2, ram):
    cost = limits.Cost(**{**_cost(c2).__dict__, "steps": 1e15})
    with pytest.raises(ConfigError, match="collision_time / 50"):
        limits.check(cost, c2)
    pinned = load_params("c2", {"numerics.dt": 1e-5})
    with pytest.raises(ConfigError, match="numerics.dt = 1e-05 s"):
        limits.check(limits.Cost(**{**_cost(pinned).__dict__, "steps": 1e15}), pinned)


def test_engine_fields_past_2_to_the_31_are_refused(c2, ram):
    limits.check_engine(c2, 4, 100)
    n = limits.MAX_FIELD_ELEMENTS // c2.numerics.neighbour_capacity + 1  # Verlet lists of one replica
    with pytest.raises(ConfigError, match=r"Verlet lists .* past Taichi's limit of 2\^31"):
        limits.check_engine(c2, 1, n)
    huge_cells = load_params("c2", {"numerics.cell_capacity": 10**9})
    with pytest.raises(ConfigError, match="cell list"):
        limits.check_engine(huge_cells, 4, 100)


def test_physical_memory_falls_back_to_16_gib(monkeypatch):
    assert limits.physical_memory() > 0

    def no_sysconf(name):
        raise ValueError(name)

    monkeypatch.setattr(limits.os, "sysconf", no_sysconf)
    assert limits.physical_memory() == 16 * GIB




@pytest.fixture
def main():
    return cli.main


# ---- through resolve and the commands (issue 11, item 8) -------------------------------------------
@pytest.mark.parametrize("args, needle", [
    (["--seconds", "1e12"], "time steps"),
    (["--replicas", "1000000000"], "replicas"),
    (["--set", "contact.stiffness=1e30"], "contact.stiffness"),
    (["--set", "numerics.cell_capacity=200000000"], "memory"),
    (["--set", "box.length=2873000"], "memory"),
])
def test_runs_past_the_limits_are_refused_at_once(main, capsys, tmp_path, args, needle):
    _one_line(main, ["run", "c2", *args, "--out", str(tmp_path / "run"), "--quiet"], capsys, needle)
    assert list(tmp_path.iterdir()) == []


def test_the_command_words_the_force_hint_as_its_flag(main, capsys, tmp_path):
    """The library says ``pass force=True``; ``run`` says ``pass --force`` (cli.flags)."""
    _one_line(main, ["run", "c2", "--seconds", "1e12", "--out", str(tmp_path / "run"), "--quiet"], capsys,
              "pass --force to run it anyway")


def test_force_goes_past_a_soft_limit_only():
    from taichi_seg.scenarios import resolve

    with pytest.raises(ConfigError, match="pass force=True"):
        resolve("c2", overrides={"contact.stiffness": 1e14})  # dt 7e-11 s: 1e13 steps
    resolve("c2", overrides={"contact.stiffness": 1e14}, force=True)  # steps are a soft limit
    with pytest.raises(ConfigError, match="cannot run here"):  # more memory than the machine has
        resolve("c2", overrides={"numerics.cell_capacity": 200_000_000}, force=True)


def test_sweeps_past_the_limits_are_refused(main, capsys, tmp_path, monkeypatch):
    monkeypatch.setattr(cli, "GROUPS", (cli.sweep,))
    out = tmp_path / "sw"
    _one_line(main, ["sweep", "c2", "--grid", "drive.amplitude=0.01:0.03:1000000000", "--out", str(out)],
              capsys, "per axis")
    _one_line(main, ["sweep", "c2", "--grid", "drive.amplitude=0.01:0.03:1000", "--grid",
                     "hill.height=0.001:0.003:1000", "--out", str(out)], capsys, "points", "--force")
    _one_line(main, ["sweep", "c2", "--grid", "drive.gamma=0.13", "--arch", "tpu", "--out", str(out)],
              capsys, "unknown arch")
    assert not out.exists()


@pytest.mark.parametrize("argv, needle", [
    (["threshold", "c2", "--seconds", "1e9"], "time steps"),  # its schedule alone would fill the RAM
    (["threshold", "c2", "--starts", "100000000"], "replicas"),
    # stage 2's cost is refused before stage 1 runs, not after it
    (["calibrate", "c2", "--seconds", "1e7", "--coarse-seconds", "10"], "time steps (1e+07 s driven"),
])
def test_threshold_and_calibrate_are_refused_before_they_build(main, capsys, tmp_path, monkeypatch, argv, needle):
    """The other commands that take a duration check the same limits, at once and with ``--force``
    their own flag (each has one)."""
    monkeypatch.setattr(cli, "GROUPS", (cli.sweep,))
    out = tmp_path / "out"
    _one_line(main, [*argv, *(["--out", str(out)] if argv[0] == "calibrate" else [])], capsys, needle,
              "pass --force")
    assert not out.exists()
    assert cli.build_parser().parse_args([*argv, "--force"]).force  # the flag the hint names exists
