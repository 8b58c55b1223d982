"""The start protocol of MODEL.md section 9, on the engine: equilibrate, assign species, drive.

1. Place the spheres on the lattice with random velocities (:func:`.builders.initial_state`).
2. Equilibrate for ``plan.equilibration`` seconds with collisions only: no drive, every friction
   coefficient zero (substrate, spheres, walls), sliding on, the slope of C2 kept, no absorbing
   wall (so no sphere is lost before t = 0).
3. Assign species (:func:`.builders.assign_species`), set every spin to zero (so every sphere
   starts by sliding), and start a fresh Simulation with the run's parameters at t = 0 with
   reset energy books.

No I/O here; :mod:`taichi_seg.recording` runs the driven part and writes the run folder, and
:mod:`taichi_seg.sweep.batch` drives a batch of sweep points from the same start (``replica_params``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..params import Params
from .builders import assign_species, initial_state, max_overlap

#: Overrides that make the equilibration frictionless and undriven (slope stays on).
_FRICTIONLESS = {
    "drive.amplitude": 0.0,
    "species.smooth.mu_s": 0.0, "species.smooth.mu_k": 0.0, "species.smooth.mu_r": 0.0,
    "species.rough.mu_s": 0.0, "species.rough.mu_k": 0.0, "species.rough.mu_r": 0.0,
    "substrate.sliding": True,
    "hill.absorbing_right_wall": False,
}


def equilibration_params(params: Params) -> Params:
    """``params`` without drive and without any friction (MODEL.md section 9); slope kept."""
    overrides = dict(_FRICTIONLESS)
    if not isinstance(params.contact.sphere_friction, str):
        overrides["contact.sphere_friction"] = 0.0
    if not isinstance(params.contact.wall_friction, str):
        overrides["contact.wall_friction"] = 0.0
    return params.with_overrides(overrides, source=f"{params.source} (equilibration)")


def new_simulation(params: Params, species: np.ndarray, *, arch: str, seed: int, threads=None,
                   mode: str = "auto", replica_params: Sequence[Params] | None = None):
    """A :class:`taichi_seg.Simulation` (imported here: it pulls in Taichi). The caller sets
    positions, velocities, spins and rolling flags (or loads a state) before stepping."""
    from ..simulation import Simulation

    return Simulation(params, species, arch=arch, seed=seed, mode=mode, threads=threads,
                      replica_params=None if replica_params is None else list(replica_params))


@dataclass
class Prepared:
    """The driven Simulation at t = 0 and what the preparation measured.

    Attributes:
        simulation: ready to drive, energy books reset.
        spacing: (R,) lattice spacing used [d].
        overlap_after_equilibration: (R,) largest overlap after equilibration [d].
        equilibration_kinetic: (R,) kinetic energy at the end of equilibration [J].
    """

    simulation: object
    spacing: np.ndarray
    overlap_after_equilibration: np.ndarray
    equilibration_kinetic: np.ndarray


def prepare(plan, params: Params, *, arch: str = "cpu", threads=None, mode: str = "auto",
            replica_params: Sequence[Params] | None = None) -> Prepared:
    """Run steps 1-3 of the protocol for ``plan`` (a RunPlan); returns the driven Simulation.

    The one start protocol: ``taichi-seg run`` (:mod:`taichi_seg.recording`) and the sweep's
    batches (:mod:`taichi_seg.sweep.batch`) both start here, so a sweep point starts as a run
    with its seed and overrides does, bit for bit.

    Args:
        plan: the resolved RunPlan (lattice, groups, seeds, equilibration [s]).
        params: the Simulation's base parameters.
        replica_params: optional list of R Params differing only in ``params.PER_REPLICA_KEYS``
            (a sweep batch: one point per replica); the equilibration takes each replica's
            frictionless, undriven form (:func:`equilibration_params`).

    Raises:
        SimulationError: the equilibration became unstable (the engine's guard).
    """
    start = initial_state(plan, params)
    R, N = start.species.shape
    position, velocity = start.position, start.velocity
    kinetic = np.zeros(R)
    if plan.equilibration > 0:
        eq = new_simulation(equilibration_params(params), start.species, arch=arch, seed=plan.seeds[0],
                            threads=threads, mode=mode, replica_params=None if replica_params is None else
                            [equilibration_params(p) for p in replica_params])
        eq.set_state(position=position, velocity=velocity, angular_velocity=np.zeros((R, N, 3)),
                     rolling=np.zeros((R, N), dtype=bool))
        eq.run(plan.equilibration)
        snap = eq.snapshot()
        position, velocity, kinetic = snap.position.copy(), snap.velocity.copy(), snap.kinetic.copy()
        del eq
    active = start.species >= 0
    species = assign_species(plan, position, active)
    sim = new_simulation(params, species, arch=arch, seed=plan.seeds[0], threads=threads, mode=mode,
                         replica_params=replica_params)
    sim.set_state(position=position, velocity=velocity, angular_velocity=np.zeros((R, N, 3)),
                  rolling=np.zeros((R, N), dtype=bool))
    sim.reset_energy_books()
    return Prepared(sim, start.spacing, max_overlap(position, active, params), kinetic)


__all__ = ["Prepared", "equilibration_params", "new_simulation", "prepare"]
