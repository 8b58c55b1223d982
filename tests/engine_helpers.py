"""Helpers shared by the engine tests: one-line construction of small simulations."""

import numpy as np

import taichi_seg as ts
from taichi_seg.params import GRAVITY


def flat(overrides=None, config="c1"):
    """c1 parameters with the drive off, plus overrides (SI units)."""
    base = {"drive.amplitude": 0.0}
    base.update(overrides or {})
    return ts.load_params(config, base)


def frictionless(overrides=None, config="c1"):
    """No substrate friction at all (mu_s = mu_k = mu_r = 0) and no drive: 'no substrate'."""
    o = {f"species.{s}.{k}": 0.0 for s in ("smooth", "rough") for k in ("mu_s", "mu_k", "mu_r")}
    o.update(overrides or {})
    return flat(o, config)


def single(params, x, v=(0.0, 0.0), w=(0.0, 0.0, 0.0), species=0, rolling=False, **kw):
    """One sphere at x [m] with velocity v [m/s] and spin w [rad/s]."""
    sim = ts.Simulation(params, np.array([[species]]), **kw)
    sim.set_state(position=[[x]], velocity=[[v]], angular_velocity=[[w]], rolling=[[rolling]])
    sim.reset_energy_books()
    return sim


def rolling_spin(v, radius):
    """Spin that makes a sphere with plate-frame velocity v roll without slipping (MODEL.md 3.1)."""
    return (-v[1] / radius, v[0] / radius, 0.0)


def pair(params, x1, x2, v1, v2, w1=(0.0, 0.0, 0.0), w2=(0.0, 0.0, 0.0), rolling=(False, False), **kw):
    sim = ts.Simulation(params, np.array([[0, 0]]), **kw)
    sim.set_state(position=[[x1, x2]], velocity=[[v1, v2]], angular_velocity=[[w1, w2]],
                  rolling=[list(rolling)])
    sim.reset_energy_books()
    return sim


def random_pack(n, box, d, rng, fill_x=1.0, spacing=1.02):
    """n centres on a jittered triangular lattice filling the left ``fill_x`` of the box, no overlaps."""
    length, width = box
    rows = int((width - d) / (spacing * d * np.sqrt(3) / 2)) + 1
    cols = int((fill_x * length - d) / (spacing * d)) + 1
    pts = []
    for c in range(cols):
        for r in range(rows):
            x = 0.5 * d + 0.01 * d + c * spacing * d + (0.5 * spacing * d if r % 2 else 0.0)
            y = 0.5 * d + 0.01 * d + r * spacing * d * np.sqrt(3) / 2
            if x < length - 0.5 * d and y < width - 0.5 * d:
                pts.append((x, y))
    pts = np.array(pts)
    assert len(pts) >= n, f"only {len(pts)} lattice sites for {n} spheres"
    pick = rng.choice(len(pts), n, replace=False)
    jitter = rng.uniform(-0.005, 0.005, (n, 2)) * d
    return pts[pick] + jitter


G = GRAVITY


def impact_parameter_sweep(params, n_b, speed):
    """T10 (MODEL.md 11): one replica per impact parameter b in [0, d) (midpoint rule), a rolling
    sphere at ``speed`` [m/s] heading for a resting one; returns the Simulation, books reset."""
    d, r = params.spheres.diameter, params.spheres.radius
    b = (np.arange(n_b) + 0.5) / n_b * d
    pos = np.zeros((n_b, 2, 2))
    pos[:, 0] = np.stack([0.1 - np.sqrt(d**2 - b**2) - 1e-5, 0.05 - b], axis=1)
    pos[:, 1] = (0.1, 0.05)
    vel = np.zeros((n_b, 2, 2))
    vel[:, 0, 0] = speed
    spin = np.zeros((n_b, 2, 3))
    spin[:, 0] = rolling_spin((speed, 0.0), r)
    sim = ts.Simulation(params, np.zeros((n_b, 2), int))
    sim.set_state(position=pos, velocity=vel, angular_velocity=spin, rolling=np.ones((n_b, 2), bool))
    sim.reset_energy_books()
    return sim
