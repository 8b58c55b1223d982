"""The stability guards (MODEL.md section 7, step 4): error flags the kernels raise, and their messages.

A kernel that meets a state the model cannot continue from (an overlap past
``numerics.max_overlap``, a sphere outside the box, a non-finite value, a full neighbour cell or
Verlet list) calls :meth:`Guards.flag`; the first error of a replica wins and that replica stops
advancing. Between launches the host reads the flags (:meth:`Guards.first_error`) and turns the
first one into a :class:`taichi_seg.errors.SimulationError` whose one-line message comes from
:data:`MESSAGES`, the table below: what happened, where, and what to change.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import taichi as ti

#: Error codes set by the kernels (0: no error).
NAN, OVERLAP, CELL, NEIGHBOUR, OUTSIDE = 1, 2, 3, 4, 5

#: numerics.dt coarser than collision_time / this is a plausible cause of a guard error
#: (the default is collision_time / 50, MODEL.md section 7).
COARSE_DT = 20.0

#: The reference profile's stiffness [m g / d]; softer packs overlap more under the plate's load.
REFERENCE_K_MGD = 1.0e4

#: code -> message template. Fields: value (the flagged number), d [m], where ("replica r, sphere
#: i, t = ... s (step n)"), hint (the numerics hint, :func:`numerics_hint`), the capacities.
MESSAGES = {
    OVERLAP: "overlap {overlap_d:.3g} d exceeds numerics.max_overlap = {max_overlap_d:.3g} d at {where}{hint}",
    NAN: "non-finite position or velocity at {where}{hint}",
    OUTSIDE: "sphere left the box (x = {value:.4g} m) at {where}{hint}",
    CELL: ("neighbour cell overflow ({count} spheres > numerics.cell_capacity = {cell_cap}) at {where}; "
           "raise numerics.cell_capacity"),
    NEIGHBOUR: ("Verlet list overflow ({count} partners > numerics.neighbour_capacity = {nbr_cap}) at "
                "{where}; raise numerics.neighbour_capacity"),
}


@dataclass(frozen=True)
class GuardError:
    """The first error of the first failed replica, as the host reads it."""

    replica: int
    code: int
    sphere: int
    step: int
    value: float


def numerics_hint(code: int, dt: float, collision_time: float, stiffness: float, k_mgd: float) -> str:
    """What to change when a guard trips: a finer dt if the contact is under-resolved, else the
    state or the parameters, or a stiffer contact when an overlap comes from a soft one."""
    per_contact = collision_time / dt
    if per_contact < COARSE_DT:
        return f"; try a smaller numerics.dt (now {dt:.3g} s, collision_time / {per_contact:.3g})"
    if code == OVERLAP and k_mgd < 0.99 * REFERENCE_K_MGD:
        # overlap ~ load / k: a pack pressed by the plate overlaps more the softer the contact
        mgd = f"{k_mgd:.3g}".replace("e+0", "e").replace("e+", "e")
        return (f"; the contacts are soft (contact.stiffness = {stiffness:.4g} N/m = {mgd} m g/d; the "
                f"reference profile has 1e4 m g/d) and overlaps grow as load / k: use a stiffer "
                f"contact.stiffness or numerics.profile = \"reference\"")
    return (f"; numerics.dt = {dt:.3g} s already resolves a contact ({per_contact:.3g} steps), so look at "
            f"the state given (overlapping or too fast spheres) or the parameters")


def message(e: GuardError, *, dt: float, d: float, max_overlap: float, cell_cap: int, nbr_cap: int,
            collision_time: float, stiffness: float, k_mgd: float) -> str:
    """The one-line message of :data:`MESSAGES` for error ``e`` (lengths in m, dt in s)."""
    t = e.step * dt
    where = f"replica {e.replica}, sphere {e.sphere}, t = {t:.6g} s (step {e.step})"
    # a count only for the capacity errors: the NaN guard's value is often NaN or inf
    count = int(e.value) if e.code in (CELL, NEIGHBOUR) else None
    return MESSAGES[e.code].format(
        value=e.value, count=count, overlap_d=e.value / d, max_overlap_d=max_overlap / d, where=where,
        hint=numerics_hint(e.code, dt, collision_time, stiffness, k_mgd), cell_cap=cell_cap, nbr_cap=nbr_cap)


@ti.data_oriented
class Guards:
    """Per-replica error flags: code, sphere, step and the flagged value (first error wins)."""

    def __init__(self, n_replicas: int):
        self.err = ti.field(ti.i32, shape=n_replicas)
        self.err_sphere = ti.field(ti.i32, shape=n_replicas)
        self.err_step = ti.field(ti.i64, shape=n_replicas)
        self.err_value = ti.field(ti.f64, shape=n_replicas)

    @ti.func
    def flag(self, r, code, i, value):
        """Record error ``code`` of sphere i with ``value`` unless replica r has one already."""
        if self.err[r] == 0:
            self.err[r] = code
            self.err_sphere[r] = i
            self.err_value[r] = value

    def clear(self) -> None:
        """Forget every replica's error (a new state was given)."""
        self.err.fill(0)
        self.err_step.fill(0)

    def first_error(self) -> GuardError | None:
        """The error of the lowest failed replica, or None."""
        err = self.err.to_numpy()
        if not err.any():
            return None
        r = int(np.flatnonzero(err)[0])
        return GuardError(replica=r, code=int(err[r]), sphere=int(self.err_sphere.to_numpy()[r]),
                          step=int(self.err_step.to_numpy()[r]), value=float(self.err_value.to_numpy()[r]))
