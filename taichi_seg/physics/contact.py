"""Sphere-sphere and sphere-wall contact forces (MODEL.md sections 4.1, 4.2 and 5).

A contact between sphere i and a partner (another sphere, or a wall) is described by the vector
``r_ij`` from the partner to i, the relative centre velocity ``v_ij`` and the sum of the spins about
the vertical axis ``w_z,i + w_z,j`` (a wall contributes 0). The contact point lies in the equatorial
plane, so the horizontal-axis spins never enter: collisions leave omega_x, omega_y unchanged.
"""

import taichi as ti


@ti.func
def contact_force(r_ij, v_ij, wz_sum, reach, lever, k, gamma, m_bar, nu):
    """Force on i and z-torque on each partner of one contact (MODEL.md 4.1-4.2, 5).

    Normal: ``F_N = [k delta - gamma m_bar (v_ij . n)] n`` with ``delta = reach - |r_ij|``, not
    clamped at zero (the restitution formula of section 4.1 assumes that).
    Tangential: ``F_S = sign(-v_t) min(gamma/2 m_bar |v_t|, nu |F_N|) s`` with ``s = z x n`` and
    ``v_t = v_ij . s - lever (w_z,i + w_z,j)``. Torque ``-lever F_S`` on both partners (the same
    sign), which conserves angular momentum about the vertical (MODEL.md T9).

    Args:
        r_ij: vec2 [m], from the partner's centre (or the wall's foot point) to i's centre.
        v_ij: vec2 [m/s], v_i - v_j.
        wz_sum: [rad/s], w_z,i + w_z,j (w_z,i alone for a wall).
        reach: contact distance [m]: d for a pair, R for a wall.
        lever: R [m], the arm of the tangential force.
        k: normal stiffness [N/m]; gamma: normal damping rate gamma_N [1/s];
        m_bar: reduced mass [kg] (m/2 for a pair, m for a wall); nu: friction coefficient [-].

    Returns:
        vec6 ``(F_x, F_y, tau_z, P_normal, P_tangential, delta)``: force on i [N], torque on each
        partner [N m], dissipated power of the dashpot and of the tangential force [W] (both >= 0),
        and the overlap [m] (0 when apart). Coincident centres (``r_ij = 0``) have no normal,
        so no force; their overlap is the full ``reach``, which the engine's overlap guard stops.
    """
    dist2 = r_ij.dot(r_ij)
    out = ti.Vector([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    if dist2 < reach * reach and dist2 > 0.0:
        dist = ti.sqrt(dist2)
        n = r_ij / dist
        delta = reach - dist
        v_n = v_ij.dot(n)
        f_n = k * delta - gamma * m_bar * v_n
        s = ti.Vector([-n[1], n[0]])
        v_t = v_ij.dot(s) - lever * wz_sum
        f_cap = ti.min(0.5 * gamma * m_bar * ti.abs(v_t), nu * ti.abs(f_n))
        f_t = 0.0
        if v_t > 0.0:
            f_t = -f_cap
        elif v_t < 0.0:
            f_t = f_cap
        force = f_n * n + f_t * s
        out = ti.Vector([force[0], force[1], -lever * f_t, gamma * m_bar * v_n * v_n, -f_t * v_t, delta])
    elif dist2 == 0.0:
        out[5] = reach
    return out
