"""Sphere-wall contacts (MODEL.md section 5): the box's walls as pure functions.

A wall is a plane ``x[axis] = origin`` with inward sign ``sign`` (+1 for the wall at 0, -1 for
the wall at L or W). A sphere of radius R touches it when its distance ``sign (x[axis] - origin)``
is below R; the contact is the sphere-sphere law of :mod:`.contact` with reach R, the wall's own
stiffness and damping and the sphere's full mass (the wall does not move in the plate frame).
"""

import taichi as ti

from .contact import contact_force, contact_force_3d


@ti.func
def wall_distance(x, axis: ti.template(), sign: ti.template(), origin: ti.template()):
    """Distance [m] of a centre ``x`` (vec2 [m]) from the wall, positive inside the box."""
    return sign * (x[axis] - origin)


@ti.func
def wall_force(dist, axis: ti.template(), sign: ti.template(), v, wz, radius, k_wall, gamma_wall, mass, nu):
    """Force of one wall on a sphere at distance ``dist`` [m] < R (MODEL.md 5).

    Args:
        dist: [m] from :func:`wall_distance`; axis, sign: the wall (compile-time constants).
        v: vec2 [m/s] the sphere's velocity; wz: its spin about the vertical [rad/s].
        radius: R [m]; k_wall: [N/m]; gamma_wall: damping rate [1/s]; mass: m [kg];
        nu: sphere-wall friction coefficient [-].

    Returns:
        vec6 as :func:`.contact.contact_force`: ``(F_x, F_y, tau_z, P_normal, P_tangential, delta)``.
    """
    normal = ti.Vector([sign if axis == 0 else 0.0, sign if axis == 1 else 0.0])
    return contact_force(dist * normal, v, wz, radius, radius, k_wall, gamma_wall, mass, nu)


@ti.func
def wall_force_3d(dist, axis: ti.template(), sign: ti.template(), v, w, radius, k_wall, gamma_wall, mass, nu):
    """As :func:`wall_force` with friction on the full slip of the contact point (MODEL.md 4.3).

    ``w`` is the sphere's spin vec3 [rad/s]. Returns vec9 as :func:`.contact.contact_force_3d`:
    ``(F_x, F_y, tau_x, tau_y, tau_z, F_z, P_normal, P_tangential, delta)``.
    """
    normal = ti.Vector([sign if axis == 0 else 0.0, sign if axis == 1 else 0.0])
    return contact_force_3d(dist * normal, v, w, radius, radius, k_wall, gamma_wall, mass, nu)
