"""The C2 bent plate: two planes meeting at the crest (MODEL.md section 6).

``z(x) = h x / x_c`` left of the crest and ``h - s_R (x - x_c)`` right of it, in projected
(horizontal) coordinates. A sphere feels ``F_g = -m g sin(theta) x`` along the slope and the normal
load ``N = m g cos(theta)``; ``h = 0`` is the flat C1 plate. With a foot (MODEL.md section 6.1)
the plate is flat from the left wall to x_f and ``z(x) = h (x - x_f) / (x_c - x_f)`` up to the crest.
"""

import taichi as ti


@ti.func
def plane_factors(x, crest_x, left, right):
    """Of the two planes' :func:`slope_factors`, those under horizontal position x [m]: ``left`` up
    to the crest (x <= x_c, gradient +tan(theta_L)), ``right`` beyond it (gradient -s_R)."""
    out = left
    if x > crest_x:
        out = right
    return out


@ti.func
def slope_factors(dzdx):
    """vec2 ``(sin(theta), cos(theta))`` of a plane with gradient dz/dx."""
    c = 1.0 / ti.sqrt(1.0 + dzdx * dzdx)
    return ti.Vector([dzdx * c, c])


@ti.func
def foot_factors(x, foot_x, on_slope):
    """``on_slope`` (the :func:`plane_factors` of x), or the flat approach ``(0, 1)`` for
    x < x_f (MODEL.md section 6.1)."""
    out = on_slope
    if x < foot_x:
        out = ti.Vector([0.0, 1.0])
    return out
