"""A tilted plate, substrate.tilt_x / tilt_y (MODEL.md section 3.5)."""

import math

import pytest

from engine_helpers import G, flat, single
from taichi_seg.errors import ConfigError


@pytest.mark.parametrize("axis", [0, 1])
def test_rolling_sphere_accelerates_at_five_sevenths_g_sin_tilt(axis):
    """MODEL.md 3.5: the tilt's pull acts at the centre, so a rolling sphere (mu_r = 0) gains
    -(5/7) g sin(tilt) along the tilted axis, nothing along the other, and gravity's work book
    equals the kinetic energy gained."""
    tilt = 2.0e-3
    key = ("substrate.tilt_x", "substrate.tilt_y")[axis]
    p = flat({key: tilt, "species.smooth.mu_r": 0.0})
    centre = (0.5 * p.box.length, 0.5 * p.box.width)
    sim = single(p, centre, rolling=True)
    sim.run(0.5)
    snap = sim.snapshot()
    assert snap.rolling[0, 0]
    v = snap.velocity[0, 0]
    assert v[axis] == pytest.approx(-5 / 7 * G * math.sin(tilt) * snap.time, rel=1e-6)
    assert abs(v[1 - axis]) < 1e-12
    assert snap.work_gravity[0] == pytest.approx(snap.kinetic[0], rel=1e-4)
    assert abs(snap.energy_residual[0]) < 1e-4 * snap.kinetic[0]


def test_rolling_friction_holds_a_sphere_below_the_creep_tilt():
    """MODEL.md 3.5: below tilt = (7/5) mu_r (deceleration convention) a resting sphere stays."""
    p = flat({"substrate.tilt_x": 1.0e-3})  # light mu_r = 1.9e-3: creep tilt 2.7e-3 rad
    x0 = 0.5 * p.box.length
    sim = single(p, (x0, 0.5 * p.box.width), rolling=True)
    sim.run(0.5)
    snap = sim.snapshot()
    free = 0.5 * 5 / 7 * G * math.sin(1.0e-3) * snap.time**2  # 0.9 mm if nothing held it
    assert abs(snap.position[0, 0, 0] - x0) < 1e-3 * free
    assert abs(snap.velocity[0, 0, 0]) < 1e-3 * 5 / 7 * G * math.sin(1.0e-3) * snap.time


@pytest.mark.parametrize("value", [0.2, -0.11, float("nan"), "steep", True])
def test_out_of_range_tilt_is_refused_naming_the_key(value):
    with pytest.raises(ConfigError, match="substrate.tilt_x"):
        flat({"substrate.tilt_x": value})
