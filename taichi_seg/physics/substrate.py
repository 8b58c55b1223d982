"""Sphere-substrate contact: roll/slide projection and rolling friction (MODEL.md section 3).

The contact point is at ``-R z`` from the centre; its slip relative to the plate is
``u = (v_x - R w_y, v_y + R w_x)`` (section 3.1). A horizontal impulse J at the contact changes
``v`` by J/m and ``(w_x, w_y)`` by ``(R J_y, -R J_x)/I``, never ``w_z``.
"""

import taichi as ti


@ti.func
def project(v, w, rolling, mu_s, mu_k, load, m, inertia, radius, dt, sliding: ti.template()):
    """Velocity-level Coulomb projection of the substrate contact (MODEL.md section 3.2).

    The impulse that makes the slip zero this step is ``J_req = -m_eff u`` with
    ``m_eff = (1/m + R^2/I)^-1 = 2m/7``. It is applied in full while it stays under the static cap
    ``mu_s N dt`` (if the sphere was rolling) or under the kinetic cap ``mu_k N dt``; otherwise the
    kinetic impulse ``-mu_k N dt u/|u|`` is applied and the sphere slides. With ``sliding`` False
    (the "always rolling" ablation) ``J_req`` is never capped.

    Args:
        v: vec2 predicted centre velocity [m/s]; w: vec3 predicted spin [rad/s];
        rolling: 1 if the contact was stuck after the last step; mu_s, mu_k: coefficients [-];
        load: normal load N [N]; m [kg], inertia I [kg m^2], radius R [m], dt [s];
        sliding: compile-time flag, False for the no-sliding ablation.

    Returns:
        vec5 ``(v_x, v_y, w_x, w_y, rolling)`` after the impulse.
    """
    u = ti.Vector([v[0] - radius * w[1], v[1] + radius * w[0]])
    m_eff = 1.0 / (1.0 / m + radius * radius / inertia)
    impulse = -m_eff * u
    now_rolling = 1
    if ti.static(sliding):
        j_req = impulse.norm()
        stuck = j_req <= mu_k * load * dt
        if rolling == 1 and j_req <= mu_s * load * dt:
            stuck = True
        if not stuck:
            # j_req > mu_k N dt >= 0, so |u| > 0 here.
            impulse = -(mu_k * load * dt / u.norm()) * u
            now_rolling = 0
    return ti.Vector([
        v[0] + impulse[0] / m,
        v[1] + impulse[1] / m,
        w[0] + radius * impulse[1] / inertia,
        w[1] - radius * impulse[0] / inertia,
        now_rolling,
    ])


@ti.func
def rolling_friction(v, mu_r, load, factor, m, dt):
    """Rolling-resistance force at the centre, opposite to the velocity relative to the plate.

    ``F_r = -min(factor mu_r N, (7/5) m |v| / dt) v/|v|`` (MODEL.md 3.3). The projection returns
    2/7 of it through the contact, so a rolling sphere decelerates at ``(5/7) factor mu_r g``:
    ``factor = 7/5`` is the deceleration convention (a = mu_r g), 1 the force convention. The
    clamp makes a slow sphere stop exactly instead of reversing.

    Returns:
        vec2 force [N] (zero for a sphere at rest).
    """
    speed = v.norm()
    out = ti.Vector([0.0, 0.0])
    if speed > 0.0:
        magnitude = ti.min(factor * mu_r * load, 1.4 * m * speed / dt)
        out = -(magnitude / speed) * v
    return out
