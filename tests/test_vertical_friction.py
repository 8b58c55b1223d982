"""contact.vertical_friction: pair and wall friction on the full slip of the contact points (MODEL.md 4.3)."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

import taichi_seg as ts
from engine_helpers import flat, frictionless, pair, rolling_spin, single

D = 4.05e-3  # sphere diameter of the shipped configs [m]
ROOT = Path(__file__).resolve().parents[1]


def _digest_module():
    spec = importlib.util.spec_from_file_location("state_digest", ROOT / "benchmarks" / "state_digest.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_option_is_validated_and_off_by_default():
    assert ts.load_params("c2").contact.vertical_friction is False
    assert ts.load_params("c2", {"contact.vertical_friction": True}).contact.vertical_friction is True
    with pytest.raises(ts.ConfigError, match="contact.vertical_friction must be true or false"):
        ts.load_params("c2", {"contact.vertical_friction": "yes"})
    with pytest.raises(ts.ConfigError, match="contact.vertical_friction must be true or false"):
        ts.load_params("c2", {"contact.vertical_friction": 1})


# ---- a rolling sphere into a wall (MODEL.md 4.3, the wall impulse) --------------------------------
@pytest.mark.parametrize("nu_w", [0.02, 0.03])
def test_wall_impact_takes_the_coulomb_spin(nu_w):
    """T14 (MODEL.md 4.3): a sphere rolling at V into a wall head-on slips vertically at V on it; with
    nu_w below gamma_S / omega_0 = ln(1/e)/pi = 0.034 the cap binds through the contact, so the
    impact takes R dw_y / V = (5/2) nu_w (1 + e) of the rolling spin (e as measured). A
    frictionless substrate isolates the wall (otherwise sliding friction also turns the sphere
    during the contact). 1 %: the unclamped |F_N| of the contact's last steps (measured 0.4 %)."""
    big_v = 0.10
    p = frictionless({"contact.vertical_friction": True, "contact.wall_friction": nu_w})
    r, length = p.spheres.radius, p.box.length
    sim = single(p, (length - r - 1e-5, 0.05), v=(big_v, 0.0), w=rolling_spin((big_v, 0.0), r))
    e0 = sim.snapshot().kinetic[0]
    sim.run(0.003)  # the contact lasts t_c = 0.45 ms
    s = sim.snapshot()
    e = -s.velocity[0, 0, 0] / big_v
    taken = (big_v / r - s.angular_velocity[0, 0, 1]) * r / big_v
    assert taken == pytest.approx(2.5 * nu_w * (1 + e), rel=0.01)
    assert s.angular_velocity[0, 0, 0] == 0.0 and s.angular_velocity[0, 0, 2] == 0.0
    # the upward friction (up to nu_w F_N, above m g) held the load at zero for some steps
    assert s.load_lifts[0] > 0
    # books: the integrator's error of a wall bounce, with or without the option (measured 3e-4)
    assert abs(s.energy_residual[0]) < 1e-3 * e0


def test_wall_bounce_then_slide_leaves_faster_with_vertical_friction():
    """T15 (MODEL.md 4.3, and 5, T8): after the slide a sphere that hit a wall rolling at V rolls back
    at v_f = (2 - 5e - 5 nu_w (1+e)) V / 7, where without vertical friction it is (2 - 5e) V / 7
    (T8 in test_contact; e = 0.9, nu_w = 0.02: -0.3843 V against -0.3571 V, 7.6 % faster).
    Tolerance 0.5 % of V: the substrate also acts during the contact while the load is not lifted
    (measured 0.04 % of V; 0.29 % with the option off)."""
    e, nu_w, big_v = 0.90, 0.02, 0.10
    p = flat({"species.smooth.mu_r": 0.0, "contact.vertical_friction": True, "contact.wall_friction": nu_w})
    r, length = p.spheres.radius, p.box.length
    sim = single(p, (length - r - 1e-5, 0.05), v=(big_v, 0.0), w=rolling_spin((big_v, 0.0), r), rolling=True)
    e0 = sim.snapshot().kinetic[0]
    sim.run(0.15)
    s = sim.snapshot()
    assert s.rolling[0, 0]
    v_f = s.velocity[0, 0, 0] / big_v
    assert v_f == pytest.approx((2 - 5 * e - 5 * nu_w * (1 + e)) / 7, abs=5e-3)
    assert v_f < (2 - 5 * e) / 7 - 0.02, "measurably faster than without the option"
    assert abs(s.energy_residual[0]) < 1e-3 * e0


# ---- a rolling sphere into a resting one (MODEL.md 4.3, the pair impulse) ------------------------
def test_rolling_pair_impact_gives_the_target_backspin():
    """T19 (MODEL.md 4.3; T7 with the option): head-on at V, nu_k = 0.1, the vertical slip V at the
    contact costs the striker rolling spin and gives the target as much backspin (equal torques),
    at most the viscous (1 - e^{5/2})/2 = 0.116 V/R each (measured 0.106 on a frictionless
    substrate, ~0.09 here where the substrate also turns them); then each slides back to rolling
    at (5 v' + 2 R w_y')/7 with v', w' as the contact ends (MODEL.md 3.2), i.e. 0.288 V and
    0.651 V against T7's 0.318 V and 0.682 V without vertical friction (measured as the contact
    ends: R w_y'/V = 0.892 and -0.085)."""
    big_v = 0.10
    p = flat({"species.smooth.mu_r": 0.0, "contact.vertical_friction": True})
    r = p.spheres.radius
    sim = pair(p, (0.1 - D - 1e-5, 0.05), (0.1, 0.05), (big_v, 0.0), (0.0, 0.0),
               w1=rolling_spin((big_v, 0.0), r), rolling=(True, True))
    while np.linalg.norm(np.subtract(*sim.snapshot().position[0])) >= D:  # approach
        sim.step(1)
    while np.linalg.norm(np.subtract(*sim.snapshot().position[0])) < D:  # contact
        sim.step(1)
    s = sim.snapshot()
    v_after, rw_after = s.velocity[0, :, 0] / big_v, s.angular_velocity[0, :, 1] * r / big_v
    assert 0.06 < 1 - rw_after[0] < 0.116 and -0.116 < rw_after[1] < -0.06
    sim.run(0.15)
    s = sim.snapshot()
    assert s.rolling[0].all()
    v_f = s.velocity[0, :, 0] / big_v
    # exact once apart: the substrate's impulse conserves m v + (I/R) w_y (measured to 1e-9)
    assert v_f == pytest.approx((5 * v_after + 2 * rw_after) / 7, abs=1e-6)
    e = p.contact.restitution
    assert v_f[0] < (2 + 2.5 * (1 - e)) / 7 - 0.02 and v_f[1] < 2.5 * (1 + e) / 7 - 0.02


# ---- two spheres pressed together, spinning the same way (MODEL.md 4.3, the rolling pair) --------
def test_pressed_pair_spin_decays_at_nu_f_n_r_over_i():
    """T16 (MODEL.md 4.3): two touching spheres turning the same way about the axis normal to their line
    of centres (as when they roll together along it) rub vertically at 2 R w; pressed together by
    F_N, each spin decays at nu F_N R / I while they slip. Two spheres against the left wall of a
    plate tilted to sin(theta) = 0.0995 (frictionless substrate, frictionless wall, no drive):
    F_N = m g sin(theta) from the outer sphere. The start is the static equilibrium, so F_N is
    exact and so is the rate (measured 120.51 rad/s^2, relative error 1e-12; held to 1e-6)."""
    tan_l, nu = 0.1, 0.1
    p = frictionless({"contact.vertical_friction": True, "contact.sphere_friction": nu,
                      "contact.wall_friction": 0.0, "hill.height": 0.1 * 0.5 * 0.2873}, config="c2")
    assert p.left_slope == pytest.approx(tan_l)
    m, r, inertia = p.spheres.mass, p.spheres.radius, p.spheres.inertia
    f_n = m * ts.params.GRAVITY * tan_l / np.sqrt(1 + tan_l**2)
    x0 = r - 2 * f_n / p.wall_stiffness
    x1 = x0 + D - f_n / p.stiffness
    w0 = -40.0  # about y, the way a sphere rolling towards the wall turns [rad/s]
    sim = pair(p, (x0, 0.05), (x1, 0.05), (0.0, 0.0), (0.0, 0.0), w1=(0.0, w0, 0.0), w2=(0.0, w0, 0.0))
    times, spins = [], []
    for _ in range(8):
        sim.run(0.0125)
        s = sim.snapshot()
        times.append(s.time)
        spins.append(s.angular_velocity[0, :, 1].copy())
    spins = np.array(spins)
    assert np.array_equal(spins[:, 0], spins[:, 1]), "both partners take the same torque"
    rate = np.polyfit(times, spins[:, 0], 1)[0]
    assert rate == pytest.approx(nu * f_n * r / inertia, rel=1e-6)
    assert spins[-1, 0] < 0, "still slipping at the end of the fit"
    assert sim.snapshot().load_lifts[0] == 0


# ---- an oblique contact: what is conserved, and the books (MODEL.md 4.3, T9) ---------------------
def test_oblique_contact_conserves_lz_and_closes_the_books():
    """T17 (MODEL.md 4.3; T9 with spins about all three axes, nu = 0.3, frictionless substrate): linear
    momentum to round-off, L_z = sum m (x v_y - y v_x) + I w_z to 1e-3 (the lever arm is R while
    the centres are d - delta apart), the difference of the partners' horizontal spins to
    round-off (the contact gives both the same torque), and energy: initial = final + dissipation
    to 1e-3 of the initial energy, the tangential book holding the friction's power -F_t . u. (The
    residual is the integrator's, as with the option off: measured 2.8e-4 both ways at t_c/50,
    4.6e-5 both ways at t_c/200; the tangential book is 3x the in-plane friction's alone.)"""
    p = frictionless({"contact.sphere_friction": 0.3, "contact.vertical_friction": True})
    m, inertia = p.spheres.mass, p.spheres.inertia
    w1, w2 = (30.0, -20.0, 40.0), (-10.0, 25.0, -15.0)
    sim = pair(p, (0.1, 0.05), (0.1 + 0.6 * D, 0.05 + 0.8 * D + 1e-6), (0.08, 0.01), (-0.03, -0.02), w1=w1, w2=w2)
    s0 = sim.snapshot()
    e0 = s0.energy[0]
    sim.run(0.01)
    s = sim.snapshot()
    x0, v0, x, v, w = s0.position[0], s0.velocity[0], s.position[0], s.velocity[0], s.angular_velocity[0]
    assert np.allclose(m * v.sum(axis=0), m * v0.sum(axis=0), rtol=0, atol=1e-12 * m * 0.08)

    def lz(x, v, w):
        return np.sum(m * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0]) + inertia * w[:, 2])

    scale = m * 0.1 * np.abs(x).max() + inertia * 40.0
    assert abs(lz(x, v, w) - lz(x0, v0, s0.angular_velocity[0])) < 1e-3 * scale
    assert np.allclose(w[0, :2] - w[1, :2], np.subtract(w1[:2], w2[:2]), rtol=0, atol=1e-12 * 40)
    assert np.abs(w[:, :2] - np.array([w1[:2], w2[:2]])).max() > 1.0, "the horizontal spins changed"
    assert s.dissipation["tangential"][0] > 0.05 * s.total_dissipation[0]  # measured 0.10
    assert abs(s.energy_residual[0]) < 1e-3 * e0


# ---- modes ------------------------------------------------------------------------------------------
def test_option_off_is_bit_identical_to_the_engine_before_it():
    """T18 (MODEL.md 4.3): with the option false the step is the EPL's, to the bit. The state digests of
    benchmarks/state_digest.py (C2, 2 x 60 spheres with spins about every axis, 400 driven steps)
    in all three CPU modes equal those recorded from the engine at 2363d7a (tests/data). The JIT
    targets the host CPU, so the comparison is made only on the CPU that recorded them."""
    ref = json.loads((ROOT / "tests" / "data" / "digests-2363d7a-c2-400.json").read_text())
    mod = _digest_module()
    if mod.host_id() != ref["host"]:
        pytest.skip(f"digests recorded on {ref['host']}, this is {mod.host_id()}")
    for key, want in ref["digests"].items():
        system, mode = key.split("/")
        got = mod.digest(system, mode, want["steps"], {"contact.vertical_friction": False})
        assert got["sha256"] == want["sha256"], key


def test_cpu_modes_agree_with_the_option_on():
    """T18 (MODEL.md 4.3 with section 7's modes): "replicas" equals "serial" to the bit and "particles"
    (full list, other summation order) within 1e-9 m over 0.01 s of a dense driven C1 patch with
    spins about every axis; the books and the lift counts agree too."""
    mod = _digest_module()
    p = ts.load_params("c1", {"contact.vertical_friction": True})
    pos, vel, spin, species = mod.initial_state("c1", p)
    out = {}
    for mode in ("serial", "replicas", "particles"):
        sim = ts.Simulation(p, species, mode=mode)
        sim.set_state(position=pos, velocity=vel, angular_velocity=spin)
        sim.reset_energy_books()
        sim.run(0.01)
        out[mode] = sim.snapshot()
    a, b, c = out["serial"], out["replicas"], out["particles"]
    assert np.array_equal(a.position, b.position) and np.array_equal(a.angular_velocity, b.angular_velocity)
    assert np.array_equal(a.load_lifts, b.load_lifts)
    assert a.dissipation["tangential"][0] == b.dissipation["tangential"][0]
    assert np.abs(a.position - c.position).max() < 1e-9
    assert np.abs(a.angular_velocity - c.angular_velocity).max() < 1e-6
    assert c.dissipation["tangential"] == pytest.approx(a.dissipation["tangential"], rel=1e-6)
    assert np.abs(a.energy_residual).max() < 1e-2 * a.total_dissipation.min()


def test_lift_count_survives_a_checkpoint():
    """MODEL.md 4.3: the lift count is part of the state (get_state / load_state), so a resumed run
    continues it; reset_energy_books restarts it with the books."""
    p = frictionless({"contact.vertical_friction": True, "contact.wall_friction": 0.02})
    r, length = p.spheres.radius, p.box.length
    a = single(p, (length - r - 1e-5, 0.05), v=(0.1, 0.0), w=rolling_spin((0.1, 0.0), r))
    a.run(0.003)
    state = a.get_state()
    b = single(p, (0.05, 0.05))
    b.load_state(state)
    assert b.snapshot().load_lifts[0] == a.snapshot().load_lifts[0] > 0
    b.reset_energy_books()
    assert b.snapshot().load_lifts[0] == 0
