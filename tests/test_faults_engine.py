"""Faults in the engine (issue 11 items 4, 5, 6, 8, 12): coincident spheres, a non-sticky guard
error, a failed CUDA request, a field past the machine's memory (tiny Simulations)."""


import numpy as np
import pytest

from taichi_seg.errors import ConfigError
from taichi_seg.params import load_params


# ---- items 4, 5, 6, 12: the engine -------------------------------------------------------------------
def _frictionless():
    o = {f"species.{s}.{k}": 0.0 for s in ("smooth", "rough") for k in ("mu_s", "mu_k", "mu_r")}
    return load_params("c1", {**o, "drive.amplitude": 0.0})


def test_engine_faults():
    pytest.importorskip("taichi")
    import taichi_seg as ts
    from taichi_seg import runtime

    p = _frictionless()
    d = p.spheres.diameter
    sim = ts.Simulation(p, np.zeros((1, 3), int), threads=1, mode="serial")
    good = np.array([[(0.05, 0.05), (0.05 + 1.5 * d, 0.05), (0.1, 0.08)]])
    # item 4: coincident spheres are a clear error at set_state ...
    with pytest.raises(ConfigError, match="spheres 0 and 2 of replica 0 are at the same position"):
        sim.set_state(position=np.array([[(0.05, 0.05), (0.07, 0.05), (0.05, 0.05)]]))
    # ... and, reached any other way, an overlap of the whole diameter for the guard
    sim.set_state(position=good)
    sim.x.from_numpy(np.array([[(0.05, 0.05), (0.05, 0.05), (0.1, 0.08)]]))
    sim._invalidate_lists()
    with pytest.raises(ts.SimulationError, match="overlap 1 d") as info:
        sim.step(1)
    # item 12: dt = t_c / 50 is not the cause, so no dt hint
    assert "smaller numerics.dt" not in str(info.value) and "state given" in str(info.value)
    # item 5: the error is not sticky: a good state runs on
    sim.set_state(position=good, velocity=np.zeros((1, 3, 2)))
    t0 = sim.time
    sim.run(0.01)
    assert sim.time > t0 and np.allclose(sim.snapshot().position, good)
    # item 6: a failed CUDA request leaves the CPU runtime (and this Simulation) alive
    if not runtime.cuda_available():
        with pytest.raises(ConfigError, match="CUDA was requested"):
            ts.Simulation(p, np.zeros((1, 3), int), arch="cuda")
        sim.step(1)
    # item 8 (engine side): a field past the machine's memory is refused before Taichi allocates
    with pytest.raises(ConfigError, match="numerics.cell_capacity"):
        ts.Simulation(load_params("c2", {"numerics.cell_capacity": 200_000_000}), np.zeros((4, 100), int))
