"""Bond-orientational order, defects and displacement of a flat pack (analysis/structure.py)."""

import numpy as np
import pytest

from taichi_seg.analysis.structure import msd, psi6, structure, structure_series

D = 4.05e-3


def _triangular(nx=30, ny=20, a=1.05 * D):
    pts = [((i + 0.5 * (j % 2)) * a, j * a * np.sqrt(3) / 2) for j in range(ny) for i in range(nx)]
    return np.array(pts) + 2 * D


def test_perfect_triangular_lattice_is_fully_ordered():
    pos = _triangular()
    st = structure(pos, D)
    assert st.psi6_local == pytest.approx(1.0, abs=1e-12)
    assert st.psi6_global == pytest.approx(1.0, abs=1e-12)
    assert st.defect_fraction == 0.0 and st.mean_coordination == 6.0


def test_square_lattice_and_gas_have_no_sixfold_order():
    a = 1.05 * D
    sq = np.array([(i * a, j * a) for i in range(25) for j in range(25)])
    p6, coord = psi6(sq, D)
    inner = (coord == 4)
    assert inner.sum() > 400 and np.allclose(np.abs(p6[inner]), 0.0, atol=1e-12)
    st = structure(sq, D)
    assert st.defect_fraction == 1.0
    gas = structure(np.random.default_rng(1).uniform(0, 60 * D, (400, 2)), D)   # Poisson points
    assert gas.defect_fraction > 0.9 and gas.psi6_global < 0.1
    # a fixed cutoff that gives a Poisson gas ~6 neighbours: the phases add at random, |psi6| ~ 1/sqrt(6)
    dense = np.random.default_rng(2).uniform(0, 40 * D, (1600, 2))
    assert structure(dense, D, cutoff=1.38).psi6_local < 0.55


def test_a_vacancy_makes_its_six_neighbours_defects():
    pos = _triangular()
    centre = np.argmin(((pos - pos.mean(axis=0)) ** 2).sum(axis=1))
    st = structure(np.delete(pos, centre, axis=0), D)
    assert st.defect_fraction * st.n_centres == pytest.approx(6)


def test_polycrystal_has_local_but_not_global_order():
    a = _triangular(20, 20)
    th = np.deg2rad(15)
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    b = (a - a.mean(axis=0)) @ rot.T + a.mean(axis=0) + np.array([40 * D, 0])
    st = structure(np.vstack([a, b]), D)
    assert st.psi6_local > 0.9
    assert st.psi6_global < 0.9 * st.psi6_local   # two grains 15 degrees apart: phases 90 degrees apart


def test_msd_per_species_counts_only_the_spheres_active_in_both():
    x0 = np.zeros((4, 2))
    x1 = np.array([[D, 0.0], [0.0, 2 * D], [3 * D, 0.0], [0.0, 0.0]])
    spc = np.array([0, 0, 1, 1])
    assert msd(x0, x1, spc, D) == pytest.approx((2.5, 4.5))
    assert msd(x0, x1, spc, D, active1=[True, False, True, True]) == pytest.approx((1.0, 4.5))


def test_structure_series_shapes_and_a_melting_pack():
    pos = _triangular()
    rng = np.random.default_rng(0)
    frames = np.stack([pos, pos + rng.normal(0, 0.3 * D, pos.shape)])[:, None]   # (T=2, R=1, N, 2)
    snaps = {"time": np.array([0.0, 1.0]), "position": frames,
             "species": np.tile((np.arange(len(pos)) % 2)[None, None], (2, 1, 1))}
    s = structure_series(snaps, D)
    assert s["psi6_local"].shape == (1, 2)
    assert s["psi6_local"][0, 0] == pytest.approx(1.0) and s["psi6_local"][0, 1] < 0.8
    assert s["msd_light"][0, 0] == 0.0 and s["msd_light"][0, 1] == pytest.approx(2 * 0.09, rel=0.15)
