"""Sphere-substrate physics against the analytic cases of MODEL.md section 11 (T1-T5)."""

import math

import numpy as np
import pytest

from engine_helpers import G, flat, rolling_spin, single


def test_t1_slide_to_roll_at_five_sevenths():
    """T1 (MODEL.md 3.2): v0, w0 = 0 slides for t* = 2 v0/(7 mu_k g), then rolls at 5/7 v0.

    The velocity-level projection conserves the angular momentum about the contact point exactly,
    so v_f = 5/7 v0 holds to round-off; t* and the slide distance are resolved to one step.
    """
    mu_k, v0 = 0.10, 0.10
    p = flat({"species.smooth.mu_k": mu_k, "species.smooth.mu_r": 0.0})
    sim = single(p, (0.05, 0.05), v=(v0, 0.0))
    dt = sim.dt
    t_star = 2 * v0 / (7 * mu_k * G)
    x0 = 0.05
    e0 = sim.snapshot().kinetic[0]
    steps = int(0.95 * t_star / dt)  # still sliding: step there in one launch, then one by one
    sim.step(steps)
    assert not sim.snapshot().rolling[0, 0], "rolled before 0.95 t*"
    while not sim.snapshot().rolling[0, 0]:
        sim.step(1)
        steps += 1
        assert steps < 2 * t_star / dt, "never started rolling"
    snap = sim.snapshot()
    assert abs(steps * dt - t_star) <= 1.01 * dt
    assert snap.velocity[0, 0, 0] == pytest.approx(5 / 7 * v0, rel=1e-9)
    assert snap.kinetic[0] / e0 == pytest.approx(5 / 7, rel=1e-9)
    slide = 12 * v0**2 / (49 * mu_k * G)
    assert snap.position[0, 0, 0] - x0 == pytest.approx(slide, abs=v0 * dt)
    # the energy lost is booked as substrate dissipation, exactly
    assert snap.dissipation["substrate"][0] == pytest.approx(e0 - snap.kinetic[0], rel=1e-9)


@pytest.mark.parametrize("convention,factor", [("deceleration", 1.0), ("force", 5 / 7)])
def test_t2_rolling_friction_deceleration_and_stop(convention, factor):
    """T2 (MODEL.md 3.3): a rolling sphere decelerates at mu_r g ("deceleration") or
    (5/7) mu_r g ("force"), and stops exactly instead of reversing."""
    mu_r, v0 = 4e-3, 0.02
    p = flat({"species.smooth.mu_r": mu_r, "substrate.rolling_friction": convention})
    sim = single(p, (0.05, 0.05), v=(v0, 0.0), w=rolling_spin((v0, 0.0), p.spheres.radius), rolling=True)
    a = factor * mu_r * G
    sim.run(0.2)
    snap = sim.snapshot()
    t = snap.time  # whole steps
    assert snap.rolling[0, 0]
    assert snap.velocity[0, 0, 0] == pytest.approx(v0 - a * t, rel=1e-6)
    # translational energy lost per distance: mu_r m g (deceleration) or 5/7 of it (force);
    # the total (with rotation) is (7/5) of that: mu_r m g exactly in the force convention.
    m = p.spheres.mass
    dx = snap.position[0, 0, 0] - 0.05
    e_trans = 0.5 * m * (v0**2 - snap.velocity[0, 0, 0] ** 2)
    assert e_trans / dx == pytest.approx(factor * mu_r * m * G, rel=1e-3)
    sim.run(v0 / a - t + 0.05)
    snap = sim.snapshot()
    # stopped, to round-off (the clamped step leaves ~1e-16 v, which then decays), not reversed
    assert abs(snap.velocity[0, 0, 0]) < 1e-12 * v0
    assert abs(snap.angular_velocity[0, 0, 1]) < 1e-12 * v0 / p.spheres.radius
    assert snap.energy_residual[0] == pytest.approx(0.0, abs=1e-9 * m * v0**2)


def _plate(mu_s, mu_k=None):
    o = {"drive.amplitude": 0.018, "drive.frequency": 1.339, "species.smooth.mu_s": mu_s,
         "species.smooth.mu_r": 0.0}
    if mu_k is not None:
        o["species.smooth.mu_k"] = mu_k
    return flat(o)


def _track_plate(sim, seconds, samples):
    times, vx, rolling = [], [], []

    def obs(s):
        snap = s.snapshot()
        times.append(snap.time)
        vx.append(snap.velocity[0, 0, 0])
        rolling.append(bool(snap.rolling[0, 0]))

    sim.run(seconds, callback=obs, every=seconds / samples)
    return np.array(times), np.array(vx), np.array(rolling)


def test_t3_two_sevenths_plate_rule():
    """T3 (MODEL.md 3.4): a sphere at rest on the plate at Gamma = 0.13 never slides, and
    v + (5/7) V_s stays constant (lab frame: it follows 2/7 of the plate's velocity)."""
    p = _plate(0.33)
    sim = single(p, (0.1, 0.05), rolling=True)
    a_om = p.drive.amplitude * p.drive.omega
    t, vx, rolling = _track_plate(sim, 1.5, 150)
    assert rolling.all()
    invariant = vx + 5 / 7 * a_om * np.cos(p.drive.omega * t)
    # V_s(0) = A omega: the invariant is 5/7 A omega; drift bound ~ A omega * omega dt
    assert np.max(np.abs(invariant - 5 / 7 * a_om)) < 1e-3 * a_om


@pytest.mark.parametrize("mu_s,slides", [(0.02, True), (0.045, False)])
def test_t4_sliding_threshold_on_the_plate(mu_s, slides):
    """T4 (MODEL.md 3.4): rolling needs (2/7) A w^2 <= mu_s g, i.e. mu_s >= (2/7) Gamma = 0.0371."""
    p = _plate(mu_s, mu_k=min(mu_s, 0.02))
    assert (mu_s < 2 / 7 * p.drive.gamma) == slides
    sim = single(p, (0.1, 0.05), rolling=True)
    _, _, rolling = _track_plate(sim, 1.5, 300)
    assert (not rolling.all()) == slides


def test_t5_incline_rolls_at_five_sevenths_g_sin_theta():
    """T5 (MODEL.md 6): rolling down the hill's left slope accelerates at (5/7) g sin(theta)."""
    p = flat({"species.smooth.mu_r": 0.0}, config="c2")
    sin_t = p.left_slope / math.sqrt(1 + p.left_slope**2)
    sim = single(p, (0.1, 0.05), rolling=True)
    sim.run(0.3)
    snap = sim.snapshot()
    assert snap.rolling[0, 0]
    assert snap.velocity[0, 0, 0] == pytest.approx(-5 / 7 * G * sin_t * snap.time, rel=1e-6)
    # work by gravity equals the kinetic energy gained (no dissipation while rolling, up to O(dt^2))
    assert snap.work_gravity[0] == pytest.approx(snap.kinetic[0], rel=1e-4)


def test_t5_right_slope_rolls_down_at_five_sevenths_g_sin_theta_r():
    """T5 (MODEL.md 6) right of the crest: the steeper plane (gradient -s_R) accelerates a rolling
    sphere towards +x at (5/7) g sin(theta_R), and the load is m g cos(theta_R)."""
    p = flat({"species.smooth.mu_r": 0.0}, config="c2")
    assert p.right_slope > p.left_slope > 0
    sin_r = p.right_slope / math.sqrt(1 + p.right_slope**2)
    sim = single(p, (p.crest_x + 0.01, 0.05), rolling=True)
    sim.run(0.2)
    snap = sim.snapshot()
    assert snap.rolling[0, 0] and snap.position[0, 0, 0] > p.crest_x
    assert snap.velocity[0, 0, 0] == pytest.approx(5 / 7 * G * sin_r * snap.time, rel=1e-6)
    assert snap.work_gravity[0] == pytest.approx(snap.kinetic[0], rel=1e-4)


def test_t5_incline_slides_when_too_steep_for_static_friction():
    """T5: a sphere slides down when tan(theta) > (7/2) mu_s (here 0.0153 > 0.0105)."""
    p = flat({"species.smooth.mu_s": 0.003, "species.smooth.mu_k": 0.003, "species.smooth.mu_r": 0.0},
             config="c2")
    assert p.left_slope > 3.5 * 0.003
    sim = single(p, (0.1, 0.05), rolling=True)
    sim.run(0.05)
    assert not sim.snapshot().rolling[0, 0]


def test_no_sliding_ablation_never_slides():
    """substrate.sliding = false: the no-slip impulse is never capped, even in a hard kick."""
    p = flat({"substrate.sliding": False, "species.smooth.mu_r": 0.0})
    sim = single(p, (0.05, 0.05), v=(0.1, 0.0))
    sim.step(1)
    snap = sim.snapshot()
    assert snap.rolling[0, 0]
    assert snap.velocity[0, 0, 0] == pytest.approx(5 / 7 * 0.1, rel=1e-12)
