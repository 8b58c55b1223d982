"""The start protocol on the engine (MODEL.md section 9): a frictionless, undriven equilibration,
then species and a fresh driven Simulation; the settled pack stays below the overlap guard."""

import numpy as np
import pytest

from taichi_seg.params import ROUGH, SMOOTH
from taichi_seg.scenarios import resolve
from taichi_seg.scenarios.builders import max_overlap
from taichi_seg.scenarios.protocol import equilibration_params

#: A C1 with a tenth of the area (L/5 x W/2) and a tenth of the spheres: the same ~80 % cover.
SMALL_C1 = {"box.length": 0.2873 / 5, "box.width": 0.1123 / 2}


def test_equilibration_is_frictionless_and_undriven():
    """MODEL.md §9 step 2: no drive, every friction coefficient zero, the slope kept."""
    p = resolve("c2", variant="no-sliding").params()
    q = equilibration_params(p)
    assert q.drive.amplitude == 0.0 and q.substrate.sliding
    assert all(getattr(s, k) == 0.0 for s in q.species for k in ("mu_s", "mu_k", "mu_r"))
    assert q.hill.height == p.hill.height  # the slope stays on


@pytest.mark.slow  # ~25 s: equilibrates the full 2000-sphere C1 (CI runs it in the slow pass)
def test_c1_overlaps_below_guard_after_equilibration():
    """A tenth of C1 (200 spheres, same cover) settles 0.3 s on the engine without tripping the guard
    (MODEL.md §9), rough left of smooth, every spin zero at t = 0."""
    pytest.importorskip("taichi")
    from taichi_seg.scenarios.protocol import prepare

    plan = resolve("c1", overrides=SMALL_C1, n_smooth=100, n_rough=100, equilibration=0.3)
    params = plan.params()
    prepared = prepare(plan, params, arch="cpu", threads=1)
    snap = prepared.simulation.snapshot()
    guard = params.numerics.max_overlap
    assert prepared.overlap_after_equilibration[0] < guard
    assert max_overlap(snap.position, snap.active, params)[0] < guard
    x, sp = snap.position[0, :, 0], snap.species[0]
    assert x[sp == ROUGH].max() <= x[sp == SMOOTH].min()
    assert np.all(snap.angular_velocity == 0.0) and snap.time == 0.0


@pytest.mark.slow
def test_full_c1_equilibration_overlaps_below_guard():
    """The whole C1 pack (2000 spheres) settles below the overlap guard (MODEL.md §9)."""
    from taichi_seg.scenarios.protocol import prepare

    plan = resolve("c1")
    params = plan.params()
    prepared = prepare(plan, params, arch="cpu")
    assert prepared.overlap_after_equilibration[0] < params.numerics.max_overlap
