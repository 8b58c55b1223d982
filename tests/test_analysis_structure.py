"""Bond-orientational order, defects, displacement, bonds kept and the colour interface of a flat pack
(analysis/structure.py; MODEL.md §9, structure diagnostics of C1)."""

import numpy as np
import pytest

from taichi_seg.analysis.structure import (bonds_kept, interface, light_fraction_x, msd, psi6, relative_msd, structure,
                                           structure_series)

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


def test_relative_msd_removes_the_pack_moving_as_one():
    pos = _triangular()
    spc = np.arange(len(pos)) % 2
    shifted = pos + np.array([3 * D, -2 * D])                      # the whole pack slides 3.6 d
    assert msd(pos, shifted, spc, D) == pytest.approx((13.0, 13.0))
    assert relative_msd(pos, shifted, spc, D) == pytest.approx((0.0, 0.0), abs=1e-20)
    # one light sphere moves 2 d on its own: the shift it adds to the mean is removed, its own move stays
    moved = shifted.copy()
    moved[0] += np.array([2 * D, 0.0])
    light, dark = relative_msd(pos, moved, spc, D)
    n_light = int((spc == 0).sum())
    assert light == pytest.approx(4.0 / n_light, rel=0.01) and dark < 1e-4


def test_bonds_kept_is_one_for_a_rigid_move_and_drops_when_neighbours_change():
    pos = _triangular()
    rot = np.deg2rad(20)
    turned = (pos - pos.mean(0)) @ np.array([[np.cos(rot), -np.sin(rot)], [np.sin(rot), np.cos(rot)]]).T
    assert bonds_kept(pos, turned + 5 * D, D) == 1.0                 # a rigid motion keeps every bond
    shuffled = pos[np.random.default_rng(3).permutation(len(pos))]   # every sphere on another's site
    assert bonds_kept(pos, shuffled, D) < 0.05
    # spheres inactive in the second snapshot leave their bonds out of the count
    active1 = np.ones(len(pos), bool)
    active1[: len(pos) // 2] = False
    half = pos.copy()
    half[: len(pos) // 2] = pos[np.random.default_rng(4).permutation(len(pos) // 2)]
    assert bonds_kept(pos, half, D, active1=active1) == 1.0


def test_structure_series_reports_relative_msd_bonds_kept_and_the_interface():
    pos = _triangular()
    box = (pos[:, 0].max() + 2 * D, pos[:, 1].max() + 2 * D)
    spc = (pos[:, 0] > box[0] / 2 + 0.01 * D).astype(int)   # light (0) left, dark right
    shuffled = pos[np.random.default_rng(7).permutation(len(pos))]
    frames = np.stack([pos, pos + np.array([4 * D, 0.0]), shuffled])[:, None]
    snaps = {"time": np.array([0.0, 1.0, 2.0]), "position": frames, "species": np.tile(spc[None, None], (3, 1, 1)),
             "active": np.ones((3, 1, len(pos)), bool)}
    s = structure_series(snaps, D, box=box)
    assert s["msd_light"][0, 1] == pytest.approx(16.0)
    assert s["msd_relative_light"][0, 1] == pytest.approx(0.0, abs=1e-12)
    assert s["bonds_kept"][0, 1] == 1.0 and s["bonds_kept"][0, 2] < 0.05
    assert s["interface_state"][0][0] == "sharp" and s["interface_position"][0, 0] == pytest.approx(box[0] / 2, abs=D)
    assert s["interface_state"][0][2] == "flat"            # every sphere on a random site: mixed
    assert s["light_fraction_x"].shape == (1, 3, len(s["profile_edges"]) - 1)
    assert s["interface_levels"].shape == (1, 3, 2) and s["interface_levels"][0, 0] == pytest.approx((1.0, 0.0))


def test_light_fraction_x_is_the_interface_profile():
    pos = _triangular(40, 10)
    length = pos[:, 0].max() + 2 * D
    spc = (pos[:, 0] > length / 2).astype(int)           # light (0) left, dark (1) right
    prof = light_fraction_x(pos, spc, length, n_bins=8)
    assert np.allclose(prof[:4], 1.0) and np.allclose(prof[4:], 0.0)
    mixed = light_fraction_x(pos, np.arange(len(pos)) % 2, length, n_bins=8)
    assert np.all(np.abs(mixed - 0.5) < 0.1)
    active = pos[:, 0] > length / 4                    # the first two slabs left empty
    assert np.isnan(light_fraction_x(pos, spc, length, n_bins=8, active=active)[:2]).all()


def test_interface_recovers_a_smoothed_step_its_levels_and_says_when_there_is_none():
    from taichi_seg.analysis.structure import _slab_step

    length = 70 * D
    edges = np.linspace(0, length, 17)                 # 16 slabs of 4.4 d
    x = edges / D
    rng = np.random.default_rng(5)
    for sigma in (3.0, 8.0, 20.0):                     # [d]
        prof = _slab_step(x, 0.55 * 70, sigma)
        f = interface(prof, edges, D)
        assert f.state == "fit" and f.width == pytest.approx(sigma, rel=1e-3)
        assert f.position == pytest.approx(0.55 * length, rel=1e-4)
        assert (f.left, f.right) == pytest.approx((0.0, 1.0), abs=1e-4)
        g = interface(1 - prof, edges, D)                # light on the left
        assert g.width == pytest.approx(sigma, rel=1e-3) and (g.left, g.right) == pytest.approx((1.0, 0.0), abs=1e-4)
        if sigma > 4.4:                                # wider than a slab: resolved through the noise too
            noisy = np.clip(prof + rng.normal(0, 0.03, 16), 0, 1)
            assert interface(noisy, edges, D).width == pytest.approx(sigma, rel=0.3)
    # a sharp step between levels 0.15 and 0.85 (the other colour spread into each half): the width
    # stays that of the step, the levels say how far the colours have spread
    f = interface(0.15 + 0.7 * _slab_step(x, 40.0, 3.0), edges, D)
    assert f.state == "fit" and f.width == pytest.approx(3.0, rel=1e-3)
    assert (f.left, f.right) == pytest.approx((0.15, 0.85), abs=1e-4)
    # a segregated start: the step inside one slab (30 % light there) is sharp, its place still known
    f = interface(np.r_[np.zeros(7), 0.3, np.ones(8)], edges, D)
    assert f.state == "sharp" and np.isnan(f.width)
    assert f.position == pytest.approx(edges[7] + 0.7 * (edges[8] - edges[7]))
    assert interface(_slab_step(x, 40.0, 1.5), edges, D).state == "sharp"     # under half a slab
    # mixed: 0.5 with the noise of ~120 spheres per slab, never a width
    assert {interface(0.5 + rng.normal(0, 0.045, 16), edges, D).state for _ in range(20)} == {"flat"}
    assert interface(np.r_[0.9, np.full(15, 0.5)], edges, D).state == "flat"   # one odd slab at a side
    assert interface(_slab_step(x, 35.0, 60.0), edges, D).state == "flat"      # wider than half the plate
    assert interface(np.zeros(16), edges, D).state == "none"                   # one colour only
    assert interface(np.r_[0.0, 1.0, np.full(14, np.nan)], edges, D).state == "none"


def test_masks_leave_out_empty_slots_and_inactive_spheres():
    pos = _triangular()
    spc = np.arange(len(pos)) % 2
    spc[:10] = -1                                      # empty slots
    moved = pos + np.array([D, 0.0])
    moved[:10] += 50 * D                               # where an empty slot is does not matter
    assert msd(pos, moved, spc, D) == pytest.approx((1.0, 1.0))
    assert relative_msd(pos, moved, spc, D) == pytest.approx((0.0, 0.0), abs=1e-20)
    shuffled = pos.copy()
    shuffled[:10] = pos[np.random.default_rng(6).permutation(10)]
    assert bonds_kept(pos, shuffled, D, species=spc) == 1.0 and bonds_kept(pos, shuffled, D) < 1.0
    active0 = spc >= 0
    assert bonds_kept(pos, shuffled, D, active0=active0) == 1.0
    length = pos[:, 0].max() + 2 * D
    prof = light_fraction_x(pos, spc, length, 4)
    assert np.all(np.abs(prof - 0.5) < 0.05)
    spc2 = spc.copy()
    spc2[spc2 == 0] = -1                               # no light sphere left: light fraction 0 where spheres are
    assert np.allclose(light_fraction_x(pos, spc2, length, 4), 0.0)
