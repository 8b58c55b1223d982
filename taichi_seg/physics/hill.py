"""The C2 bent plate: two planes meeting at the crest (MODEL.md section 6).

``z(x) = h x / x_c`` left of the crest and ``h - s_R (x - x_c)`` right of it, in projected
(horizontal) coordinates. A sphere feels ``F_g = -m g sin(theta) x`` along the slope and the normal
load ``N = m g cos(theta)``; ``h = 0`` is the flat C1 plate.
"""

import taichi as ti


@ti.func
def slope(x, crest_x, left_slope, right_slope):
    """dz/dx at horizontal position x [-]: +tan(theta_L) left of the crest, -s_R right of it."""
    out = left_slope
    if x > crest_x:
        out = -right_slope
    return out


@ti.func
def slope_factors(dzdx):
    """vec2 ``(sin(theta), cos(theta))`` of a plane with gradient dz/dx."""
    c = 1.0 / ti.sqrt(1.0 + dzdx * dzdx)
    return ti.Vector([dzdx * c, c])
