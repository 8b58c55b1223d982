"""Scenario builders: the numpy initial states of a plan (MODEL.md section 9), without Taichi.

The lattice fits without overlaps, C1 starts segregated and C2 mixed, each replica draws from its
own seed, empty slots stay empty, the disordered pack has no lattice, and the overlap check sees
the periodic seam.
"""

import math

import numpy as np
import pytest

from taichi_seg.errors import ConfigError
from taichi_seg.params import ABSENT, GRAVITY, ROUGH, SMOOTH
from taichi_seg.scenarios import resolve
from taichi_seg.scenarios.builders import (assign_species, initial_state, lattice_sites, max_overlap,
                                           triangular_lattice)

#: A C1 with a tenth of the area (L/5 x W/2) and a tenth of the spheres: the same ~80 % cover. (The
#: engine's own default start lattice holds only 195 spheres here: protocol.new_simulation copes.)
SMALL_C1 = {"box.length": 0.2873 / 5, "box.width": 0.1123 / 2}


def test_c1_fills_80_percent_without_overlap():
    plan = resolve("c1")
    params = plan.params()
    d = params.spheres.diameter
    cover = 2000 * math.pi * d * d / 4 / (params.box.length * params.box.width)
    assert 0.79 < cover < 0.81
    start = initial_state(plan, params)
    assert start.spacing[0] == pytest.approx(1.05)
    assert start.active.sum() == 2000
    assert max_overlap(start.position, start.active, params)[0] == 0.0
    # rms speed 0.25 sqrt(g d), no net drift
    v = start.velocity[0]
    assert math.sqrt(np.mean(np.sum(v * v, axis=1))) == pytest.approx(0.25 * math.sqrt(GRAVITY * d), rel=1e-12)
    assert np.allclose(v.mean(axis=0), 0.0, atol=1e-15)


def test_lattice_spacing_and_fit():
    d = 1.0
    sites = triangular_lattice((0.0, 10.0), (0.0, 10.0), 1.05, d)
    dist = np.linalg.norm(sites[:, None] - sites[None], axis=2) + np.eye(len(sites)) * 99
    assert dist.min() == pytest.approx(1.05)
    assert sites.min() >= 0.5 * d and sites.max() <= 10.0 - 0.5 * d
    plan = resolve("c2")
    params = plan.params()
    # too many spheres for 1.05 d: the builder shrinks the spacing, never below 1.01 d
    n = len(lattice_sites(params, (0, 0.5), (0, 1), 1.05, 0)[0])
    _, s = lattice_sites(params, (0, 0.5), (0, 1), 1.05, n + 20)
    assert 1.01 <= s < 1.05
    with pytest.raises(ConfigError, match="do not fit"):
        resolve("c2", n_smooth=3000, n_rough=3000)


def test_c1_species_segregated_after_any_positions():
    plan = resolve("c1", overrides=SMALL_C1, n_smooth=100, n_rough=100, replicas=2)
    params = plan.params()
    start = initial_state(plan, params)
    rng = np.random.default_rng(5)
    moved = start.position + rng.normal(scale=1e-4, size=start.position.shape)  # stands in for equilibration
    species = assign_species(plan, moved, start.active)
    for r in range(2):
        x = moved[r, :, 0]
        assert (species[r] == SMOOTH).sum() == 100 and (species[r] == ROUGH).sum() == 100
        assert x[species[r] == ROUGH].max() <= x[species[r] == SMOOTH].min()  # rough left, smooth right


def test_c2_mixed_on_the_left_and_seeds_per_replica():
    plan = resolve("c2", replicas=3, seed=7)
    params = plan.params()
    assert plan.seeds == (7, 8, 9)
    start = initial_state(plan, params)
    assert np.all(start.position[..., 0] < params.crest_x)
    species = assign_species(plan, start.position, start.active)
    assert np.all((species == SMOOTH).sum(axis=1) == 50) and np.all((species == ROUGH).sum(axis=1) == 50)
    assert not np.array_equal(species[0], species[1])
    # replica r's start depends on its seed only, not on how many replicas run beside it
    alone = resolve("c2", replicas=1, seed=8)
    s1 = initial_state(alone, params)
    assert np.array_equal(s1.position[0], start.position[1]) and np.array_equal(s1.velocity[0], start.velocity[1])
    assert np.array_equal(assign_species(alone, s1.position, s1.active)[0], species[1])


def test_c2_light_groups_leave_empty_slots():
    plan = resolve("c2-light", replicas=2)
    assert plan.n_replicas == 8 and plan.n_slots == 100
    assert [g["n0"] for g in plan.group_labels] == [25, 25, 50, 50, 75, 75, 100, 100]
    params = plan.params()
    start = initial_state(plan, params)
    species = assign_species(plan, start.position, start.active)
    assert list((species == SMOOTH).sum(axis=1)) == [25, 25, 50, 50, 75, 75, 100, 100]
    assert np.all((species == ROUGH).sum(axis=1) == 0)
    assert (species[0] == ABSENT).sum() == 75
    small = resolve("c2-light", groups=[3, 4], replicas=1)
    assert [g.n_smooth for g in small.groups] == [3, 4] and small.n_slots == 4


def test_disordered_pack_has_no_lattice_and_no_overlap():
    """fill = "disordered" (MODEL.md §9 start layouts): 80 % area, no overlap above the tolerance,
    inside the rectangle, and far from the triangular lattice's order (psi6_global 1)."""
    from taichi_seg.analysis.structure import structure
    from taichi_seg.scenarios.builders import DISORDER_TOLERANCE, disordered_pack

    d, n = 4.05e-3, 400
    side = np.sqrt(n * np.pi * d**2 / 4 / 0.8)
    pos = disordered_pack(n, (0.0, side), (0.0, side), d, np.random.default_rng(3))
    assert pos.shape == (n, 2)
    assert np.all(pos >= 0.5 * d - 1e-12) and np.all(pos <= side - 0.5 * d + 1e-12)
    from scipy.spatial import cKDTree
    pairs = cKDTree(pos).query_pairs(d, output_type="ndarray")
    if len(pairs):
        assert np.max(d - np.linalg.norm(pos[pairs[:, 0]] - pos[pairs[:, 1]], axis=1)) <= DISORDER_TOLERANCE * d
    st = structure(pos, d, box=(side, side))
    assert st.psi6_global < 0.6 and st.defect_fraction > 0.2
    with pytest.raises(ValueError, match="too dense"):
        disordered_pack(n, (0.0, 0.8 * side), (0.0, 0.8 * side), d, np.random.default_rng(3), max_iterations=300)


def test_c1_disordered_scenario_starts_without_a_lattice():
    from taichi_seg.analysis.structure import structure

    plans = {name: resolve(name, n_smooth=120, n_rough=120, overrides={"box.length": 0.08, "box.width": 0.06})
             for name in ("c1", "c1-disordered")}
    assert plans["c1-disordered"].fill == "disordered" and plans["c1"].fill == "random"
    order = {}
    for name, plan in plans.items():
        params = plan.params()
        start = initial_state(plan, params)
        order[name] = structure(start.position[0], params.spheres.diameter,
                                box=(params.box.length, params.box.width)).psi6_global
    assert order["c1"] > 0.95 and order["c1-disordered"] < 0.6


def test_max_overlap_sees_pairs_across_the_periodic_seam():
    """Two spheres 0.2 d apart across y = 0 = W of a periodic box overlap by 0.8 d, as the
    engine's elastic energy counts them (both use physics.overlaps.pair_overlaps)."""
    from taichi_seg.physics.overlaps import pair_overlaps

    params = resolve("c1").params().with_overrides({"box.transverse": "periodic"})
    d, L, W = params.spheres.diameter, params.box.length, params.box.width
    pos = np.array([[[0.5 * L, 0.1 * d], [0.5 * L, W - 0.1 * d]]])
    active = np.ones((1, 2), bool)
    assert max_overlap(pos, active, params)[0] == pytest.approx(0.8)
    assert pair_overlaps(pos[0], d, L, W, periodic=True) == pytest.approx([0.8 * d])
    walled = params.with_overrides({"box.transverse": "walls"})  # no seam: only the walls touch (0.4 d)
    assert max_overlap(pos, active, walled)[0] == pytest.approx(0.4)
