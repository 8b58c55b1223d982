"""Initial states of the scenarios: pure numpy, no kernels, no I/O (MODEL.md section 9).

Spheres start on a triangular lattice (or, with ``fill = "disordered"``, in a disordered pack) in
the scenario's start region with random velocities of
rms speed ``speed_rms * sqrt(g d)``; after the frictionless equilibration they are given species
("segregated": rough on the left, smooth on the right; "mixed": at random). Replica r draws from
its own seed, in two independent streams (start, species), so changing the number of replicas or
the equilibration time never changes what another replica draws.

Slots of a replica beyond its sphere count are empty (species -1) and parked at the box centre
with zero velocity; the engine ignores them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..params import ABSENT, GRAVITY, ROUGH, SMOOTH, Params
from ..physics.overlaps import pair_overlaps

#: Smallest lattice spacing [d] the builder shrinks to when the spheres do not fit otherwise.
MIN_SPACING = 1.01
_SPACING_STEP = 0.005


def _rng(seed: int, stream: int) -> np.random.Generator:
    """Independent generator per (replica seed, purpose): 0 = start, 1 = species."""
    return np.random.default_rng([int(seed), int(stream)])


def triangular_lattice(x_range: tuple, y_range: tuple, spacing: float, diameter: float) -> np.ndarray:
    """Sites of a triangular lattice whose spheres lie inside a rectangle.

    Rows run along x, ``spacing * sqrt(3)/2`` apart, odd rows shifted by half a spacing. Each
    site keeps the gap ``spacing - diameter`` to its neighbours and half that to the rectangle's
    edges, so no sphere touches a wall or another sphere.

    Args:
        x_range, y_range: (lo, hi) [m] of the rectangle the spheres must fit in.
        spacing: centre-to-centre distance [m].
        diameter: sphere diameter [m].

    Returns:
        (M, 2) float64 [m] sphere centres, row by row.
    """
    margin = 0.5 * diameter + 0.5 * (spacing - diameter)
    x0, x1 = x_range[0] + margin, x_range[1] - margin
    y0, y1 = y_range[0] + margin, y_range[1] - margin
    if x1 < x0 or y1 < y0:
        return np.zeros((0, 2))
    dy = spacing * math.sqrt(3.0) / 2.0
    rows = int(math.floor((y1 - y0) / dy + 1e-9)) + 1
    sites = []
    for j in range(rows):
        shift = 0.5 * spacing * (j % 2)
        n = int(math.floor((x1 - x0 - shift) / spacing + 1e-9)) + 1
        if n <= 0:
            continue
        xs = x0 + shift + spacing * np.arange(n)
        sites.append(np.column_stack([xs, np.full(n, y0 + j * dy)]))
    return np.concatenate(sites) if sites else np.zeros((0, 2))


def start_rectangle(params: Params, start_x: tuple, start_y: tuple) -> tuple[tuple, tuple]:
    """The start region in metres from its box fractions."""
    L, W = params.box.length, params.box.width
    return (start_x[0] * L, start_x[1] * L), (start_y[0] * W, start_y[1] * W)


def lattice_sites(params: Params, start_x: tuple, start_y: tuple, spacing: float, n: int):
    """Lattice sites for ``n`` spheres in the start region at the largest spacing that fits.

    Tries ``spacing`` [d] first and shrinks in steps of 0.005 d down to :data:`MIN_SPACING`.

    Returns:
        (sites (M, 2) [m], spacing used [d]); the spacing is None when even the smallest
        spacing gives fewer than ``n`` sites (then ``sites`` are those of the smallest spacing).
    """
    d = params.spheres.diameter
    xr, yr = start_rectangle(params, start_x, start_y)
    s = spacing
    while True:
        sites = triangular_lattice(xr, yr, s * d, d)
        if len(sites) >= n:
            return sites, s
        if s <= MIN_SPACING + 1e-12:
            return sites, None
        s = max(MIN_SPACING, s - _SPACING_STEP)


#: Overlap [d] below which the disordered pack counts as relaxed (the frictionless
#: equilibration removes the rest).
DISORDER_TOLERANCE = 1e-3


def disordered_pack(n: int, x_range: tuple, y_range: tuple, diameter: float, rng: np.random.Generator,
                    max_iterations: int = 5000) -> np.ndarray:
    """``n`` centres in a rectangle with no lattice: uniform random positions, then overlaps
    pushed apart until every overlap is below :data:`DISORDER_TOLERANCE` d.

    Each iteration moves both spheres of every overlapping pair apart along their line of
    centres by half the overlap (plus 1 %), sums the moves per sphere (steepest descent on the
    harmonic overlap energy), and clips the centres to the rectangle shrunk by d/2. Below
    jamming (~0.82-0.84 of the area for discs) it converges; at C1's 80 % it takes a few hundred
    iterations for 2000 spheres (seconds). Monodisperse discs this dense are not a glass: the
    result is a disordered pack with local triangular order and many defects, the driven pack
    may recrystallise from it (MODEL.md §9, start layouts).

    Raises:
        ValueError: no relaxed pack after ``max_iterations`` (too dense for the rectangle).
    """
    d = diameter
    lo = np.array([x_range[0], y_range[0]]) + 0.5 * d
    hi = np.array([x_range[1], y_range[1]]) - 0.5 * d
    if np.any(hi <= lo):
        raise ValueError("the start region is narrower than one sphere")
    pos = lo + rng.random((n, 2)) * (hi - lo)
    for _ in range(max_iterations):
        pairs = cKDTree(pos).query_pairs(d * (1.0 - DISORDER_TOLERANCE), output_type="ndarray")
        if len(pairs) == 0:
            return pos
        i, j = pairs[:, 0], pairs[:, 1]
        sep = pos[j] - pos[i]
        dist = np.linalg.norm(sep, axis=1)
        coincident = dist < 1e-12 * d
        if coincident.any():  # two equal centres: any direction
            sep[coincident] = rng.normal(size=(int(coincident.sum()), 2))
            dist[coincident] = np.linalg.norm(sep[coincident], axis=1)
        push = (0.505 * (d - dist) / dist)[:, None] * sep
        move = np.zeros_like(pos)
        np.add.at(move, i, -push)
        np.add.at(move, j, push)
        pos = np.clip(pos + move, lo, hi)
    raise ValueError(f"{n} spheres of d = {d} m found no disordered pack without overlaps in the start "
                     f"region after {max_iterations} iterations (too dense)")


@dataclass(frozen=True)
class InitialState:
    """Arrays for ``Simulation.set_state`` before equilibration (plate frame, SI units).

    Attributes:
        position: (R, N, 2) float64 [m].
        velocity: (R, N, 2) float64 [m s^-1].
        species: (R, N) int8: 0 for every sphere (species do not matter without friction),
            -1 for empty slots.
        spacing: (R,) lattice spacing used [d].
    """

    position: np.ndarray
    velocity: np.ndarray
    species: np.ndarray
    spacing: np.ndarray

    @property
    def active(self) -> np.ndarray:
        return self.species >= 0


def initial_state(plan, params: Params) -> InitialState:
    """Start positions (lattice sites, or a disordered pack for ``fill = "disordered"``; the
    lattice at the largest spacing that fits is computed either way, as the density check) and
    random velocities of every replica of ``plan`` (a RunPlan).

    Velocities have independent Gaussian components; with two or more spheres the mean is
    removed (no drift of the whole sample) and the rms speed is scaled to exactly
    ``plan.speed_rms * sqrt(g d)``.
    """
    R, N = plan.n_replicas, plan.n_slots
    d = params.spheres.diameter
    v_rms = plan.speed_rms * math.sqrt(GRAVITY * d)
    centre = (0.5 * params.box.length, 0.5 * params.box.width)
    position = np.empty((R, N, 2))
    position[:] = centre
    velocity = np.zeros((R, N, 2))
    species = np.full((R, N), ABSENT, dtype=np.int8)
    spacing = np.zeros(R)
    for r, (group, seed) in enumerate(zip(plan.groups, plan.seeds)):
        n = group.n_smooth + group.n_rough
        rng = _rng(seed, 0)
        sites, spacing[r] = lattice_sites(params, plan.start_x, plan.start_y, plan.spacing, n)
        if spacing[r] is None:  # resolve() has checked this; keep the error explicit anyway
            raise ValueError(f"{n} spheres do not fit in the start region")
        if plan.fill == "disordered":
            xr, yr = start_rectangle(params, plan.start_x, plan.start_y)
            position[r, :n] = disordered_pack(n, xr, yr, d, rng)
        else:
            if plan.fill == "compact":
                # the sites nearest x = 0, ties (the last, partly filled column) broken at random
                order = np.lexsort((rng.random(len(sites)), np.round(sites[:, 0] / d, 6)))
                chosen = np.sort(order[:n])
            else:
                chosen = np.sort(rng.choice(len(sites), size=n, replace=False))
            position[r, :n] = sites[chosen]
        v = rng.normal(size=(n, 2))
        if n >= 2:
            v -= v.mean(axis=0)
        norm = math.sqrt(float(np.mean(np.sum(v * v, axis=1))))
        velocity[r, :n] = v * (v_rms / norm) if norm > 0 else 0.0
        species[r, :n] = SMOOTH
    return InitialState(position, velocity, species, spacing)


def assign_species(plan, position: np.ndarray, active: np.ndarray) -> np.ndarray:
    """Species of every slot after equilibration.

    "segregated": the ``n_rough`` spheres with the smallest x are rough, the others smooth
    (EPL C1: all smooth on the right, all rough on the left). "mixed": a random choice of
    ``n_smooth`` spheres is smooth, the others rough.

    Args:
        plan: the RunPlan (groups, seeds, arrangement).
        position: (R, N, 2) [m] after equilibration.
        active: (R, N) bool, the slots that hold a sphere.

    Returns:
        (R, N) int8: 0 smooth, 1 rough, -1 empty.
    """
    R, N = active.shape
    species = np.full((R, N), ABSENT, dtype=np.int8)
    for r, (group, seed) in enumerate(zip(plan.groups, plan.seeds)):
        idx = np.flatnonzero(active[r])
        if len(idx) != group.n_smooth + group.n_rough:
            raise ValueError(f"replica {r}: {len(idx)} active slots for {group.n_smooth + group.n_rough} spheres")
        if plan.arrangement == "segregated":
            order = idx[np.lexsort((position[r, idx, 1], position[r, idx, 0]))]
        else:
            order = _rng(seed, 1).permutation(idx)
        species[r, order[:group.n_rough]] = ROUGH
        species[r, order[group.n_rough:]] = SMOOTH
    return species


def max_overlap(position: np.ndarray, active: np.ndarray, params: Params) -> np.ndarray:
    """Largest overlap of each replica, pairs and walls, as a fraction of d.

    Pair overlap ``d - |r_ij|`` (across the seam too in a periodic box:
    :func:`taichi_seg.physics.overlaps.pair_overlaps`, as the engine's energy); wall overlap
    ``R - x`` etc. against the four walls (the y walls
    only when ``box.transverse == "walls"``). Zero when nothing touches.

    Returns:
        (R,) float64 [-], comparable with ``numerics.max_overlap``.
    """
    d = params.spheres.diameter
    L, W = params.box.length, params.box.width
    out = np.zeros(position.shape[0])
    for r in range(position.shape[0]):
        p = position[r, active[r]]
        if len(p) == 0:
            continue
        worst = 0.0
        delta = pair_overlaps(p, d, L, W, params.box.transverse == "periodic")
        if len(delta):
            worst = max(worst, float(np.max(delta)))
        walls = [0.5 * d - p[:, 0], p[:, 0] - (L - 0.5 * d)]
        if params.box.transverse == "walls":
            walls += [0.5 * d - p[:, 1], p[:, 1] - (W - 0.5 * d)]
        worst = max(worst, float(np.max(np.concatenate(walls))))
        out[r] = max(worst, 0.0) / d
    return out


__all__ = ["InitialState", "MIN_SPACING", "assign_species", "initial_state", "lattice_sites",
           "disordered_pack", "max_overlap", "start_rectangle", "triangular_lattice"]
