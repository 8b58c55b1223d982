"""The guards' message table and the neighbour structure's own checks (MODEL.md section 7).

The engine tests (test_engine.py) trip each guard through real kernels; these hold the table
itself: every code the kernels can set has a message, and the numerics hint picks its advice
from the resolution of a contact and the stiffness.
"""

import numpy as np
import pytest

from taichi_seg.physics import guards
from taichi_seg.physics.guards import MESSAGES, GuardError, message, numerics_hint

D = 3.0e-3  # [m]
COMMON = dict(d=D, max_overlap=0.1 * D, cell_cap=8, nbr_cap=16, collision_time=1.0e-3, stiffness=1.0e4,
              k_mgd=1.0e4)


def _msg(code, value, dt=2.0e-5, **over):
    return message(GuardError(replica=1, code=code, sphere=7, step=100, value=value), dt=dt, **{**COMMON, **over})


def test_every_code_has_a_one_line_message_naming_where():
    codes = {guards.NAN, guards.OVERLAP, guards.CELL, guards.NEIGHBOUR, guards.OUTSIDE}
    assert set(MESSAGES) == codes
    for code in codes:
        text = _msg(code, 9.0 if code in (guards.CELL, guards.NEIGHBOUR) else 0.5 * D)
        assert "\n" not in text
        assert "replica 1, sphere 7, t = 0.002 s (step 100)" in text


def test_capacity_messages_name_the_key_to_raise():
    assert "9 spheres > numerics.cell_capacity = 8" in _msg(guards.CELL, 9.0)
    assert "raise numerics.cell_capacity" in _msg(guards.CELL, 9.0)
    assert "17 partners > numerics.neighbour_capacity = 16" in _msg(guards.NEIGHBOUR, 17.0)


def test_overlap_message_is_in_diameters():
    assert _msg(guards.OVERLAP, 0.25 * D).startswith("overlap 0.25 d exceeds numerics.max_overlap = 0.1 d")


@pytest.mark.parametrize("dt, k_mgd, code, needle", [
    (1.0e-4, 1.0e4, guards.OVERLAP, "try a smaller numerics.dt"),  # 10 steps per contact: under-resolved
    (2.0e-5, 1.0e4, guards.OVERLAP, "already resolves a contact (50 steps)"),
    (2.0e-5, 1.0e3, guards.OVERLAP, "the contacts are soft"),  # resolved, but a soft pack
    (2.0e-5, 1.0e3, guards.OUTSIDE, "already resolves a contact"),  # softness explains overlaps only
])
def test_hint_follows_the_resolution_and_the_stiffness(dt, k_mgd, code, needle):
    assert needle in numerics_hint(code, dt, 1.0e-3, 1.0e4, k_mgd)


def test_neighbours_refuse_a_periodic_box_narrower_than_three_cells():
    import taichi_seg as ts

    p = ts.load_params("c2", {"box.transverse": "periodic", "box.width": 0.013})
    with pytest.raises(ts.ConfigError, match="at least 3 list cut-offs"):
        ts.Simulation(p, np.zeros((1, 4), int))


def test_soft_hint_writes_the_stiffness_in_both_units():
    text = numerics_hint(guards.OVERLAP, 2.0e-5, 1.0e-3, 661.3, 1.0e3)
    assert "contact.stiffness = 661.3 N/m = 1e3 m g/d" in text


@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_nan_guard_message_survives_a_non_finite_value(value):
    text = _msg(guards.NAN, value)
    assert text.startswith("non-finite position or velocity at replica 1, sphere 7")
    assert "sphere left the box (x = inf m)" in _msg(guards.OUTSIDE, float("inf"))
