"""The neighbour structure (taichi_seg/physics/neighbours.py, MODEL.md section 7): the cell list and
Verlet lists equal an all-pairs search, the half list holds each pair once, the skin check asks for
a rebuild at half the skin, overflows are errors; the 3-cell check of a periodic box.

The first tests build a :class:`Neighbours` alone on a few hand-placed spheres (one small Taichi
kernel); the last ones go through the engine's :class:`~taichi_seg.Simulation`.
"""

import numpy as np
import pytest

pytest.importorskip("taichi")

import taichi as ti  # noqa: E402

import taichi_seg as ts  # noqa: E402
from engine_helpers import random_pack  # noqa: E402
from test_engine import _dense  # noqa: E402
from taichi_seg import runtime  # noqa: E402
from taichi_seg.errors import ConfigError  # noqa: E402
from taichi_seg.physics import guards as _guards  # noqa: E402
from taichi_seg.physics.neighbours import Neighbours, check_box, list_cutoff  # noqa: E402

D = 4.05e-3
SKIN = 0.3
LENGTH, WIDTH = 20 * D, 10 * D


def _brute(x, reach, width=None, active=None):
    """Pairs (i < j) of one replica closer than ``reach`` [m], y by the nearest image if ``width``."""
    dr = x[:, None, :] - x[None, :, :]
    if width is not None:
        dr[..., 1] -= width * np.round(dr[..., 1] / width)
    close = np.linalg.norm(dr, axis=-1) < reach
    if active is not None:
        close &= active[:, None] & active[None, :]
    i, j = np.nonzero(np.triu(close, k=1))
    return set(zip(i.tolist(), j.tolist()))


def _built(positions, *, periodic=False, half_list=True, active=None, cell_capacity=8, neighbour_capacity=16):
    """A :class:`Neighbours` over ``positions`` (R, N, 2) [m], built once; (structure, guards)."""
    runtime.ensure("cpu", "f64", 1)
    R, N, _ = positions.shape
    x = ti.Vector.field(2, float, shape=(R, N))
    on = ti.field(ti.i32, shape=(R, N))
    x.from_numpy(positions)
    on.from_numpy(np.ones((R, N), np.int32) if active is None else active.astype(np.int32))
    guards = _guards.Guards(R)
    nl = Neighbours(x, on, guards, length=LENGTH, width=WIDTH, periodic=periodic, diameter=D, skin=SKIN,
                    cell_capacity=cell_capacity, neighbour_capacity=neighbour_capacity, half_list=half_list)
    nl.rebuild_all()
    return nl, guards


def _listed(nl) -> list[set]:
    """Per replica, the (i, j) entries of the lists as they are."""
    nbr, count = nl.nbr.to_numpy(), nl.nbr_count.to_numpy()
    return [{(i, int(j)) for i in range(nl.N) for j in nbr[r, i, :count[r, i]]} for r in range(nl.R)]


def _scatter(n, seed, replicas=2):
    rng = np.random.default_rng(seed)
    return np.stack([random_pack(n, (LENGTH, WIDTH), D, rng) for _ in range(replicas)])


@pytest.mark.parametrize("periodic", [False, True])
def test_lists_hold_exactly_the_pairs_within_the_cutoff(periodic):
    pos = _scatter(150, 3)
    pos[1, :3] = [(0.5 * D, 0.2 * D), (0.5 * D, WIDTH - 0.3 * D), (LENGTH - 0.2 * D, 0.5 * WIDTH)]  # by the seam
    active = np.ones(pos.shape[:2], bool)
    active[0, 5] = False  # an absorbed sphere is in nobody's list
    cutoff = list_cutoff(D, SKIN)
    width = WIDTH if periodic else None
    half, _ = _built(pos, periodic=periodic, active=active)
    full, _ = _built(pos, periodic=periodic, active=active, half_list=False)
    for r in range(2):
        want = _brute(pos[r], cutoff, width, active[r])
        assert len(want) > 200, "the test needs many pairs to mean something"
        assert _listed(half)[r] == want  # each pair once, from its lower index
        assert _listed(full)[r] == want | {(j, i) for i, j in want}  # each pair from both sides
        assert half.pairs_in_contact(cutoff)[r] == want
    if periodic:
        assert (0, 1) in _listed(half)[1]  # 0.5 d apart across the seam, 9.5 d apart in the box


def test_a_rebuild_is_asked_for_past_half_the_skin():
    pos = _scatter(10, 4, replicas=1)
    nl, _ = _built(pos)

    @ti.kernel
    def moved(r: ti.i32, i: ti.i32, dx: ti.f64) -> ti.i32:
        nl.need_rebuild[r] = 0
        nl.check_moved(r, i, nl.x_ref[r, i] + ti.Vector([dx, 0.0]))
        return nl.need_rebuild[r]

    half_skin = 0.5 * SKIN * D
    assert moved(0, 3, 0.99 * half_skin) == 0
    assert moved(0, 3, 1.01 * half_skin) == 1


@pytest.mark.parametrize("capacity, code", [("cell_capacity", _guards.CELL), ("neighbour_capacity", _guards.NEIGHBOUR)])
def test_a_full_cell_or_list_is_flagged_not_dropped(capacity, code):
    pos = np.zeros((1, 6, 2))
    pos[0, :, 0] = 5 * D + 0.1 * D * np.arange(6)  # six spheres in one cell, all within reach
    pos[0, :, 1] = 5 * D
    nl, guards = _built(pos, **{capacity: 3})
    err = guards.first_error()
    assert err is not None and err.code == code and err.replica == 0


def test_a_periodic_box_needs_three_cells_across():
    cutoff = list_cutoff(D, SKIN)
    assert cutoff == pytest.approx(1.3 * D)
    check_box(3 * cutoff, True, D, SKIN)
    check_box(2.9 * cutoff, False, D, SKIN)  # walls: any width
    with pytest.raises(ConfigError, match="box.width must be at least 3 list cut-offs"):
        check_box(2.9 * cutoff, True, D, SKIN, source="c2.toml")


# ---- through the engine ---------------------------------------------------------------------------
@pytest.mark.parametrize("transverse", ["walls", "periodic"])
def test_cell_list_contacts_equal_brute_force(transverse):
    """After a dense, driven run the Verlet/cell-list contact set equals an all-pairs search."""
    p = ts.load_params("c1", {"box.transverse": transverse})
    pos, vel, spin, species = _dense(600, 1, p, speed=0.1, spacing=0.995)
    sim = ts.Simulation(p, species)
    sim.set_state(position=pos, velocity=vel, angular_velocity=spin)
    width = p.box.width if transverse == "periodic" else None
    for seconds in (0.0, 0.02):  # the compressed start, then after the lists were rebuilt in motion
        sim.run(seconds)
        brute = _brute(sim.snapshot().position[0], D, width)
        assert sim.contact_pairs()[0] == brute
    sim.set_state(position=pos)
    assert len(_brute(pos[0], D, width)) > 300, "the test needs many contacts to mean something"


@pytest.mark.parametrize("key, value, seed", [("numerics.neighbour_capacity", 4, 8), ("numerics.cell_capacity", 2, 9)])
def test_buffer_overflow_is_an_error_not_a_truncation(key, value, seed):
    p = ts.load_params("c1", {key: value})
    pos, vel, spin, species = _dense(400, seed, p)
    sim = ts.Simulation(p, species)
    sim.set_state(position=pos)
    with pytest.raises(ts.SimulationError, match=key.split(".")[1]):
        sim.step(1)
