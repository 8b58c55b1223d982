"""Engine-level checks: replicas, execution modes, precision, energy books, stability guards and
boundaries (MODEL.md sections 5-7, T12). The neighbour search: tests/test_physics_neighbours.py."""

import numpy as np
import pytest

import taichi_seg as ts
from engine_helpers import frictionless, random_pack

D = 4.05e-3


def _dense(n, seed, params, speed=0.05, replicas=1, spacing=1.02):
    rng = np.random.default_rng(seed)
    box = (params.box.length, params.box.width)
    fill = min(1.0, 1.3 * n / 1900)
    pos = np.stack([random_pack(n, box, D, rng, fill_x=fill, spacing=spacing) for _ in range(replicas)])
    vel = rng.normal(0.0, speed, (replicas, n, 2))
    spin = np.zeros((replicas, n, 3))
    spin[..., 2] = rng.normal(0.0, 20.0, (replicas, n))
    species = rng.integers(0, 2, (replicas, n))
    return pos, vel, spin, species


def _brute_contacts(x, d, width=None):  # also tests/test_gpu.py
    dr = x[:, None, :] - x[None, :, :]
    if width is not None:
        dr[..., 1] -= width * np.round(dr[..., 1] / width)
    dist = np.linalg.norm(dr, axis=-1)
    i, j = np.nonzero(np.triu(dist < d, k=1))
    return set(zip(i.tolist(), j.tolist()))


def test_replicas_equal_separate_runs_bitwise():
    """Replicas never interact: each replica of one Simulation equals its own single run, bit for bit."""
    p = ts.load_params("c1")
    pos, vel, spin, species = _dense(150, 2, p, replicas=3)
    sim = ts.Simulation(p, species)
    sim.set_state(position=pos, velocity=vel, angular_velocity=spin)
    sim.run(0.02)
    together = sim.snapshot()
    for r in range(3):
        one = ts.Simulation(p, species[r:r + 1])
        one.set_state(position=pos[r:r + 1], velocity=vel[r:r + 1], angular_velocity=spin[r:r + 1])
        one.run(0.02)
        alone = one.snapshot()
        assert np.array_equal(alone.position[0], together.position[r])
        assert np.array_equal(alone.angular_velocity[0], together.angular_velocity[r])
        assert alone.dissipation["substrate"][0] == together.dissipation["substrate"][r]


def test_per_replica_parameters_equal_a_separate_run():
    """A replica with its own drive and friction equals a Simulation built with those parameters."""
    p = ts.load_params("c2")
    p = p.with_overrides({"numerics.dt": p.dt})  # dt "auto" would follow each replica's restitution
    q = p.with_overrides({"drive.amplitude": 0.025, "species.rough.mu_r": 6e-3, "contact.restitution": 0.8})
    pos, vel, spin, species = _dense(60, 3, p, replicas=2)
    sim = ts.Simulation(p, species, replica_params=[p, q])
    sim.set_state(position=pos, velocity=vel, angular_velocity=spin)
    sim.run(0.05)
    mixed = sim.snapshot()
    alone = ts.Simulation(q, species[1:])
    alone.set_state(position=pos[1:], velocity=vel[1:], angular_velocity=spin[1:])
    alone.run(0.05)
    assert np.array_equal(alone.snapshot().position[0], mixed.position[1])
    assert not np.array_equal(mixed.position[0], mixed.position[1])
    with pytest.raises(ts.ConfigError, match="cannot differ between replicas"):
        ts.Simulation(p, species, replica_params=[p, p.with_overrides({"box.length": 0.3})])


@pytest.mark.parametrize("mode", ["replicas", "particles"])
def test_execution_modes_agree_with_serial(mode):
    """"replicas" runs the serial code per thread (bitwise equal); "particles" gathers each sphere's
    forces over a full list, which changes the summation order (agreement to 1e-9 m over 0.01 s)."""
    p = ts.load_params("c1")
    pos, vel, spin, species = _dense(300, 4, p, replicas=2)
    out = {}
    for m in ("serial", mode):
        sim = ts.Simulation(p, species, mode=m)
        sim.set_state(position=pos, velocity=vel, angular_velocity=spin)
        sim.run(0.01)
        out[m] = sim.snapshot()
    if mode == "replicas":
        assert np.array_equal(out["serial"].position, out[mode].position)
    else:
        assert np.abs(out["serial"].position - out[mode].position).max() < 1e-9
        assert out[mode].dissipation["normal"] == pytest.approx(out["serial"].dissipation["normal"], rel=1e-6)


def test_f32_and_f64_agree_on_a_short_run():
    """float32 tracks float64 to 2e-5 m (0.5 % of d) over 0.01 s (1100 steps) of a colliding pack.

    The bound is float32's: rounding x += v dt near x ~ 0.1 m loses ~4e-9 m a step, which over
    1100 steps walks to ~1e-5 m (measured 9e-6 m). MODEL.md section 1 recommends float64."""
    results = {}
    for precision in ("f64", "f32"):
        p = ts.load_params("c1", {"numerics.precision": precision})
        pos, vel, spin, species = _dense(300, 5, p)
        sim = ts.Simulation(p, species)
        sim.set_state(position=pos, velocity=vel, angular_velocity=spin)
        sim.run(0.01)
        results[precision] = sim.snapshot()
    diff = np.abs(results["f32"].position - results["f64"].position).max()
    assert diff < 2e-5
    assert results["f32"].kinetic[0] == pytest.approx(results["f64"].kinetic[0], rel=1e-3)


def test_t12_undriven_energy_never_increases_and_books_balance():
    """T12 (MODEL.md 11): undriven, frictionless substrate, many spheres: E = kinetic + elastic
    never increases (to the integrator's 1e-3 of E), and dissipation adds up to -Delta E (1 %)."""
    p = frictionless({"contact.sphere_friction": 0.3})
    pos, vel, spin, species = _dense(200, 6, p, speed=0.1)
    sim = ts.Simulation(p, species)
    sim.set_state(position=pos, velocity=vel, angular_velocity=spin)
    sim.reset_energy_books()
    energies = []
    sim.run(0.2, callback=lambda s: energies.append(s.snapshot()), every=0.01)
    e = np.array([s.energy[0] for s in energies])
    assert np.all(np.diff(e) <= 1e-3 * e[0])
    last = energies[-1]
    lost = last.initial_energy[0] - last.energy[0]
    assert lost > 0.05 * last.initial_energy[0], "the test needs real dissipation"
    assert last.total_dissipation[0] == pytest.approx(lost, rel=1e-2)
    assert last.work_drive[0] == 0.0 and last.dissipation["substrate"][0] == pytest.approx(0.0, abs=1e-18)


def test_driven_energy_books_balance():
    """Driven C2 pack with every channel active: work in = Delta E + dissipation to 1 % of the
    work done (the residual is the integrator's error in the spring energy)."""
    p = ts.load_params("c2")
    pos, vel, spin, species = _dense(100, 7, p, speed=0.05)
    sim = ts.Simulation(p, species)
    sim.set_state(position=pos, velocity=vel, angular_velocity=spin)
    sim.reset_energy_books()
    sim.run(0.5)
    s = sim.snapshot()
    work = s.work_drive[0] + s.work_gravity[0]
    for c in ("normal", "substrate", "rolling", "walls"):
        assert s.dissipation[c][0] > 0, c
    scale = max(abs(s.work_drive[0]), s.total_dissipation[0])
    assert abs(s.energy_residual[0]) < 1e-2 * scale, (s.energy_residual, work)


def test_overlap_guard_names_replica_sphere_and_time():
    """A collision far too fast for dt stops the run with the replica, sphere, time and a hint."""
    p = frictionless({"numerics.dt": 2e-4})
    sim = ts.Simulation(p, np.array([[0, 0], [0, 0]]))
    sim.set_state(position=[[(0.05, 0.05), (0.08, 0.05)], [(0.1, 0.05), (0.1 + 1.01 * D, 0.05)]],
                  velocity=[[(0, 0), (0, 0)], [(3.0, 0), (-3.0, 0)]])
    with pytest.raises(ts.SimulationError, match=r"replica 1, sphere \d, t = .* smaller numerics.dt") as info:
        sim.run(0.01)
    assert info.value.replica == 1 and info.value.sphere in (0, 1)


def test_overlap_guard_with_soft_contacts_names_the_stiffness():
    """A well-resolved collision that still overlaps too far because k is soft (C1 at k = 1e3 m g/d:
    the pack trips the guard) says so, instead of blaming dt or the state."""
    p = frictionless({"contact.stiffness": 66.13})   # 1e2 m g/d, dt = t_c/50 from it
    sim = ts.Simulation(p, np.array([[0, 0]]))
    sim.set_state(position=[[(0.1, 0.05), (0.1 + 1.01 * D, 0.05)]], velocity=[[(0.5, 0), (-0.5, 0)]])
    with pytest.raises(ts.SimulationError, match=r"contacts are soft \(contact.stiffness = 66.13 N/m = 100 m g/d"):
        sim.run(0.01)


def test_absorbing_right_wall_removes_spheres_and_books_their_energy():
    p = frictionless({"hill.height": 0.0022, "hill.absorbing_right_wall": True}, config="c2")
    sim = ts.Simulation(p, np.array([[0, 1]]))
    length = p.box.length
    sim.set_state(position=[[(length - 2 * D, 0.03), (0.05, 0.07)]], velocity=[[(0.2, 0.0), (0.0, 0.0)]])
    sim.reset_energy_books()
    e0 = sim.snapshot().kinetic[0]
    sim.run(0.05)
    s = sim.snapshot()
    assert not s.active[0, 0] and s.active[0, 1]
    assert np.all(s.velocity[0, 0] == 0.0)
    assert s.dissipation["absorbed"][0] > 0.5 * e0
    assert abs(s.energy_residual[0]) < 1e-3 * e0


def test_periodic_transverse_boundary_wraps():
    p = frictionless({"box.transverse": "periodic"})
    w = p.box.width
    sim = ts.Simulation(p, np.array([[0]]))
    sim.set_state(position=[[(0.1, w - 0.001)]], velocity=[[(0.0, 0.1)]])
    sim.run(0.05)
    y = sim.snapshot().position[0, 0, 1]
    assert 0 <= y < w
    assert y == pytest.approx(0.1 * sim.time - 0.001, abs=1e-9)


def test_empty_slots_take_no_part():
    """Species -1 marks an empty slot: it never moves and never collides."""
    p = frictionless()
    sim = ts.Simulation(p, np.array([[0, -1]]))
    sim.set_state(position=[[(0.1, 0.05), (0.1 + 0.5 * D, 0.05)]], velocity=[[(0.0, 0.0), (0.1, 0.0)]])
    sim.run(0.01)
    s = sim.snapshot()
    assert np.array_equal(s.position[0, 0], [0.1, 0.05]) and not s.active[0, 1]


def test_state_round_trip_continues_bit_identically():
    """get_state/load_state (the checkpoint format) continue a run exactly."""
    p = ts.load_params("c2")
    pos, vel, spin, species = _dense(80, 10, p, replicas=2)
    a = ts.Simulation(p, species)
    a.set_state(position=pos, velocity=vel, angular_velocity=spin)
    a.run(0.02)
    state = a.get_state()
    a.run(0.02)
    b = ts.Simulation(p, species)
    b.load_state(state)
    b.run(0.02)
    assert b.time == a.time
    assert np.array_equal(a.snapshot().position, b.snapshot().position)
    assert np.array_equal(a.snapshot().work_drive, b.snapshot().work_drive)


def test_bad_inputs_are_clear_errors():
    p = ts.load_params("c1")
    with pytest.raises(ts.ConfigError, match="shape"):
        ts.Simulation(p, np.zeros(5, int))
    with pytest.raises(ts.ConfigError, match="species values"):
        ts.Simulation(p, np.full((1, 3), 2))
    sim = ts.Simulation(p, np.zeros((1, 2), int))
    with pytest.raises(ts.ConfigError, match="position must have shape"):
        sim.set_state(position=np.zeros((1, 3, 2)))
    with pytest.raises(ts.ConfigError, match="NaN"):
        sim.set_state(velocity=np.full((1, 2, 2), np.nan))


def test_slots_that_do_not_fit_the_default_lattice_need_positions():
    """A dense start (more slots than the default lattice holds) is allowed, but stepping before
    positions are given is a clear error."""
    p = ts.load_params("c1", {"box.length": 0.05, "box.width": 0.05})
    species = np.array([[0] * 120 + [-1] * 80])  # 80 empty slots beyond what the box holds
    sim = ts.Simulation(p, species)
    with pytest.raises(ts.ConfigError, match="give positions with set_state"):
        sim.step(1)
    rng = np.random.default_rng(0)
    pos = np.concatenate([random_pack(120, (0.05, 0.05), D, rng, spacing=1.0), np.full((80, 2), 0.025)])
    sim.set_state(position=pos[None])
    sim.step(10)
    assert sim.snapshot().active.sum() == 120
