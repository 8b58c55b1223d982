"""LAMMPS as referee: the parameter mapping, and single- and two-sphere cases in both codes.

The mapping tests always run. The comparisons need ``lmp`` (Debian's lammps package; CI installs it
with benchmarks/lammps/install.sh) and are skipped with that reason otherwise. Tolerances are each
row's own (taichi_seg/interop/crosscheck.py), stated and justified there.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from taichi_seg.interop import crosscheck as C
from taichi_seg.interop import lammps as L
from taichi_seg.params import GRAVITY, load_params

needs_lmp = pytest.mark.skipif(L.lammps_executable() is None,
                               reason="LAMMPS (lmp) not installed: run benchmarks/lammps/install.sh")


def test_mapping_of_c1():
    p = load_params("c1")
    mp = L.mapping(p)
    m = p.spheres.mass
    # damping mass_velocity multiplies its coefficient by the reduced mass: eta_n0 is gamma_N in 1/s
    assert mp.gamma_pair == pytest.approx(p.gamma_n)
    w0 = math.sqrt(mp.k_pair / (m / 2))
    e = math.exp(-mp.gamma_pair * math.pi / math.sqrt(w0**2 - mp.gamma_pair**2 / 4) / 2)
    assert e == pytest.approx(p.contact.restitution, rel=1e-12)
    # walls: m_eff = m and k_w = 2k give the pairs' restitution
    w0w = math.sqrt(mp.k_wall / m)
    ew = math.exp(-mp.gamma_wall * math.pi / math.sqrt(w0w**2 - mp.gamma_wall**2 / 4) / 2)
    assert ew == pytest.approx(p.contact.restitution, rel=1e-12)
    assert mp.nu_pair == {(1, 1): 0.10, (1, 2): pytest.approx(0.11), (2, 2): 0.12}
    assert mp.mu_floor == (0.10, 0.12) and mp.nu_wall == (0.10, 0.12)
    # default deceleration convention: rolling sds gets (7/5) mu_r; force convention mu_r itself
    assert mp.mu_roll == pytest.approx((1.4 * 1.9e-3, 1.4 * 4.2e-3))
    assert L.mapping(C.base_params()).mu_roll == pytest.approx((1.9e-3, 4.2e-3))
    # drive phase: the step offset is a quarter period
    assert mp.phase_steps * mp.dt == pytest.approx(0.25 / p.drive.frequency, abs=mp.dt)


def test_deck_has_the_model():
    p = C.base_params()
    text = L.deck(p, 100, dump_every=10)
    assert "enforce2d" not in text
    assert "fix             grav all gravity 9.81 vector 0 0 -1" in text
    assert text.count("zplane 0.0 NULL wiggle x 0.018") == 2  # one floor per friction species
    assert text.count("xplane") == 2 and text.count("yplane") == 2
    assert text.count(" wiggle x ") == 6  # the floor and every wall move with the plate
    assert "rolling sds" in text and "damping mass_velocity" in text
    still = L.deck(C.base_params(drive__amplitude=0.0), 100)
    assert "wiggle" not in still and "reset_timestep  0" in still


def test_data_file_is_lab_frame():
    p = C.base_params()
    mp = L.mapping(p)
    text = mp and L.data_file_text(mp, np.array([[0.1, 0.05]]), np.array([1]), np.array([[0.01, 0.0]]))
    vel_line = text.split("Velocities")[1].split()
    assert float(vel_line[1]) == pytest.approx(0.01 + p.drive.amplitude * p.drive.omega)
    assert "Atoms # sphere" in text


@needs_lmp
def test_lammps_dump_is_readable_and_in_the_plate_frame():
    """LAMMPS's own dump parses; a sphere resting on the shaken plate starts with v = 0 relative to it."""
    p = C.base_params(species__smooth__mu_r=0.0)
    frames, run = L.run_state(p, np.array([[0.14, 0.05]]), np.array([0]), n_steps=20, dump_every=10)
    assert [f["step"] for f in frames] == [L.mapping(p).phase_steps + k for k in (0, 10, 20)]
    assert abs(frames[0]["velocity"]).max() < 1e-12 and frames[0]["time"] == 0.0
    assert frames[-1]["rolling"].all()
    assert run.thermo and "c_tke" in run.thermo[0]


def _check(rows):
    bad = [r for r in rows if not r.ok()]
    assert not bad, "\n".join(f"{r.case} {r.quantity}: ours {r.ours} LAMMPS {r.lammps} analytic {r.analytic} "
                              f"(tol {r.tol}, analytic {r.tol_analytic})" for r in bad)


@needs_lmp
def test_rolling_deceleration():
    rows = C.rolling_deceleration()
    _check(rows)
    assert rows[0].analytic == pytest.approx(5 / 7 * 1.9e-3 * GRAVITY)


@needs_lmp
def test_slide_to_roll():
    _check(C.slide_to_roll())


@needs_lmp
def test_shaken_floor():
    _check(C.shaken_floor())


@needs_lmp
def test_head_on_collision():
    _check(C.head_on())


@needs_lmp
def test_oblique_collision():
    _check(C.oblique())


@needs_lmp
def test_rolling_into_wall():
    _check(C.into_wall())


@needs_lmp
def test_vertical_friction_matches_lammps_full_3d():
    """MODEL.md 4.3: with contact.vertical_friction our rolling collisions (wall, nu_w = 0.02 and
    mu_k; pair head-on) agree with LAMMPS's full 3D friction within 1 % of V in the spins after the
    impact and the rolling speeds after the slide (measured <= 0.3 %), and without it they differ
    by at least 2 % of V (measured 3-11 %)."""
    rows = C.vertical_friction()
    _check(rows)
    assert sum(r.min_diff is not None for r in rows) == len(rows) // 2
