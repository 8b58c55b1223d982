"""The cases run in both codes, ours and LAMMPS, with the analytic answer where one exists.

Each case builds one plate-frame initial state, runs it in our engine (:func:`run_ours`) and in
LAMMPS (:func:`taichi_seg.interop.lammps.run_state`) for the same number of steps at the same dt,
and reduces both trajectories to a few numbers. A case returns a list of :class:`Row`: quantity,
unit, ours, LAMMPS, analytic (MODEL.md sections 3.2-3.4, 5 and 11), and the tolerance the
comparison is held to. ``benchmarks/lammps/compare.py`` prints them as a table and writes JSON;
``tests/test_lammps_crosscheck.py`` runs the single- and two-sphere cases.

The base parameters are C1's with ``substrate.rolling_friction = "force"``, the convention LAMMPS's
``rolling sds`` implements (a = (5/7) mu_r g); one row checks the default "deceleration"
convention through the (7/5) mu_r mapping. Single-sphere cases put one smooth and one rough sphere
far apart in the same run. Collision cases with an analytic row switch the sphere-sphere or
sphere-wall tangential friction off in both codes, because LAMMPS's tangential slip includes the
vertical slip of rolling spins that the EPL model leaves out (see the lammps module); the rows
"with friction" show what that difference does, and :func:`vertical_friction` compares them with
our ``contact.vertical_friction`` on (MODEL.md 4.3).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np

from ..params import GRAVITY, Params, load_params
from . import lammps as L

#: Which codes to run: pass a subset to skip one (e.g. the engine is not importable).
CODES = ("ours", "lammps")


@dataclass
class Row:
    """One compared quantity.

    ``tol`` is the largest accepted |ours - LAMMPS| (absolute, in ``unit``); ``tol_analytic`` the
    largest accepted |code - analytic| (``tol`` when None); ``min_diff``, when set, the smallest
    accepted |ours - LAMMPS| (a row that shows a model difference: it must be seen); ``note`` says
    what they cover.
    """

    case: str
    quantity: str
    unit: str
    ours: float | None
    lammps: float | None
    analytic: float | None
    tol: float
    note: str = ""
    tol_analytic: float | None = None
    min_diff: float | None = None

    def ok(self) -> bool:
        ok = True
        if self.ours is not None and self.lammps is not None:
            ok &= abs(self.ours - self.lammps) <= self.tol
            if self.min_diff is not None:
                ok &= abs(self.ours - self.lammps) >= self.min_diff
        tol_a = self.tol if self.tol_analytic is None else self.tol_analytic
        for v in (self.ours, self.lammps):
            if v is not None and self.analytic is not None:
                ok &= abs(v - self.analytic) <= tol_a
        return bool(ok)

    def as_dict(self) -> dict:
        d = {k: (float(v) if isinstance(v, (np.floating, np.integer)) else v) for k, v in asdict(self).items()}
        return dict(d, ok=self.ok())


def base_params(**overrides) -> Params:
    """C1 parameters in the force convention, plus dotted overrides (keys with '.' as '__')."""
    over = {"substrate.rolling_friction": "force"}
    over.update({k.replace("__", "."): v for k, v in overrides.items()})
    return load_params("c1", over)


# ---- running both codes ---------------------------------------------------------------------------
def _slip(velocity, omega, radius):
    return np.column_stack([velocity[:, 0] - radius * omega[:, 1], velocity[:, 1] + radius * omega[:, 0]])


def run_ours(params: Params, position, species, velocity, omega, rolling, *, n_steps: int, every: int,
             threads: int | None = None) -> list[dict]:
    """Our engine from a plate-frame state: frames (dicts like :func:`lammps.frame_to_plate`) at step 0
    and every ``every`` steps up to ``n_steps``. ``rolling`` is read off the slip |u| < SLIP_TOLERANCE
    as for LAMMPS (``rolling_flag`` is the engine's own flag)."""
    from ..simulation import Simulation

    n = len(position)
    sim = Simulation(params, np.asarray(species)[None, :], arch="cpu", threads=threads)
    sim.set_state(position=np.asarray(position, float)[None], velocity=np.asarray(velocity, float)[None],
                  angular_velocity=np.asarray(omega, float)[None], rolling=np.asarray(rolling, bool)[None])
    frames = []
    done = 0
    while True:
        s = sim.snapshot()
        v, w = s.velocity[0], s.angular_velocity[0]
        slip = _slip(v, w, params.spheres.radius)
        frames.append({"time": s.time, "step": s.step, "position": s.position[0], "velocity": v,
                       "angular_velocity": w, "species": s.species[0], "rolling_flag": s.rolling[0],
                       "rolling": np.hypot(slip[:, 0], slip[:, 1]) < L.SLIP_TOLERANCE,
                       "slip": slip, "kinetic": float(s.kinetic[0])})
        if done >= n_steps:
            break
        k = min(every, n_steps - done)
        sim.step(k)
        done += k
    assert all(len(f["position"]) == n for f in frames)
    return frames


def run_both(params: Params, position, species, velocity, omega, rolling, *, n_steps: int, every: int,
             codes=CODES) -> dict:
    """{"ours": frames, "lammps": frames} for the codes asked for."""
    out = {}
    if "ours" in codes:
        out["ours"] = run_ours(params, position, species, velocity, omega, rolling, n_steps=n_steps, every=every)
    if "lammps" in codes:
        out["lammps"], _ = L.run_state(params, position, species, velocity, omega, n_steps=n_steps,
                                       dump_every=every)
    return out


def _steps(params: Params, seconds: float) -> int:
    return int(math.ceil(seconds / params.dt))


def _rolling_omega(velocity, radius):
    """Spins of rolling without slipping: omega_x = -v_y / R, omega_y = v_x / R (MODEL.md 3.1)."""
    v = np.asarray(velocity, float)
    return np.column_stack([-v[:, 1] / radius, v[:, 0] / radius, np.zeros(len(v))])


def _get(res: dict, code: str, fn: Callable):
    return fn(res[code]) if code in res else None


# ---- single spheres -------------------------------------------------------------------------------
def rolling_deceleration(codes=CODES, convention: str = "force", seconds: float = 0.2) -> list[Row]:
    """A sphere rolling at 0.1 m/s on the still plate: deceleration (5/7) mu_r g (force convention)
    or mu_r g (deceleration convention), MODEL.md 3.3 / T2."""
    p = base_params(substrate__rolling_friction=convention, drive__amplitude=0.0)
    r = p.spheres.radius
    pos = np.array([[0.3 * p.box.length, 0.3 * p.box.width], [0.3 * p.box.length, 0.7 * p.box.width]])
    vel = np.array([[0.1, 0.0], [0.1, 0.0]])
    res = run_both(p, pos, [0, 1], vel, _rolling_omega(vel, r), [True, True], n_steps=_steps(p, seconds),
                   every=max(1, _steps(p, seconds) // 20), codes=codes)

    def decel(frames, k):
        t = np.array([f["time"] for f in frames[1:]])
        v = np.array([f["velocity"][k, 0] for f in frames[1:]])
        return -np.polyfit(t, v, 1)[0]

    rows = []
    for k, name in enumerate(("smooth", "rough")):
        mu_r = p.species[k].mu_r
        a = (5 / 7 if convention == "force" else 1.0) * mu_r * GRAVITY
        rows.append(Row(f"rolling deceleration ({convention})", f"a {name}", "m/s^2",
                        _get(res, "ours", lambda f: decel(f, k)), _get(res, "lammps", lambda f: decel(f, k)),
                        a, tol=0.01 * a, note="1 %: LAMMPS's rolling torque ramps up through its sds spring"))
    return rows


def slide_to_roll(codes=CODES, v0: float = 0.1) -> list[Row]:
    """A sliding, non-spinning sphere on the still plate, mu_r = 0: it rolls after
    t* = 2 v0 / (7 mu_k g) at v_f = (5/7) v0 (MODEL.md 3.2 / T1)."""
    p = base_params(drive__amplitude=0.0, species__smooth__mu_r=0.0, species__rough__mu_r=0.0)
    pos = np.array([[0.3 * p.box.length, 0.3 * p.box.width], [0.3 * p.box.length, 0.7 * p.box.width]])
    vel = np.array([[v0, 0.0], [v0, 0.0]])
    n = _steps(p, 0.05)
    res = run_both(p, pos, [0, 1], vel, np.zeros((2, 3)), [False, False], n_steps=n, every=50, codes=codes)

    def t_star(frames, k):
        # |u| falls linearly while sliding: extrapolate its last two sliding values to zero
        u = np.array([np.hypot(*f["slip"][k]) for f in frames])
        t = np.array([f["time"] for f in frames])
        j = int(np.nonzero(u > 1e-3)[0][-1])
        return t[j] + u[j] * (t[j] - t[j - 1]) / (u[j - 1] - u[j])

    rows = []
    for k, name in enumerate(("smooth", "rough")):
        mu_k = p.species[k].mu_k
        rows.append(Row("slide to roll", f"v_f/v0 {name}", "-",
                        _get(res, "ours", lambda f: f[-1]["velocity"][k, 0] / v0),
                        _get(res, "lammps", lambda f: f[-1]["velocity"][k, 0] / v0), 5 / 7, tol=2e-4,
                        note="one step of kinetic friction, mu_k g dt / v0 = 1e-4"))
        rows.append(Row("slide to roll", f"t* {name}", "s", _get(res, "ours", lambda f: t_star(f, k)),
                        _get(res, "lammps", lambda f: t_star(f, k)), 2 * v0 / (7 * mu_k * GRAVITY),
                        tol=2 * p.dt, note="two time steps"))
    return rows


def shaken_floor(codes=CODES) -> list[Row]:
    """A sphere at rest on the shaken plate, mu_r = 0, over half a period: it rolls throughout, and
    relative to the plate v_x = -(5/7) (V_s(t) - V_s(0)), so v_x(T/2) = (10/7) A omega
    (the 2/7 rule, MODEL.md 3.4 / T3)."""
    p = base_params(species__smooth__mu_r=0.0, species__rough__mu_r=0.0)
    a_w = p.drive.amplitude * p.drive.omega
    pos = np.array([[0.5 * p.box.length, 0.3 * p.box.width], [0.5 * p.box.length, 0.7 * p.box.width]])
    n = _steps(p, 0.5 / p.drive.frequency)
    n -= n % 200
    res = run_both(p, pos, [0, 1], np.zeros((2, 2)), np.zeros((2, 3)), [True, True], n_steps=n, every=n // 200,
                   codes=codes)

    def drift(frames):
        # max over time and spheres of |v_x + (5/7)(V_s(t) - V_s(0))| / (A omega)
        return max(abs(f["velocity"][k, 0] + 5 / 7 * (a_w * math.cos(p.drive.omega * f["time"]) - a_w))
                   for f in frames for k in (0, 1)) / a_w

    def rolled(frames):
        return float(np.mean([f["rolling"].all() for f in frames[1:]]))

    t_end = n * p.dt
    v_end = -5 / 7 * (a_w * math.cos(p.drive.omega * t_end) - a_w) / a_w
    return [
        Row("shaken floor (2/7 rule)", "v_x(T/2)/(A omega)", "-",
            _get(res, "ours", lambda f: f[-1]["velocity"][0, 0] / a_w),
            _get(res, "lammps", lambda f: f[-1]["velocity"][0, 0] / a_w), v_end, tol=1e-3,
            note="LAMMPS's floor spring lets the contact creep by ~1e-4"),
        Row("shaken floor (2/7 rule)", "max abs(v_x + (5/7) dV_s)/(A omega)", "-", _get(res, "ours", drift),
            _get(res, "lammps", drift), 0.0, tol=1e-3),
        Row("shaken floor (2/7 rule)", "fraction of frames rolling", "-", _get(res, "ours", rolled),
            _get(res, "lammps", rolled), 1.0, tol=0.0, note="(2/7) Gamma = 0.037 < mu: never slides"),
    ]


# ---- collisions on the floor ----------------------------------------------------------------------
#: Why collisions miss the instantaneous-impact formulas: substrate friction acts during the
#: 0.45 ms contact and adds about mu_k g t_c = 4e-4 m/s to the normal impulse per unit mass.
_CONTACT_NOTE = "codes 0.1 % of V; analytic 0.5 % of V (friction during the contact, mu_k g t_c / V)"
#: Why the rows with friction differ: a mapping limit, not a bug (module docstring of lammps).
_VERTICAL_NOTE = ("mapping limit, not held to 0.1 %: LAMMPS's tangential friction also acts on the "
                  "vertical slip R omega_h x n of rolling spins, which the EPL model leaves out")

def _two_sphere(p: Params, b_frac: float, v: float, codes, seconds: float = 0.07):
    """Smooth sphere 0 rolling at v along +x into smooth sphere 1 at rest, impact parameter b_frac d."""
    d = p.spheres.diameter
    x0, y0 = 0.4 * p.box.length, 0.5 * p.box.width
    gap = 0.1 * d
    dx = math.sqrt(max((d + gap) ** 2 - (b_frac * d) ** 2, 0.0))
    pos = np.array([[x0, y0], [x0 + dx, y0 + b_frac * d]])
    vel = np.array([[v, 0.0], [0.0, 0.0]])
    return run_both(p, pos, [0, 0], vel, _rolling_omega(vel, p.spheres.radius), [True, True],
                    n_steps=_steps(p, seconds), every=100, codes=codes)


def head_on(codes=CODES, v: float = 0.1) -> list[Row]:
    """Rolling sphere into a resting one, head-on (T7): both end rolling with
    v1 = [2 + 2.5 (1 - e)] V / 7, v2 = 2.5 (1 + e) V / 7."""
    rows = []
    for label, nu in (("nu_k = 0", 0.0), ("with friction", "mean")):
        p = base_params(drive__amplitude=0.0, species__smooth__mu_r=0.0, species__rough__mu_r=0.0,
                        contact__sphere_friction=nu)
        e = p.contact.restitution
        res = _two_sphere(p, 0.0, v, codes)
        exact = nu == 0.0
        for k, target in enumerate(((2 + 2.5 * (1 - e)) * v / 7, 2.5 * (1 + e) * v / 7)):
            rows.append(Row(f"head-on collision ({label})", f"v{k + 1}_f", "m/s",
                            _get(res, "ours", lambda f: f[-1]["velocity"][k, 0]),
                            _get(res, "lammps", lambda f: f[-1]["velocity"][k, 0]),
                            target if exact else None, tol=1e-3 * v if exact else 0.05 * v,
                            tol_analytic=5e-3 * v, note=_CONTACT_NOTE if exact else _VERTICAL_NOTE))
    return rows


def oblique(codes=CODES, v: float = 0.1, b_frac: float = 0.5) -> list[Row]:
    """Rolling sphere into a resting one at impact parameter b = 0.5 d, sphere friction off (T11):
    v' from the normal impulse with restitution e, then v_f = (5 v' + 2 v_pre)/7 per sphere."""
    p = base_params(drive__amplitude=0.0, species__smooth__mu_r=0.0, species__rough__mu_r=0.0,
                    contact__sphere_friction=0.0)
    e = p.contact.restitution
    c = math.sqrt(1 - b_frac**2)
    nrm = np.array([-c, -b_frac])  # from sphere 1 to sphere 0 at contact
    vpre = np.array([[v, 0.0], [0.0, 0.0]])
    jn = 0.5 * (1 + e) * (vpre[0] - vpre[1]) @ nrm  # normal velocity change of each (equal masses)
    vprime = np.array([vpre[0] - jn * nrm, vpre[1] + jn * nrm])
    target = (5 * vprime + 2 * vpre) / 7
    res = _two_sphere(p, b_frac, v, codes)
    rows = []
    for k in (0, 1):
        for a, axis in enumerate("xy"):
            rows.append(Row("oblique collision b = d/2 (nu_k = 0)", f"v{k + 1}{axis}_f", "m/s",
                            _get(res, "ours", lambda f: f[-1]["velocity"][k, a]),
                            _get(res, "lammps", lambda f: f[-1]["velocity"][k, a]), float(target[k, a]),
                            tol=1e-3 * v, tol_analytic=5e-3 * v, note=_CONTACT_NOTE))
    return rows


def into_wall(codes=CODES, v: float = 0.1) -> list[Row]:
    """Rolling sphere into the right wall, head-on (T8): v_f = (2 - 5 e) V / 7."""
    rows = []
    for label, nu_w in (("nu_w = 0", 0.0), ("with friction", "species")):
        p = base_params(drive__amplitude=0.0, species__smooth__mu_r=0.0, species__rough__mu_r=0.0,
                        contact__wall_friction=nu_w)
        r = p.spheres.radius
        e = p.contact.restitution  # walls: k_w = 2k and gamma_N,w = gamma_N give the pairs' e
        pos = np.array([[p.box.length - r - 0.1 * p.spheres.diameter, 0.5 * p.box.width]])
        vel = np.array([[v, 0.0]])
        res = run_both(p, pos, [0], vel, _rolling_omega(vel, r), [True], n_steps=_steps(p, 0.06), every=100,
                       codes=codes)
        exact = nu_w == 0.0
        rows.append(Row(f"rolling into a wall ({label})", "v_f", "m/s",
                        _get(res, "ours", lambda f: f[-1]["velocity"][0, 0]),
                        _get(res, "lammps", lambda f: f[-1]["velocity"][0, 0]),
                        (2 - 5 * e) * v / 7 if exact else None, tol=1e-3 * v if exact else 0.1 * v,
                        tol_analytic=5e-3 * v, note=_CONTACT_NOTE if exact else _VERTICAL_NOTE))
    return rows


# ---- contact.vertical_friction: the full 3D friction, as LAMMPS has it (MODEL.md 4.3) ------------
_VF_NOTE = "codes 1 % of V with the option on (measured <= 0.4 %); off must differ by >= 2 % of V"


def _after_contact(frames, touching) -> dict:
    """The first frame after the frames where ``touching(frame)`` held."""
    seen = False
    for f in frames:
        if touching(f):
            seen = True
        elif seen:
            return f
    raise ValueError("no contact ended in the run")


def _vf_rows(case: str, quantities, on: dict, off: dict, lammps: dict | None, analytic: dict) -> list[Row]:
    rows = []
    for q in quantities:
        ref = None if lammps is None else lammps[q]
        a = analytic.get(q)
        rows.append(Row(f"{case} (option on)", q, "-", on[q], ref, a, tol=0.01, tol_analytic=0.01 if a is None
                        else analytic["tol"], note=_VF_NOTE))
        rows.append(Row(f"{case} (option off)", q, "-", off[q], ref, None, tol=math.inf, min_diff=0.02,
                        note="EPL model: no friction on the vertical slip"))
    return rows


def vertical_friction(codes=CODES, v: float = 0.1) -> list[Row]:
    """Collisions of rolling spheres with the full 3D friction (``contact.vertical_friction``):
    ours with the option on against LAMMPS (whose slip is always 3D) within 1 % of V, ours with it
    off differing by at least 2 % of V. A sphere rolling at V into the right wall (nu_w = 0.02,
    Coulomb-limited, analytic MODEL.md 4.3: R w_y / V = 1 - (5/2) nu_w (1+e) after the impact,
    v_f = (2 - 5e - 5 nu_w (1+e)) V / 7 after the slide; and nu_w = mu_k, viscous-limited), and
    into a resting sphere head-on (nu_k = mean mu_k). Spins are read in the first frame (every 20
    steps) after the contact; velocities at the end, once both roll."""
    rows = []
    base = dict(drive__amplitude=0.0, species__smooth__mu_r=0.0, species__rough__mu_r=0.0)
    for nu_w in (0.02, "species"):
        res = {}
        for on in (False, True):
            p = base_params(**base, contact__wall_friction=nu_w, contact__vertical_friction=on)
            r, e = p.spheres.radius, p.contact.restitution
            pos = np.array([[p.box.length - r - 0.1 * p.spheres.diameter, 0.5 * p.box.width]])
            vel = np.array([[v, 0.0]])
            want = codes if on else tuple(c for c in codes if c == "ours")
            out = run_both(p, pos, [0], vel, _rolling_omega(vel, r), [True], n_steps=_steps(p, 0.06), every=20,
                           codes=want)
            for code, frames in out.items():
                f = _after_contact(frames, lambda f: f["position"][0, 0] > p.box.length - r)
                res[(code, on)] = {"R w_y / V after the impact": f["angular_velocity"][0, 1] * r / v,
                                   "v_f / V": frames[-1]["velocity"][0, 0] / v}
        analytic = {}
        if nu_w == 0.02:
            analytic = {"R w_y / V after the impact": 1 - 2.5 * nu_w * (1 + e),
                        "v_f / V": (2 - 5 * e - 5 * nu_w * (1 + e)) / 7, "tol": 0.005}
        if ("ours", True) in res:
            rows += _vf_rows(f"rolling into a wall, nu_w = {nu_w}", list(res[("ours", True)]), res[("ours", True)],
                             res[("ours", False)], res.get(("lammps", True)), analytic)
    res = {}
    for on in (False, True):
        p = base_params(**base, contact__vertical_friction=on)
        r, d = p.spheres.radius, p.spheres.diameter
        want = codes if on else tuple(c for c in codes if c == "ours")
        x0, y0 = 0.4 * p.box.length, 0.5 * p.box.width
        pos = np.array([[x0, y0], [x0 + 1.1 * d, y0]])
        vel = np.array([[v, 0.0], [0.0, 0.0]])
        out = run_both(p, pos, [0, 0], vel, _rolling_omega(vel, r), [True, True], n_steps=_steps(p, 0.07),
                       every=20, codes=want)
        for code, frames in out.items():
            f = _after_contact(frames, lambda f: np.linalg.norm(f["position"][1] - f["position"][0]) < d)
            res[(code, on)] = {"R w1_y / V after the impact": f["angular_velocity"][0, 1] * r / v,
                               "R w2_y / V after the impact": f["angular_velocity"][1, 1] * r / v,
                               "v1_f / V": frames[-1]["velocity"][0, 0] / v,
                               "v2_f / V": frames[-1]["velocity"][1, 0] / v}
    if ("ours", True) in res:
        rows += _vf_rows("head-on rolling collision, nu_k = mean", list(res[("ours", True)]), res[("ours", True)],
                         res[("ours", False)], res.get(("lammps", True)), {})
    return rows


# ---- the C1 tray ----------------------------------------------------------------------------------
def c1_initial_state(params: Params, n: int = 2000, spacing: float = 4.2e-3, speed: float = 0.05, seed: int = 1):
    """C1's start: a hexagonal lattice (as the LAMMPS reference deck's mk_c1_data.py, benchmarks/lammps/),
    rough left of L/2
    and smooth right, Gaussian in-plane velocities (std ``speed`` [m/s] per component), no spin.

    Returns: position (n, 2) [m], species (n,), velocity (n, 2) [m/s], omega (n, 3), rolling (n,).
    """
    r = params.spheres.radius
    length, width = params.box.length, params.box.width
    h = spacing * math.sqrt(3) / 2
    pts = []
    j = 0
    while r + j * h <= width - r + 1e-12 and len(pts) < n:
        off = spacing / 2 if j % 2 else 0.0
        i = 0
        while r + off + i * spacing <= length - r + 1e-12:
            pts.append((r + off + i * spacing, r + j * h))
            i += 1
        j += 1
    pos = np.array(pts[:n])
    if len(pos) < n:
        raise ValueError(f"only {len(pos)} lattice sites fit the box")
    species = np.where(pos[:, 0] < 0.5 * length, 1, 0).astype(np.int8)
    rng = np.random.default_rng(seed)
    vel = rng.normal(0.0, speed, size=(n, 2))
    return pos, species, vel, np.zeros((n, 3)), np.zeros(n, bool)


def tray_statistics(frames: list[dict], params: Params) -> dict:
    """Per frame: time [s], kinetic energy (plate frame, in-plane translation + rotation) [J],
    fraction rolling (slip |u| < 1e-4 m/s in both codes), mean speed |v| of each species [m/s]."""
    m, inertia = params.spheres.mass, params.spheres.inertia
    out = {"time": [], "kinetic": [], "rolling": [], "speed_smooth": [], "speed_rough": []}
    for f in frames:
        v, w, s = f["velocity"], f["angular_velocity"], f["species"]
        out["time"].append(f["time"])
        out["kinetic"].append(0.5 * m * float((v**2).sum()) + 0.5 * inertia * float((w**2).sum()))
        out["rolling"].append(float(np.mean(f["rolling"])))
        speed = np.hypot(v[:, 0], v[:, 1])
        out["speed_smooth"].append(float(speed[s == 0].mean()))
        out["speed_rough"].append(float(speed[s == 1].mean()))
    return {k: np.array(v) for k, v in out.items()}


def c1_tray(codes=CODES, n_steps: int = 4000, every: int = 200, sphere_friction="mean",
            wall_friction="species") -> tuple[list[Row], dict]:
    """2000 spheres of C1, shaken, from the lattice start, for ``n_steps`` steps: statistics at the
    end and averaged over the run. Returns (rows, per-frame statistics of each code).

    Tolerances: the two codes' trajectories decorrelate after a few collisions, so only statistics
    can agree; 2000 spheres give ~2 % sampling noise on a mean speed. Held to: kinetic energy
    within 5 %, fraction rolling within 0.05, mean speed per species within 5 % with the sphere and
    wall tangential friction off (the like-for-like mapping); 10 % with it on, where LAMMPS's
    friction on the vertical slip of rolling spins removes a few % more energy.
    """
    p = base_params(contact__sphere_friction=sphere_friction, contact__wall_friction=wall_friction)
    pos, species, vel, omg, rolling = c1_initial_state(p)
    res = run_both(p, pos, species, vel, omg, rolling, n_steps=n_steps, every=every, codes=codes)
    stats = {code: tray_statistics(fr, p) for code, fr in res.items()}
    clean = sphere_friction == 0.0 and wall_friction == 0.0
    label = "C1 tray" + (" (nu_k = nu_w = 0)" if clean else "")
    # with tangential friction LAMMPS also brakes the rolling spins in collisions (mapping limit)
    rel_tol = 0.05 if clean else 0.10
    rows = []
    for key, name, unit, rel in (("kinetic", "kinetic energy", "J", rel_tol),
                                 ("rolling", "fraction rolling", "-", None),
                                 ("speed_smooth", "mean speed smooth", "m/s", rel_tol),
                                 ("speed_rough", "mean speed rough", "m/s", rel_tol)):
        for where, pick in (("end", lambda a: float(a[-1])), ("run mean", lambda a: float(np.mean(a[1:])))):
            vals = {c: pick(stats[c][key]) for c in stats}
            ref = vals.get("lammps", vals.get("ours"))
            tol = 0.05 if rel is None else rel * abs(ref)
            rows.append(Row(label, f"{name} ({where})", unit, vals.get("ours"), vals.get("lammps"), None, tol=tol,
                            note="0.05 absolute" if rel is None else f"{int(rel * 100)} %"))
    return rows, {c: {k: v.tolist() for k, v in s.items()} for c, s in stats.items()}


#: The small cases (single spheres and pairs), in table order.
SMALL_CASES = (rolling_deceleration, slide_to_roll, shaken_floor, head_on, oblique, into_wall, vertical_friction)
