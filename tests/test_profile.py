"""Numerics profiles (issue 13 item 2): resolution of k and dt, precedence, CLI, manifests.

"reference" is today's numerics (k = 1e4 m g/d = 6613 N/m, dt = t_c/50); "fast" keeps k and takes
dt = t_c/20 (MODEL.md §7.1, the convergence study's choice). An explicit contact.stiffness or
numerics.dt wins over the profile.
"""

import json
import math

import pytest

import taichi_seg as ts
from taichi_seg.errors import ConfigError
from taichi_seg.params import PROFILES, Params, profile_overrides


def _mgd(p):
    return p.spheres.mass * 9.81 / p.spheres.diameter


@pytest.mark.parametrize("config", ["c1", "c2"])
def test_reference_profile_is_todays_numerics_to_the_bit(config):
    p = ts.load_params(config)
    assert p.numerics.profile == "reference" and not p.profile.provisional
    assert p.stiffness == 6613.0                      # what the configs said before profiles existed
    old = p.with_overrides({"contact.stiffness": 6613.0})
    assert p.dt == old.dt and p.collision_time == old.collision_time and p.gamma_n == old.gamma_n
    assert p.dt == pytest.approx(9.03e-6, rel=1e-3)
    assert Params().stiffness == 6613.0 and Params().dt == p.dt   # the dataclass defaults agree


def test_fast_profile_resolves_k_and_dt():
    ref = ts.load_params("c2")
    fast = ts.load_params("c2", {"numerics.profile": "fast"})
    assert not fast.profile.provisional and "convergence study" in fast.profile.note
    assert fast.stiffness == ref.stiffness == 6613.0   # the same contacts: the study found k matters for C1
    assert fast.dt == pytest.approx(fast.collision_time / 20, rel=1e-12)
    assert fast.collision_time == ref.collision_time and fast.gamma_n == ref.gamma_n
    assert fast.dt == pytest.approx(2.5 * ref.dt, rel=1e-12)   # 20 instead of 50 steps per collision
    soft = ts.load_params("c2", {"contact.stiffness": 1983.9, "numerics.profile": "fast"})   # 3e3 m g/d
    assert soft.dt == pytest.approx(soft.collision_time / 20, rel=1e-12)   # dt "auto" follows the k in force
    # restitution is kept: gamma_N follows k
    assert math.exp(-fast.gamma_n * fast.collision_time / 2) == pytest.approx(0.90, rel=1e-12)


def test_explicit_stiffness_and_dt_win_over_the_profile():
    p = ts.load_params("c2", {"numerics.profile": "fast", "contact.stiffness": 5000.0})
    assert p.stiffness == 5000.0                       # explicit k wins
    assert p.dt == pytest.approx(p.collision_time / 20)   # dt "auto" still follows the profile's divisor
    q = ts.load_params("c2", {"numerics.profile": "fast", "numerics.dt": 1e-5})
    assert q.dt == 1e-5 and q.stiffness == 6613.0
    rec = p.numerics_record()
    assert rec["stiffness_from"] == "contact.stiffness" and rec["dt_from"] == "profile"
    assert q.numerics_record()["dt_from"] == "numerics.dt"


def test_explicit_stiffness_in_a_config_file_wins(tmp_path):
    # a full parameter file (a file must set every parameter) with its own k and the fast profile
    from taichi_seg.params import config_path

    text = config_path("c2").read_text().replace('stiffness = "profile"', "stiffness = 3000.0")
    text = text.replace('profile = "reference"', 'profile = "fast"')
    toml = tmp_path / "mine.toml"
    toml.write_text(text)
    p = ts.load_params(toml)
    assert p.stiffness == 3000.0 and p.numerics.profile == "fast"


def test_bad_profile_names_fail_with_the_key():
    with pytest.raises(ConfigError, match="numerics.profile"):
        ts.load_params("c2", {"numerics.profile": "turbo"})
    with pytest.raises(ConfigError, match="contact.stiffness"):
        ts.load_params("c2", {"contact.stiffness": "soft"})
    with pytest.raises(ConfigError, match="unknown numerics profile"):
        profile_overrides("turbo")
    assert profile_overrides(None) == {} and profile_overrides("fast") == {"numerics.profile": "fast"}
    assert set(PROFILES) == {"reference", "fast"}


def test_profile_round_trips_through_to_dict():
    p = ts.load_params("c1", {"numerics.profile": "fast"})
    q = ts.params.params_from_dict(json.loads(json.dumps(p.to_dict())))
    assert q.stiffness == p.stiffness and q.dt == p.dt and q.numerics.profile == "fast"


def _parser():
    from taichi_seg.cli import build_parser

    return build_parser()


@pytest.mark.parametrize("argv", [
    ["run", "c2", "--profile", "fast"],
    ["sweep", "c2", "--grid", "drive.gamma=0.1:0.12:2", "--profile", "fast"],
    ["calibrate", "c2", "--profile", "fast"],
    ["reproduce", "--tiny", "--profile", "fast"],
])
def test_commands_accept_profile(argv):
    args = _parser().parse_args(argv)
    assert args.profile == "fast"
    with pytest.raises(SystemExit):
        _parser().parse_args(argv[:-1] + ["turbo"])


def test_run_command_passes_the_profile(monkeypatch, tmp_path):
    import taichi_seg.recording as rec

    seen = {}
    monkeypatch.setattr(rec, "run_scenario", lambda scenario, **kw: seen.update(kw) or tmp_path)
    args = _parser().parse_args(["run", "c2", "--profile", "fast", "--set", "drive.amplitude=0.02"])
    assert args.func(args) == 0
    assert seen["overrides"] == {"drive.amplitude": 0.02, "numerics.profile": "fast"}


def test_reproduce_passes_the_profile_to_every_run(tmp_path):
    from taichi_seg.sweep.reproduce import PLANS, Speed, reproduce
    from test_analysis_run import fake_runner

    calls = []
    text = reproduce(tmp_path / "rep", size="tiny", runner=fake_runner(True, calls), profile="fast",
                     speed=Speed({"c1": 1e6, "c2": 1e6}), log=lambda m: None, formats=("png",)).read_text()
    assert len(calls) == len(PLANS["tiny"])
    assert all(c[2]["overrides"]["numerics.profile"] == "fast" for c in calls)
    assert "Numerics profile: `fast`" in text


def test_manifest_records_profile_and_resolved_k_and_dt():
    from taichi_seg.recording import _manifest
    from taichi_seg.scenarios import resolve

    for profile, k in (("reference", 6613.0), ("fast", 6613.0)):
        plan = resolve("c2", replicas=1, overrides={"numerics.profile": profile})
        params = plan.params()
        m = json.loads(json.dumps(_manifest(plan, params, "cpu", None, None)))
        assert m["numerics_profile"] == profile and m["stiffness"] == k and m["dt"] == params.dt
        assert m["numerics"]["profile"] == profile and m["numerics"]["stiffness"] == k
        assert m["numerics"]["steps_per_collision"] == pytest.approx(50 if profile == "reference" else 20)
        assert m["params"]["numerics"]["profile"] == profile


def test_sweep_pins_the_profiles_dt():
    from taichi_seg.sweep.core import SweepSpec, plan_sweep
    from taichi_seg.sweep.grid import parse_axis

    axes = (parse_axis("drive.gamma=0.1:0.12:2"),)
    ref = plan_sweep(SweepSpec("c2", axes=axes, seconds=10.0))
    fast = plan_sweep(SweepSpec("c2", axes=axes, seconds=10.0, overrides={"numerics.profile": "fast"}))
    assert fast.common["numerics.dt"] == pytest.approx(ts.load_params("c2", {"numerics.profile": "fast"}).dt)
    assert ref.common["numerics.dt"] == pytest.approx(ts.load_params("c2").dt)
    assert fast.params[0].stiffness == 6613.0
