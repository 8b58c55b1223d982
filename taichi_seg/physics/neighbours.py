"""The neighbour structure (MODEL.md section 7): a cell list that builds a Verlet list per sphere.

Each replica's box is cut into ``ncx x ncy`` cells at least one list cut-off ``(1 + skin) d`` wide.
A build bins every active sphere into its cell, then lists for each sphere the partners within the
cut-off among the 3 x 3 cells around it (across the transverse seam when the box is periodic),
and remembers where each sphere was (``x_ref``). The lists stay valid until some sphere has moved
more than half the skin from there: :meth:`Neighbours.check_moved` then asks for a rebuild at the
start of the next step. A full cell or a full list is a guard error, never a silently dropped pair.

Two list kinds: the *half* list (each pair once, partner j > i; the serialized modes scatter each
pair force to both spheres) and the *full* list (each pair from both sides; mode "particles"
gathers per sphere). The lists are part of the state (checkpoints hold them), which keeps resumed
runs bit-identical.
"""

from __future__ import annotations

import numpy as np
import taichi as ti

from ..errors import ConfigError
from . import guards as _guards

#: Fields of the structure that a checkpoint holds (with these names in the state dict).
STATE_FIELDS = ("nbr", "nbr_count", "x_ref", "need_rebuild")


def list_cutoff(diameter: float, skin: float) -> float:
    """The Verlet list's reach (1 + skin) d [m], also the smallest cell width."""
    return (1.0 + skin) * diameter


def check_box(width: float, periodic: bool, diameter: float, skin: float, source: str = "") -> None:
    """The 3-cell check: a periodic box needs 3 cells across, else the 3 x 3 stencil would visit a
    cell twice. Raises ConfigError. The engine calls it before it allocates any field, so
    :class:`Neighbours` itself does not check again."""
    cutoff = list_cutoff(diameter, skin)
    if periodic and max(1, int(width / cutoff)) < 3:
        raise ConfigError(f"{source}: box.width must be at least 3 list cut-offs "
                          f"({3 * cutoff:.4g} m) with periodic transverse boundaries")


@ti.data_oriented
class Neighbours:
    """Cell list and Verlet lists of R replicas of N spheres whose centres are ``x`` (R, N) vec2.

    Args:
        x, active: the engine's position [m] and active-flag fields, read by the builds.
        guards: the :class:`.guards.Guards` that overflows are reported to.
        length, width: the box [m]; periodic: transverse boundaries periodic (y wraps at ``width``).
        diameter: d [m]; skin: the list's extra reach [d]; cell_capacity, neighbour_capacity: slots.
        half_list: each pair once (j > i) rather than from both sides.

    The box must pass :func:`check_box` (the engine checks it before allocating).
    """

    def __init__(self, x, active, guards, *, length: float, width: float, periodic: bool, diameter: float,
                 skin: float, cell_capacity: int, neighbour_capacity: int, half_list: bool):
        R, N = x.shape
        self.x, self.active, self.guards = x, active, guards
        self.R, self.N = R, N
        self.length, self.width, self.periodic = length, width, periodic
        self.cutoff = list_cutoff(diameter, skin)
        self.half_skin2 = (0.5 * skin * diameter) ** 2
        self.cell_cap = cell_capacity
        self.nbr_cap = neighbour_capacity
        self.half_list = half_list
        self.ncx = max(1, int(length / self.cutoff))
        self.ncy = max(1, int(width / self.cutoff))
        self.cell_w = length / self.ncx
        self.cell_h = width / self.ncy
        self.cell_count = ti.field(ti.i32, shape=(R, self.ncx, self.ncy))
        self.cell_items = ti.field(ti.i32, shape=(R, self.ncx, self.ncy, self.cell_cap))
        self.nbr = ti.field(ti.i32, shape=(R, N, self.nbr_cap))
        self.nbr_count = ti.field(ti.i32, shape=(R, N))
        self.x_ref = ti.Vector.field(2, float, shape=(R, N))
        self.need_rebuild = ti.field(ti.i32, shape=R)

    def state_fields(self) -> dict:
        """name -> field of :data:`STATE_FIELDS`."""
        return {name: getattr(self, name) for name in STATE_FIELDS}

    def invalidate(self) -> None:
        """Ask every replica to rebuild before its next step."""
        self.need_rebuild.fill(1)

    # ---- geometry --------------------------------------------------------------------------------
    @ti.func
    def min_image(self, dr):
        """The separation ``dr`` (vec2 [m]) by the nearest image across the periodic seam."""
        if ti.static(self.periodic):
            dr[1] -= self.width * ti.round(dr[1] / self.width)
        return dr

    @ti.func
    def cell_of(self, p):
        """Cell (cx, cy) of a centre p [m], clamped to the grid (y wrapped when periodic)."""
        cx = ti.min(ti.max(ti.cast(ti.floor(p[0] / self.cell_w), ti.i32), 0), self.ncx - 1)
        y = p[1]
        if ti.static(self.periodic):
            y -= self.width * ti.floor(y / self.width)
        cy = ti.min(ti.max(ti.cast(ti.floor(y / self.cell_h), ti.i32), 0), self.ncy - 1)
        return cx, cy

    # ---- the build: clear, bin, list -------------------------------------------------------------
    @ti.func
    def clear_cell(self, r, cx, cy):
        self.cell_count[r, cx, cy] = 0

    @ti.func
    def bin_sphere(self, r, i):
        """Put sphere i into its cell; an overflowing cell is an error, never a silent drop."""
        if self.active[r, i] == 1:
            cx, cy = self.cell_of(self.x[r, i])
            slot = ti.atomic_add(self.cell_count[r, cx, cy], 1)
            if slot < self.cell_cap:
                self.cell_items[r, cx, cy, slot] = i
            else:
                self.guards.flag(r, _guards.CELL, i, slot + 1)

    @ti.func
    def build_list(self, r, i):
        """Verlet list of sphere i: partners within (1 + skin) d (only j > i for a half list)."""
        count = 0
        if self.active[r, i] == 1:
            xi = self.x[r, i]
            cx, cy = self.cell_of(xi)
            for ox, oy in ti.static(ti.ndrange((-1, 2), (-1, 2))):
                qx = cx + ox
                qy = cy + oy
                if ti.static(self.periodic):
                    qy = (qy + self.ncy) % self.ncy
                if 0 <= qx < self.ncx and 0 <= qy < self.ncy:
                    for q in range(ti.min(self.cell_count[r, qx, qy], self.cell_cap)):
                        j = self.cell_items[r, qx, qy, q]
                        take = j != i
                        if ti.static(self.half_list):
                            take = j > i
                        if take:
                            dr = self.min_image(xi - self.x[r, j])
                            if dr.dot(dr) < self.cutoff * self.cutoff:
                                if count < self.nbr_cap:
                                    self.nbr[r, i, count] = j
                                else:
                                    self.guards.flag(r, _guards.NEIGHBOUR, i, count + 1)
                                count += 1
            self.x_ref[r, i] = xi
        self.nbr_count[r, i] = ti.min(count, self.nbr_cap)

    @ti.func
    def build_serial(self, r):
        """The whole build of replica r in serialized loops (modes "serial" and "replicas")."""
        for cx, cy in ti.ndrange(self.ncx, self.ncy):
            self.clear_cell(r, cx, cy)
        for i in range(self.N):
            self.bin_sphere(r, i)
        for i in range(self.N):
            self.build_list(r, i)
        self.need_rebuild[r] = 0

    @ti.func
    def check_moved(self, r, i, x_new):
        """The list check: ask for a rebuild once sphere i is more than half the skin from x_ref."""
        disp = self.min_image(x_new - self.x_ref[r, i])
        if disp.dot(disp) > self.half_skin2:
            self.need_rebuild[r] = 1

    @ti.kernel
    def rebuild_all(self):
        """Build every replica's lists now (serialized)."""
        ti.loop_config(serialize=True)
        for r in range(self.R):
            self.build_serial(r)

    # ---- for tests and diagnostics ---------------------------------------------------------------
    def pairs_in_contact(self, diameter: float) -> list[set[tuple[int, int]]]:
        """Per replica, the pairs (i < j) the current lists hold at a distance below ``diameter``.

        Reads the lists as they are: call :meth:`rebuild_all` first for lists of the current x.
        """
        x = self.x.to_numpy().astype(np.float64)
        nbr, count = self.nbr.to_numpy(), self.nbr_count.to_numpy()
        out = []
        for r in range(self.R):
            pairs = set()
            for i in range(self.N):
                for j in nbr[r, i, :count[r, i]]:
                    dr = x[r, i] - x[r, j]
                    if self.periodic:
                        dr[1] -= self.width * np.round(dr[1] / self.width)
                    if dr @ dr < diameter**2:
                        pairs.add((min(i, int(j)), max(i, int(j))))
            out.append(pairs)
        return out
