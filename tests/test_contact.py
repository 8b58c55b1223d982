"""Sphere-sphere and sphere-wall collisions against MODEL.md section 11 (T6-T9, T11)."""

import numpy as np
import pytest

from engine_helpers import flat, frictionless, impact_parameter_sweep, pair, rolling_spin, single

D = 4.05e-3  # sphere diameter of the shipped configs [m]


def _gap(sim):
    return np.linalg.norm(np.subtract(*sim.snapshot().position[0]))


def _run_until_apart(sim, max_steps=2000):
    """Step until the two spheres touch, then until they no longer overlap."""
    steps = 0
    while _gap(sim) >= D:
        sim.step(1)
        steps += 1
        assert steps < max_steps
    while True:
        sim.step(1)
        steps += 1
        x = sim.snapshot().position[0]
        if np.linalg.norm(x[0] - x[1]) >= D:
            return steps
        assert steps < max_steps


@pytest.mark.parametrize("e", [0.90, 0.9**0.5])
def test_t6_normal_restitution(e):
    """T6 (MODEL.md 4.1): a head-on pair on a frictionless substrate rebounds with e within 0.5 %
    at dt = t_c / 50 (the prototype measured 0.9506 for 0.9487)."""
    p = frictionless({"contact.restitution": e})
    v = 0.05
    sim = pair(p, (0.1 - 0.5 * D - 1e-6, 0.05), (0.1 + 0.5 * D + 1e-6, 0.05), (v, 0.0), (-v, 0.0))
    _run_until_apart(sim)
    vel = sim.snapshot().velocity[0]
    e_measured = -(vel[0, 0] - vel[1, 0]) / (2 * v)
    assert e_measured == pytest.approx(e, rel=5e-3)
    assert vel[:, 1] == pytest.approx([0.0, 0.0], abs=1e-15)


def test_t7_rolling_sphere_hits_resting_sphere_head_on():
    """T7 (MODEL.md 3.2, 11): after both return to rolling, v1 = [2 + 2.5(1-e)] V/7 and
    v2 = 2.5 (1+e) V/7; 56.4 % of the kinetic energy is kept at e = 0.9."""
    e, big_v = 0.90, 0.10
    p = flat({"species.smooth.mu_r": 0.0, "contact.restitution": e})
    r = p.spheres.radius
    sim = pair(p, (0.1 - D - 1e-5, 0.05), (0.1, 0.05), (big_v, 0.0), (0.0, 0.0),
               w1=rolling_spin((big_v, 0.0), r), rolling=(True, True))
    e0 = sim.snapshot().kinetic[0]
    sim.run(0.15)  # sliding lasts ~2u/(7 mu_k g) < 0.03 s
    snap = sim.snapshot()
    assert snap.rolling[0].all()
    v1, v2 = snap.velocity[0, :, 0]
    # 1.5 % of V: finite contact time and the sliding during it (prototype: 0.7 % at V = 0.75 sqrt(gd))
    assert v1 == pytest.approx((2 + 2.5 * (1 - e)) * big_v / 7, abs=0.015 * big_v)
    assert v2 == pytest.approx(2.5 * (1 + e) * big_v / 7, abs=0.015 * big_v)
    assert snap.kinetic[0] / e0 == pytest.approx(0.564, abs=0.01)
    # most of the loss is sliding on the substrate (PB00: 5-6x the inelastic loss)
    assert snap.dissipation["substrate"][0] > 3 * snap.dissipation["normal"][0]


def test_t8_rolling_sphere_into_a_wall():
    """T8 (MODEL.md 5): a rolling sphere hitting a wall head-on ends rolling at (2 - 5e) V/7,
    keeping 12.8 % of its energy at e = 0.9 (the EPL's "could reach 80 %" sliding loss)."""
    e, big_v = 0.90, 0.10
    p = flat({"species.smooth.mu_r": 0.0, "contact.restitution": e})
    r = p.spheres.radius
    length = p.box.length
    sim = single(p, (length - r - 1e-5, 0.05), v=(big_v, 0.0), w=rolling_spin((big_v, 0.0), r), rolling=True)
    e0 = sim.snapshot().kinetic[0]
    sim.run(0.15)
    snap = sim.snapshot()
    assert snap.rolling[0, 0]
    assert snap.velocity[0, 0, 0] == pytest.approx((2 - 5 * e) * big_v / 7, abs=0.015 * big_v)
    assert snap.kinetic[0] / e0 == pytest.approx(((2 - 5 * e) ** 2 / 49) * 7 / 5 * 5 / 7 * 1.0, abs=0.01)


def test_t9_oblique_pair_conserves_momentum_and_angular_momentum():
    """T9 (MODEL.md 4.2): with spin and nu_k = 0.3 on a frictionless substrate, linear momentum is
    conserved to round-off and L_z = sum m (x v_y - y v_x) + I w_z to 1e-3 (the lever arm is R
    while the centres are d - delta apart; prototype: 1.4e-4)."""
    p = frictionless({"contact.sphere_friction": 0.3})
    m, inertia = p.spheres.mass, p.spheres.inertia
    sim = pair(p, (0.1, 0.05), (0.1 + 0.8 * D, 0.05 + 0.7 * D), (0.08, 0.01), (-0.03, -0.02),
               w1=(0.0, 0.0, 40.0), w2=(0.0, 0.0, -15.0))

    def invariants():
        s = sim.snapshot()
        x, v, w = s.position[0], s.velocity[0], s.angular_velocity[0]
        mom = m * v.sum(axis=0)
        lz = np.sum(m * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0]) + inertia * w[:, 2])
        return mom, lz, s

    # start just before contact
    sim.set_state(position=[[(0.1, 0.05), (0.1 + 0.6 * D, 0.05 + 0.8 * D + 1e-6)]])
    mom0, lz0, _ = invariants()
    sim.run(0.01)
    mom1, lz1, s = invariants()
    assert s.dissipation["tangential"][0] > 0, "the contact must have happened, with friction"
    assert np.allclose(mom1, mom0, rtol=0, atol=1e-12 * np.abs(mom0).max())
    scale = m * 0.1 * np.abs(s.position[0]).max() + inertia * 40.0
    assert abs(lz1 - lz0) < 1e-3 * scale
    # collisions never change the horizontal-axis spins (MODEL.md 4.2)
    assert np.all(s.angular_velocity[0, :, :2] == 0.0)


def test_t11_oblique_rolling_collision_follows_the_5v_plus_2v_rule():
    """T11 (MODEL.md 3.2): after an oblique collision (b = d/2), each sphere ends rolling at
    v_f = (5 v' + 2 v_pre)/7, v' its velocity as the contact ends."""
    big_v = 0.10
    p = flat({"species.smooth.mu_r": 0.0})
    r = p.spheres.radius
    b = 0.5 * D
    x1 = (0.1 - np.sqrt(D**2 - b**2) - 1e-5, 0.05 - b)
    sim = pair(p, x1, (0.1, 0.05), (big_v, 0.0), (0.0, 0.0), w1=rolling_spin((big_v, 0.0), r),
               rolling=(True, True))
    _run_until_apart(sim)
    v_after = sim.snapshot().velocity[0].copy()
    sim.run(0.15)
    snap = sim.snapshot()
    assert snap.rolling[0].all()
    v_pre = np.array([[big_v, 0.0], [0.0, 0.0]])
    expected = (5 * v_after + 2 * v_pre) / 7
    # 5e-3 V: the substrate also acts on the sliding spheres during the 0.45 ms of the contact,
    # which the instantaneous-collision formula ignores (measured 3e-3 V at V = 0.1 m/s)
    assert np.allclose(snap.velocity[0], expected, atol=5e-3 * big_v)


def test_wall_restitution_option_sets_the_wall_bounce():
    """contact.wall_restitution (MODEL.md 10a probe): a frictionless head-on wall bounce keeps e_w.

    2 %: with e_w = 0.5 the damping is 3x that of e = 0.9 at the same dt, and the first-order
    integrator's restitution error grows with it (measured -1 %)."""
    p = frictionless({"contact.wall_restitution": 0.5})
    r = p.spheres.radius
    sim = single(p, (r + 1e-6, 0.05), v=(-0.05, 0.0))
    sim.run(0.005)
    assert sim.snapshot().velocity[0, 0, 0] / 0.05 == pytest.approx(0.5, rel=2e-2)


def test_t10_sliding_losses_dominate_averaged_over_impact_parameter():
    """T10 (MODEL.md 4.1, 11): a rolling sphere hitting a resting one, averaged over impact
    parameter b in [0, d): sliding on the substrate loses 5.4x what the dashpot loses (e = 0.9;
    PB00 measured 5-6x) and 29 % of the energy goes in all. One replica per impact parameter
    (midpoint rule, 24 values); smooth spheres (nu_k = 0), as in the analytic average.
    Tolerance 5 %: finite contact time and the midpoint rule."""
    p = flat({"species.smooth.mu_r": 0.0, "contact.sphere_friction": 0.0})
    sim = impact_parameter_sweep(p, 24, 0.10)
    e0 = sim.snapshot().kinetic
    sim.run(0.2)
    s = sim.snapshot()
    assert s.rolling.all()
    sliding, inelastic = s.dissipation["substrate"].sum(), s.dissipation["normal"].sum()
    assert sliding / inelastic == pytest.approx(5.4, rel=0.05)
    assert (sliding + inelastic) / e0.sum() == pytest.approx(0.29, abs=0.015)
