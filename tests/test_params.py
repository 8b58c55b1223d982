"""Configuration: shipped configs, derived quantities (MODEL.md 4.1, 7, 8) and clear errors."""

import math

import pytest

import taichi_seg as ts
from taichi_seg.params import parse_override


def test_shipped_configs_carry_the_papers_values():
    c1, c2 = ts.load_params("c1"), ts.load_params("c2")
    assert c1.drive.gamma == pytest.approx(0.1299, abs=1e-4)  # EPL: Gamma = 0.130
    assert (c1.smooth.mu_s, c1.smooth.mu_k, c1.smooth.mu_r) == (0.33, 0.10, 1.9e-3)
    assert (c1.rough.mu_s, c1.rough.mu_k, c1.rough.mu_r) == (0.41, 0.12, 4.2e-3)
    assert c1.hill.height == 0.0 and c2.hill.height == 0.0022
    assert c2.left_slope == pytest.approx(0.01532, abs=1e-5)


def test_derived_contact_quantities_match_model_section_8():
    p = ts.load_params("c1")
    assert p.spheres.mass == pytest.approx(2.730e-4, rel=1e-3)
    assert p.stiffness == 6613.0 and p.contact.stiffness == "profile"   # the reference profile: 1e4 m g / d
    assert p.stiffness == pytest.approx(1e4 * p.spheres.mass * 9.81 / p.spheres.diameter, rel=1e-3)
    assert p.gamma_n == pytest.approx(467.0, rel=2e-3)  # MODEL.md 8: 467 1/s
    assert p.collision_time == pytest.approx(0.452e-3, rel=2e-3)
    assert p.dt == pytest.approx(p.collision_time / 50)
    # e = exp(-gamma t_c / 2) (MODEL.md 4.1)
    assert math.exp(-p.gamma_n * p.collision_time / 2) == pytest.approx(0.90, rel=1e-12)
    assert p.substrate.rolling_force_factor == 1.4


def test_unknown_key_names_the_key_and_the_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[drive]\namplitude = 0.01\nfrequncy = 1.3\n")
    with pytest.raises(ts.ConfigError, match=r"bad\.toml.*drive\.frequncy"):
        ts.load_params(path)


def test_negative_friction_is_rejected(tmp_path):
    path = tmp_path / "neg.toml"
    path.write_text("[species.rough]\nmu_k = -0.1\n")
    with pytest.raises(ts.ConfigError, match=r"neg\.toml.*species\.rough\.mu_k.*non-negative"):
        ts.load_params(path)


@pytest.mark.parametrize("override,match", [
    ({"drive.amplitude": "big"}, "drive.amplitude must be a number"),
    ({"substrate.sliding": 1}, "substrate.sliding must be true or false"),
    ({"substrate.rolling_friction": "torque"}, "rolling_friction"),
    ({"contact.restitution": 1.5}, r"restitution.*\(0, 1\]"),
    ({"numerics.precision": "f16"}, "precision"),
    ({"box.lenght": 1.0}, "unknown parameter 'box.lenght'"),
])
def test_bad_overrides(override, match):
    with pytest.raises(ts.ConfigError, match=match):
        ts.load_params("c2", override)


def test_unknown_config_name_and_bad_toml(tmp_path):
    with pytest.raises(ts.ConfigError, match="unknown config 'c9'"):
        ts.load_params("c9")
    path = tmp_path / "broken.toml"
    path.write_text("[drive\n")
    with pytest.raises(ts.ConfigError, match="invalid TOML"):
        ts.load_params(path)


def test_overrides_from_the_command_line_and_round_trip():
    assert parse_override("drive.amplitude=0.02") == ("drive.amplitude", 0.02)
    assert parse_override("substrate.sliding=false") == ("substrate.sliding", False)
    assert parse_override("substrate.rolling_friction=force") == ("substrate.rolling_friction", "force")
    p = ts.load_params("c2", {"species.rough.mu_r": 5e-3})
    again = ts.params.params_from_dict(p.to_dict())
    assert again.to_dict() == p.to_dict()
    with pytest.raises(ts.ConfigError, match="key=value"):
        parse_override("drive.amplitude")


def test_importing_the_package_does_not_start_taichi():
    import subprocess
    import sys

    code = "import sys, taichi_seg; taichi_seg.load_params('c1'); print('taichi' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
