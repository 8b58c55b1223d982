"""Sphere-sphere and sphere-wall contact forces (MODEL.md sections 4.1, 4.2 and 5).

A contact between sphere i and a partner (another sphere, or a wall) is described by the vector
``r_ij`` from the partner to i, the relative centre velocity ``v_ij`` and the sum of the spins about
the vertical axis ``w_z,i + w_z,j`` (a wall contributes 0). The contact point lies in the equatorial
plane, so in the EPL's model (:func:`contact_force`) the horizontal-axis spins never enter:
collisions leave omega_x, omega_y unchanged. With ``contact.vertical_friction``
(:func:`contact_force_3d`, MODEL.md section 4.3) the tangential force acts on the full slip of the
contact points, whose vertical part comes from the horizontal-axis spins.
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


@ti.func
def contact_force_3d(r_ij, v_ij, w_sum, reach, lever, k, gamma, m_bar, nu):
    """Force and torques of one contact with friction on the full slip (MODEL.md 4.3).

    Normal force as :func:`contact_force`. The slip of i's contact point relative to the
    partner's is ``u = v_ij - lever (w_i + w_j) x n``: along ``s = z x n`` it is
    ``u_s = v_ij . s - lever (w_z,i + w_z,j)`` (as in :func:`contact_force`), along z it is
    ``u_z = lever (w_i + w_j)_h . s``. One Coulomb cap on the vector:
    ``F_t = -min(gamma/2 m_bar |u|, nu |F_N|) u/|u|``. Its torque ``(-lever n) x F_t =
    (lever F_z s, -lever F_s)`` acts on both partners with the same sign; its vertical component
    F_z (on i; -F_z on the partner) lifts i off the substrate (the engine subtracts it from i's load).

    Args:
        as :func:`contact_force`, but ``w_sum``: vec3 [rad/s], w_i + w_j (w_i alone for a wall).

    Returns:
        vec9 ``(F_x, F_y, tau_x, tau_y, tau_z, F_z, P_normal, P_tangential, delta)``: in-plane force
        on i [N], torque on each partner [N m], vertical force on i [N] (up is +), dissipated
        power of the dashpot and of the tangential force (-F_t . u >= 0) [W], overlap [m].
    """
    dist2 = r_ij.dot(r_ij)
    out = ti.Vector([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    if dist2 < reach * reach and dist2 > 0.0:
        dist = ti.sqrt(dist2)
        n = r_ij / dist
        delta = reach - dist
        v_n = v_ij.dot(n)
        f_n = k * delta - gamma * m_bar * v_n
        s = ti.Vector([-n[1], n[0]])
        u_s = v_ij.dot(s) - lever * w_sum[2]
        u_z = lever * (w_sum[0] * s[0] + w_sum[1] * s[1])
        slip = ti.sqrt(u_s * u_s + u_z * u_z)
        f_s = 0.0
        f_z = 0.0
        if slip > 0.0:
            f_cap = ti.min(0.5 * gamma * m_bar * slip, nu * ti.abs(f_n))
            f_s = -f_cap * u_s / slip
            f_z = -f_cap * u_z / slip
        force = f_n * n + f_s * s
        out = ti.Vector([force[0], force[1], lever * f_z * s[0], lever * f_z * s[1], -lever * f_s, f_z,
                         gamma * m_bar * v_n * v_n, -(f_s * u_s + f_z * u_z), delta])
    elif dist2 == 0.0:
        out[8] = reach
    return out
