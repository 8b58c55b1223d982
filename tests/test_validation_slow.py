"""Long physics validations (opt-in: ``pytest -m slow``). CI runs them in a bounded form
(``TAICHI_SEG_CI=1`` shortens the simulated times); the full form is for release checks."""

import os

import numpy as np
import pytest

import taichi_seg as ts
from engine_helpers import flat, random_pack, rolling_spin

pytestmark = pytest.mark.slow
CI = os.environ.get("TAICHI_SEG_CI") == "1"
D = 4.05e-3


def test_long_driven_c2_energy_books_balance():
    """20 s (CI: 4 s) of the driven C2 plate with 100 spheres: the energy books close to 1 % of
    the work done, with no drift of the residual as the run goes on (MODEL.md 7)."""
    seconds = 4.0 if CI else 20.0
    p = ts.load_params("c2")
    rng = np.random.default_rng(11)
    pos = random_pack(100, (p.box.length, p.box.width), D, rng, fill_x=0.15)[None]
    sim = ts.Simulation(p, rng.integers(0, 2, (1, 100)))
    sim.set_state(position=pos, velocity=rng.normal(0, 0.05, (1, 100, 2)))
    sim.reset_energy_books()
    residuals, works = [], []

    def sample(s):
        snap = s.snapshot()
        residuals.append(snap.energy_residual[0])
        works.append(snap.work_drive[0] + snap.work_gravity[0] + snap.total_dissipation[0])

    sim.run(seconds, callback=sample, every=seconds / 8)
    scale = max(np.abs(works))
    assert max(np.abs(residuals)) < 1e-2 * scale


def test_t7_head_on_rolling_collision_over_speeds():
    """T7 at V = 0.05, 0.1, 0.2, 0.4 m/s (one replica each): v1 = [2 + 2.5(1-e)] V/7,
    v2 = 2.5 (1+e) V/7 to 1.5 % of V (MODEL.md 11)."""
    speeds = np.array([0.05, 0.1, 0.2, 0.4])
    e = 0.90
    p = flat({"species.smooth.mu_r": 0.0})
    n = len(speeds)
    pos = np.zeros((n, 2, 2))
    pos[:, 0] = (0.1 - D - 1e-5, 0.05)
    pos[:, 1] = (0.1, 0.05)
    vel = np.zeros((n, 2, 2))
    vel[:, 0, 0] = speeds
    spin = np.zeros((n, 2, 3))
    spin[:, 0] = [rolling_spin((v, 0.0), p.spheres.radius) for v in speeds]
    sim = ts.Simulation(p, np.zeros((n, 2), int))
    sim.set_state(position=pos, velocity=vel, angular_velocity=spin, rolling=np.ones((n, 2), bool))
    sim.run(0.3)
    s = sim.snapshot()
    assert s.rolling.all()
    assert np.all(np.abs(s.velocity[:, 0, 0] - (2 + 2.5 * (1 - e)) * speeds / 7) < 0.015 * speeds)
    assert np.all(np.abs(s.velocity[:, 1, 0] - 2.5 * (1 + e) * speeds / 7) < 0.015 * speeds)
