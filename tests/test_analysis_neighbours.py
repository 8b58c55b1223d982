"""NeighbourStats on synthetic packings with known answers (analysis/neighbours.py).

Lattices give exact targets (6 neighbours at one spacing; a row colouring gives n = 2 for every
centre). Random and segregated colourings of a dense jittered packing check the tests: with fixed
seeds, a random 50/50 colouring must not be rejected and a half/half split must be rejected with
the smallest possible permutation p-value.
"""

import math

import numpy as np
import pytest

from taichi_seg.analysis.neighbours import NeighbourStats, binomial_reference, pooled_chi_square
from taichi_seg.analysis.synthetic import random_species, segregated_species, triangular_lattice


@pytest.fixture(scope="module")
def packing():
    """A dense jittered triangular packing of 2000 spheres (spacing 1, jitter 0.05)."""
    return triangular_lattice(40, 50, spacing=1.0, jitter=0.05, seed=3)


def test_binomial_reference_is_the_papers_formula():
    k = 6
    expected = [math.comb(k, n) / 2 ** k for n in range(k + 1)]  # (1/2)^k k!/(n!(k-n)!)
    np.testing.assert_allclose(binomial_reference(k, 0.5), expected, rtol=1e-12)
    p = 0.3
    general = [math.comb(k, n) * p ** n * (1 - p) ** (k - n) for n in range(k + 1)]
    np.testing.assert_allclose(binomial_reference(k, p), general, rtol=1e-12)


def test_hexagonal_lattice_gives_six_neighbours_at_one_spacing():
    a = 2.0e-3
    pos, box = triangular_lattice(12, 12, spacing=a)
    ns = NeighbourStats(k=6).compute(pos, np.zeros(len(pos), int), box=box)
    centre = ns.centre_mask
    assert centre.sum() > 50
    # every interior sphere: its 6 nearest are the first shell, exactly one spacing away
    np.testing.assert_allclose(ns.neighbour_distance[centre], a, rtol=1e-9)
    idx = ns.neighbour_index[centre]
    assert np.all(idx != np.flatnonzero(centre)[:, None])          # never itself
    assert all(len(set(row)) == 6 for row in idx)                     # six distinct spheres
    # the 7th neighbour is the second shell at sqrt(3) a
    ns7 = NeighbourStats(k=7).compute(pos, np.zeros(len(pos), int), box=box)
    np.testing.assert_allclose(ns7.neighbour_distance[ns7.centre_mask][:, 6], math.sqrt(3) * a, rtol=1e-9)
    # one species: every centre has 6 same-species neighbours; nothing to test against
    assert ns.counts[2, 6] == ns.n_centres[2]
    assert ns.dof == 0 and math.isnan(ns.p_value) and math.isnan(ns.mixing_index)


def test_row_colouring_gives_two_like_neighbours_each():
    # alternate rows of a triangular lattice: 2 neighbours in the own row, 4 in the rows beside
    nx, ny = 20, 20
    pos, box = triangular_lattice(nx, ny)
    row = np.repeat(np.arange(ny)[None, :], nx, axis=0).ravel()
    ns = NeighbourStats(k=6).compute(pos, row % 2, box=box)
    assert ns.counts[2, 2] == ns.n_centres[2] > 200
    assert ns.mixing_index == pytest.approx((4 / 6) / 0.5, rel=1e-12)  # anti-segregated: 4/3
    assert ns.p_value < 1e-30


def test_wall_margin_excludes_centres_but_keeps_neighbours():
    pos, box = triangular_lattice(15, 15)
    spc = random_species(len(pos), seed=1)
    every = NeighbourStats(k=6, wall_margin=0.0).compute(pos, spc, box=box)
    assert every.n_centres[2] == len(pos)
    auto = NeighbourStats(k=6).compute(pos, spc, box=box)
    assert auto.margin == pytest.approx(1.0, rel=1e-9)  # median 6th-neighbour distance = spacing
    to_wall = np.minimum(pos, np.asarray(box) - pos).min(axis=1)
    assert np.all(to_wall[auto.centre_mask] > auto.margin)
    assert np.all(~auto.centre_mask[to_wall <= auto.margin + 1e-9])
    # spheres at the wall still count as neighbours of the centres next to them
    wall = np.flatnonzero(to_wall <= auto.margin + 1e-9)
    assert np.isin(wall, auto.neighbour_index[auto.centre_mask]).any()


def test_empty_slots_are_ignored(packing):
    pos, box = packing
    spc = random_species(len(pos), seed=2)
    ref = NeighbourStats().compute(pos, spc, box=box)
    pos2 = np.vstack([pos, np.zeros((37, 2))])          # empty slots parked on top of each other
    spc2 = np.r_[spc, -np.ones(37, int)]
    got = NeighbourStats().compute(pos2, spc2, box=box)
    np.testing.assert_array_equal(got.counts, ref.counts)
    assert got.mixing_index == ref.mixing_index


def test_random_colouring_is_binomial_consistent(packing):
    pos, box = packing
    ns = NeighbourStats().compute(pos, random_species(len(pos), seed=11), box=box)
    np.testing.assert_allclose(ns.fraction, [0.5, 0.5])
    np.testing.assert_allclose(ns.binomial[2], binomial_reference(6, 0.5), rtol=1e-12)
    # the histogram follows the binomial closely (1850 centres: sd of each P(n) <= 0.012)
    np.testing.assert_allclose(ns.histogram[2], ns.binomial[2], atol=0.04)
    assert ns.p_value > 0.01
    assert ns.mixing_index == pytest.approx(1.0, abs=0.05)   # sd ~0.012 for this packing
    sh = ns.shuffle_test(n_perm=199, seed=0)
    assert sh.p_value > 0.05
    assert np.mean(sh.null_mixing_index) == pytest.approx(1.0, abs=0.01)


def test_segregated_colouring_is_rejected(packing):
    pos, box = packing
    ns = NeighbourStats().compute(pos, segregated_species(pos), box=box)
    assert ns.p_value < 1e-100
    assert ns.mixing_index < 0.1        # only the interface column has unlike neighbours
    sh = ns.shuffle_test(n_perm=199, seed=0)
    assert sh.p_value == pytest.approx(1 / 200)   # no shuffled colouring is as extreme
    assert sh.statistic > 10 * sh.null.max()


def test_shuffle_test_is_calibrated_under_random_colouring(packing):
    # under the null the permutation p-value is uniform: P(p <= 0.1) = 0.1. 40 colourings:
    # the count is Binomial(40, 0.1), mean 4; P(count > 10) ~ 0.2 %.
    pos, box = packing
    ps = [NeighbourStats().compute(pos, random_species(len(pos), seed=100 + i), box=box)
          .shuffle_test(n_perm=49, seed=i).p_value for i in range(40)]
    assert sum(p <= 0.1 for p in ps) <= 10
    assert max(ps) > 0.5


def test_partially_segregated_is_in_between(packing):
    pos, box = packing
    from taichi_seg.analysis.synthetic import partially_mixed

    seg = segregated_species(pos)
    idx = [NeighbourStats().compute(pos, partially_mixed(seg, f, seed=5), box=box).mixing_index
           for f in (0.0, 0.5, 1.0)]
    assert idx[0] < idx[1] < idx[2]
    # a pair is unlike with probability 1/2 when either sphere was shuffled, else ~0, so the
    # index is 1 - (1 - f)^2 = 0.75 for f = 1/2 (+ ~0.02 from the interface column; sd ~0.01)
    assert idx[1] == pytest.approx(0.75, abs=0.05)


def test_pooled_chi_square_pools_small_tails():
    # bins {0,1}, {2}, {3}, {4}, {5,6}: each expected count >= 5
    expected = np.array([1.0, 4.0, 30.0, 30.0, 30.0, 3.0, 2.0])
    assert pooled_chi_square(expected, expected) == (0.0, 4)
    # a right tail of 4 < 5 joins its neighbour: {0,1}, {2}, {3}, {4,5,6}
    expected = np.array([1.0, 4.0, 30.0, 30.0, 30.0, 3.0, 1.0])
    assert pooled_chi_square(expected, expected) == (0.0, 3)
    observed = np.array([0.0, 5.0, 40.0, 30.0, 20.0, 3.0, 1.0])   # pooled: 5, 40, 30, 24 vs 5, 30, 30, 34
    stat, dof = pooled_chi_square(observed, expected)
    assert dof == 3 and stat == pytest.approx(10 ** 2 / 30 + 10 ** 2 / 34, rel=1e-12)


def test_compute_accepts_a_snapshot(packing):
    from taichi_seg.snapshot import DISSIPATION_CHANNELS, Snapshot

    pos, box = packing
    spc = random_species(len(pos), seed=4)
    active = np.ones(len(pos), bool)
    active[:100] = False  # absorbed spheres are left out
    z = np.zeros(1)
    snap = Snapshot(time=1.0, step=1, position=pos[None], velocity=np.zeros((1, len(pos), 2)),
                    angular_velocity=np.zeros((1, len(pos), 3)), species=spc[None].astype(np.int8),
                    rolling=np.ones((1, len(pos)), bool), active=active[None], kinetic=z, elastic=z,
                    work_drive=z, work_gravity=z, dissipation={c: z for c in DISSIPATION_CHANNELS})
    got = NeighbourStats().compute(snap, box=box)
    ref = NeighbourStats().compute(pos[100:], spc[100:], box=box)
    np.testing.assert_array_equal(got.counts, ref.counts)
