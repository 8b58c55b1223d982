"""Model parameters: frozen dataclasses in SI units, loaded from TOML and validated.

Every physical number of the model (MODEL.md sections 8 and 12) is a field here, with its unit in
the docstring. Derived quantities (mass, moment of inertia, collision time, damping from the
restitution, the default time step) are properties, so they can never disagree with the inputs.

``load_params(name_or_path, overrides)`` reads a shipped config (``"c1"``, ``"c2"``) or a TOML file
and applies dotted overrides (``{"drive.amplitude": 0.02}``). Unknown keys, wrong types and
unphysical values raise :class:`ConfigError` naming the key and the file.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised only on Python 3.10
    import tomli as tomllib

from .errors import ConfigError

#: Gravitational acceleration [m s^-2] (MODEL.md section 8 uses 981 cm s^-2).
GRAVITY = 9.81

SMOOTH = 0  #: species index of the smooth (light, "l") spheres
ROUGH = 1  #: species index of the rough (dark, "d") spheres
ABSENT = -1  #: species value of an empty slot (a replica with fewer spheres)
SPECIES_NAMES = ("smooth", "rough")


def _check(cond: bool, key: str, msg: str) -> None:
    if not cond:
        raise ConfigError(f"{key}: {msg}")


def _positive(value: float, key: str) -> None:
    _check(value > 0 and math.isfinite(value), key, f"must be a positive finite number (got {value!r})")


def _non_negative(value: float, key: str) -> None:
    _check(value >= 0 and math.isfinite(value), key, f"must be a non-negative finite number (got {value!r})")


@dataclass(frozen=True)
class SpheresParams:
    """Steel spheres (MODEL.md section 8)."""

    diameter: float = 4.05e-3  #: sphere diameter d [m]
    density: float = 7850.0  #: material density [kg m^-3]

    def __post_init__(self) -> None:
        _positive(self.diameter, "spheres.diameter")
        _positive(self.density, "spheres.density")

    @property
    def radius(self) -> float:
        """R = d/2 [m]."""
        return 0.5 * self.diameter

    @property
    def mass(self) -> float:
        """m = rho pi d^3 / 6 [kg]."""
        return self.density * math.pi * self.diameter**3 / 6.0

    @property
    def inertia(self) -> float:
        """I = (2/5) m R^2 for a solid sphere [kg m^2] (MODEL.md section 2)."""
        return 0.4 * self.mass * self.radius**2


@dataclass(frozen=True)
class SpeciesParams:
    """Friction coefficients of one species against the substrate (MODEL.md section 8)."""

    mu_s: float  #: static friction coefficient (cap while rolling) [-]
    mu_k: float  #: kinetic (sliding) friction coefficient [-]
    mu_r: float  #: rolling friction coefficient, as measured (see substrate.rolling_friction) [-]

    def _validate(self, name: str) -> None:
        for key in ("mu_s", "mu_k", "mu_r"):
            _non_negative(getattr(self, key), f"species.{name}.{key}")
        # static friction caps the rolling sphere, kinetic the sliding one: mu_s < mu_k would make
        # sliding stick harder than rolling (MODEL.md 3.2), a typo rather than a model
        _check(self.mu_s >= self.mu_k, f"species.{name}.mu_s",
               f"must be >= species.{name}.mu_k (got mu_s = {self.mu_s!r} < mu_k = {self.mu_k!r})")


@dataclass(frozen=True)
class ContactParams:
    """Sphere-sphere and sphere-wall collisions (MODEL.md sections 4 and 5)."""

    stiffness: Any = "profile"  #: normal spring k [N m^-1], or "profile": from numerics.profile
    restitution: float = 0.90  #: normal restitution e of a pair collision [-] (gamma_N from it)
    sphere_friction: Any = "mean"  #: nu_k: "mean" of the two species' mu_k, or a number [-]
    wall_stiffness_factor: float = 2.0  #: k_w / k [-]; 2 gives walls the pairs' t_c and e
    wall_restitution: Any = "same"  #: "same" (gamma_N,w = gamma_N) or a restitution in (0, 1]
    wall_friction: Any = "species"  #: nu_w: "species" (the sphere's mu_k) or a number [-]
    #: MODEL.md section 4.3: the tangential force of every pair and wall contact acts on the full
    #: slip of the contact points, in-plane and vertical (false: the EPL's in-plane force only)
    vertical_friction: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.stiffness, str):
            _check(self.stiffness == "profile", "contact.stiffness",
                   f'must be "profile" or a stiffness in N/m (got {self.stiffness!r})')
        else:
            _positive(self.stiffness, "contact.stiffness")
        _check(0 < self.restitution <= 1, "contact.restitution", f"must be in (0, 1] (got {self.restitution!r})")
        if isinstance(self.sphere_friction, str):
            _check(self.sphere_friction == "mean", "contact.sphere_friction",
                   f'must be "mean" or a number (got {self.sphere_friction!r})')
        else:
            _non_negative(self.sphere_friction, "contact.sphere_friction")
        _positive(self.wall_stiffness_factor, "contact.wall_stiffness_factor")
        if isinstance(self.wall_restitution, str):
            _check(self.wall_restitution == "same", "contact.wall_restitution",
                   f'must be "same" or a number in (0, 1] (got {self.wall_restitution!r})')
        else:
            _check(0 < self.wall_restitution <= 1, "contact.wall_restitution",
                   f"must be in (0, 1] (got {self.wall_restitution!r})")
        if isinstance(self.wall_friction, str):
            _check(self.wall_friction == "species", "contact.wall_friction",
                   f'must be "species" or a number (got {self.wall_friction!r})')
        else:
            _non_negative(self.wall_friction, "contact.wall_friction")
        _check(isinstance(self.vertical_friction, bool), "contact.vertical_friction",
               f"must be true or false (got {self.vertical_friction!r})")


#: Largest plate tilt [rad] (MODEL.md 3.5): the option is a small-angle model (the load is kept at
#: m g cos(theta), an error of tilt^2 / 2 <= 5e-3).
MAX_TILT = 0.1


@dataclass(frozen=True)
class SubstrateParams:
    """Sphere-substrate contact (MODEL.md section 3)."""

    #: "deceleration": a rolling sphere decelerates at mu_r g (default, MODEL.md 3.3);
    #: "force": a force mu_r N at the centre, deceleration (5/7) mu_r g (LAMMPS "rolling sds").
    rolling_friction: str = "deceleration"
    #: False is the "always rolling" ablation: the no-slip impulse is never capped (EPL, DES).
    sliding: bool = True
    #: Open choice 5 of MODEL.md section 12: apply rolling friction while sliding too (default no).
    rolling_friction_while_sliding: bool = False
    #: A tilted plate (MODEL.md 3.5): the plate rises by tilt_x [rad] towards +x and tilt_y [rad]
    #: towards +y; a level plate is 0 (the default). A small-angle option, |tilt| <= MAX_TILT.
    tilt_x: float = 0.0
    tilt_y: float = 0.0

    def __post_init__(self) -> None:
        _check(self.rolling_friction in ("deceleration", "force"), "substrate.rolling_friction",
               f'must be "deceleration" or "force" (got {self.rolling_friction!r})')
        for key in ("tilt_x", "tilt_y"):
            v = getattr(self, key)
            _check(math.isfinite(v) and abs(v) <= MAX_TILT, f"substrate.{key}",
                   f"must be an angle in [-{MAX_TILT}, {MAX_TILT}] rad (a slightly tilted plate, "
                   f"MODEL.md 3.5; got {v!r})")

    @property
    def rolling_force_factor(self) -> float:
        """F_r / (mu_r N): 7/5 in the deceleration convention, 1 in the force convention."""
        return 1.4 if self.rolling_friction == "deceleration" else 1.0


@dataclass(frozen=True)
class DriveParams:
    """Horizontal shaking of the plate, x_s(t) = A sin(omega t) (MODEL.md section 1)."""

    amplitude: float = 0.018  #: A [m]
    frequency: float = 1.339  #: f [Hz]

    def __post_init__(self) -> None:
        _non_negative(self.amplitude, "drive.amplitude")
        _non_negative(self.frequency, "drive.frequency")

    @property
    def omega(self) -> float:
        """Angular frequency 2 pi f [rad s^-1]."""
        return 2.0 * math.pi * self.frequency

    @property
    def gamma(self) -> float:
        """Dimensionless peak plate acceleration Gamma = A omega^2 / g [-]."""
        return self.amplitude * self.omega**2 / GRAVITY


@dataclass(frozen=True)
class BoxParams:
    """The container, in the plate frame: 0 <= x <= length, 0 <= y <= width (MODEL.md section 8)."""

    length: float = 0.2873  #: L along the shaking [m]
    width: float = 0.1123  #: W transverse [m]
    transverse: str = "walls"  #: "walls" (rigid, inelastic) or "periodic" in y

    def __post_init__(self) -> None:
        _positive(self.length, "box.length")
        _positive(self.width, "box.width")
        _check(self.transverse in ("walls", "periodic"), "box.transverse",
               f'must be "walls" or "periodic" (got {self.transverse!r})')


@dataclass(frozen=True)
class HillParams:
    """The C2 bent plate (MODEL.md section 6); height 0 is the flat C1 plate."""

    height: float = 0.0  #: h, crest height above the left wall [m]
    crest: float = 0.5  #: crest position x_c as a fraction of the box length [-]
    right_slope_factor: float = 5.0  #: s_R / tan(theta_L): how much steeper the right side is [-]
    absorbing_right_wall: bool = False  #: remove spheres that reach x > L - d (MODEL.md section 6)
    #: x_f / L: a flat approach from the left wall to x_f where the left slope starts (MODEL.md
    #: section 6.1); 0 = the bent plate (slope from the wall). Must be below ``crest``.
    foot: float = 0.0

    def __post_init__(self) -> None:
        _non_negative(self.height, "hill.height")
        _check(0 < self.crest < 1, "hill.crest", f"must be in (0, 1) (got {self.crest!r})")
        _non_negative(self.right_slope_factor, "hill.right_slope_factor")
        _check(0 <= self.foot < self.crest, "hill.foot",
               f"must be in [0, hill.crest) = [0, {self.crest!r}) (got {self.foot!r})")


@dataclass(frozen=True)
class AnatomyParams:
    """Where the dense layer at the left wall ends, for the escape anatomy (MODEL.md section 13).

    The layer edge of a replica with n spheres still in play (left of the crest, never crossed) is
    ``x_e = edge_margin d + n (pi d^2 / 4) / (edge_fill W)``: the depth of a layer of n spheres at
    area fraction ``edge_fill`` across the box width W, plus a margin. It is a diagnostic only:
    it changes no force and no trajectory.
    """

    edge_fill: float = 0.5  #: area fraction of the driven layer used for its depth [-]
    edge_margin: float = 3.0  #: margin added to the layer depth, in sphere diameters [-]

    def __post_init__(self) -> None:
        _check(0.05 <= self.edge_fill <= 0.907, "anatomy.edge_fill",
               f"must be in [0.05, 0.907] (got {self.edge_fill!r})")
        _check(0.5 <= self.edge_margin <= 50, "anatomy.edge_margin",
               f"must be in [0.5, 50] sphere diameters (got {self.edge_margin!r})")


@dataclass(frozen=True)
class NumericsProfile:
    """A named choice of the two numerics that set the step count: k and dt (issue 13).

    k = ``stiffness_mgd`` x m g / d with m g / d rounded down to four digits as the shipped
    configs always had it (1e4 m g/d = 6613 N/m; computed as floor(1e4 m g/d) / (1e4 /
    stiffness_mgd), so k = 1e4 m g/d is 6613.0 N/m and 1e3 is 661.3 N/m to the bit, the values
    earlier runs and probes set by hand); dt = t_c / ``dt_divisor`` with t_c the pair collision
    time at that k. Used where ``contact.stiffness = "profile"`` and ``numerics.dt = "auto"``; a number
    set for either (config file, ``--set``, a sweep or calibration override) wins over the profile.
    """

    name: str
    stiffness_mgd: float  #: k in units of m g / d [-]
    dt_divisor: float     #: dt = t_c / dt_divisor [-]
    provisional: bool     #: not backed by the convergence study (docs/results/numerics-convergence)
    note: str


#: The numerics profiles (MODEL.md §7.1). "reference" is the default; "fast" is the fastest pair the
#: convergence study (docs/results/numerics-convergence) supports for both C1 and C2: the same k,
#: 20 steps per collision instead of 50 (2.5x fewer steps). Softer contacts are not: at k = 3e3
#: m g/d the dense C1 pack runs 20 % hotter, at 1e3 it trips the overlap guard.
PROFILES = {
    "reference": NumericsProfile("reference", 1.0e4, 50.0, False, "k = 1e4 m g/d, dt = t_c/50"),
    "fast": NumericsProfile("fast", 1.0e4, 20.0, False,
                            "k = 1e4 m g/d, dt = t_c/20 (2.5x fewer steps): agrees with the reference on every "
                            "C2 observable and on C1's but one (the normal dashpot's share of the dissipation, "
                            "+1.4 %) in the convergence study"),
}
DEFAULT_PROFILE = "reference"


@dataclass(frozen=True)
class NumericsParams:
    """Time stepping and neighbour search (MODEL.md section 7)."""

    profile: str = DEFAULT_PROFILE  #: "reference" or "fast" (:data:`PROFILES`): k and dt when not set
    dt: Any = "auto"  #: time step [s], or "auto" = collision time / the profile's divisor (50 reference)
    precision: str = "f64"  #: "f64" (default, MODEL.md section 1) or "f32"
    cell_capacity: int = 8  #: spheres one neighbour cell can hold; overflow is an error
    neighbour_capacity: int = 16  #: Verlet-list slots per sphere; overflow is an error
    skin: float = 0.3  #: Verlet skin as a fraction of d; list cut-off is (1 + skin) d
    max_overlap: float = 0.1  #: stability guard: largest allowed overlap as a fraction of d

    def __post_init__(self) -> None:
        _check(self.profile in PROFILES, "numerics.profile",
               f"must be one of {', '.join(PROFILES)} (got {self.profile!r})")
        if isinstance(self.dt, str):
            _check(self.dt == "auto", "numerics.dt", f'must be "auto" or seconds (got {self.dt!r})')
        else:
            _positive(self.dt, "numerics.dt")
        _check(self.precision in ("f64", "f32"), "numerics.precision",
               f'must be "f64" or "f32" (got {self.precision!r})')
        _check(isinstance(self.cell_capacity, int) and self.cell_capacity >= 2, "numerics.cell_capacity",
               f"must be an integer >= 2 (got {self.cell_capacity!r})")
        _check(isinstance(self.neighbour_capacity, int) and self.neighbour_capacity >= 4,
               "numerics.neighbour_capacity", f"must be an integer >= 4 (got {self.neighbour_capacity!r})")
        _check(0.05 <= self.skin <= 1.0, "numerics.skin", f"must be in [0.05, 1] (got {self.skin!r})")
        _check(0 < self.max_overlap < 0.5, "numerics.max_overlap",
               f"must be in (0, 0.5) (got {self.max_overlap!r})")


def _restitution_damping(e: float, omega0: float) -> float:
    """gamma such that a damped oscillator of natural frequency omega0 has restitution e [s^-1].

    MODEL.md section 4.1: gamma = 2 ln(1/e) omega0 / sqrt(pi^2 + ln^2 e).
    """
    ln_e = math.log(e)
    return -2.0 * ln_e * omega0 / math.sqrt(math.pi**2 + ln_e**2)


@dataclass(frozen=True)
class Params:
    """All model parameters of one simulation, SI units. Build with :func:`load_params`."""

    spheres: SpheresParams = field(default_factory=SpheresParams)
    smooth: SpeciesParams = field(default_factory=lambda: SpeciesParams(0.33, 0.10, 1.9e-3))
    rough: SpeciesParams = field(default_factory=lambda: SpeciesParams(0.41, 0.12, 4.2e-3))
    contact: ContactParams = field(default_factory=ContactParams)
    substrate: SubstrateParams = field(default_factory=SubstrateParams)
    drive: DriveParams = field(default_factory=DriveParams)
    box: BoxParams = field(default_factory=BoxParams)
    hill: HillParams = field(default_factory=HillParams)
    numerics: NumericsParams = field(default_factory=NumericsParams)
    anatomy: AnatomyParams = field(default_factory=AnatomyParams)
    source: str = "<defaults>"  #: where the parameters came from (for messages and provenance)

    def __post_init__(self) -> None:
        self.smooth._validate("smooth")
        self.rough._validate("rough")
        d = self.spheres.diameter
        _check(self.box.length > 3 * d and self.box.width > 3 * d, "box",
               f"must be at least 3 sphere diameters in each direction (d = {d} m)")
        # the drive's pseudo-force alone, A w^2 per step (symplectic Euler: A w^2 dt^2 of motion),
        # must not carry a resting sphere past the overlap guard in one step: such a run fails at
        # its first step (an infinite Gamma, or a sphere through a wall), so it is refused here
        step = self.drive.amplitude * self.drive.omega**2 * self.dt**2
        limit = self.numerics.max_overlap * d
        _check(math.isfinite(self.drive.gamma) and step <= limit, "drive.amplitude",
               f"{self.drive.amplitude!r} m at {self.drive.frequency!r} Hz gives Gamma = {self.drive.gamma:.3g}, a "
               f"drive that moves a sphere {step:.3g} m in one step of {self.dt:.3g} s, more than the "
               f"{limit:.3g} m (numerics.max_overlap x d) the stability guard allows")

    # ---- derived quantities -------------------------------------------------------------------
    @property
    def species(self) -> tuple[SpeciesParams, SpeciesParams]:
        """(smooth, rough), indexed by species number."""
        return (self.smooth, self.rough)

    @property
    def reduced_mass(self) -> float:
        """m_bar = m/2 of a pair of equal spheres [kg]."""
        return 0.5 * self.spheres.mass

    @property
    def profile(self) -> NumericsProfile:
        """The numerics profile in force (numerics.profile)."""
        return PROFILES[self.numerics.profile]

    @property
    def stiffness(self) -> float:
        """k [N m^-1]: contact.stiffness, or the profile's (:class:`NumericsProfile`)."""
        if self.contact.stiffness == "profile":
            s = self.spheres
            return float(math.floor(1.0e4 * s.mass * GRAVITY / s.diameter)) / (1.0e4 / self.profile.stiffness_mgd)
        return float(self.contact.stiffness)

    @property
    def omega0(self) -> float:
        """Undamped contact frequency sqrt(k / m_bar) [rad s^-1]."""
        return math.sqrt(self.stiffness / self.reduced_mass)

    @property
    def gamma_n(self) -> float:
        """Normal damping rate gamma_N of a pair from the restitution [s^-1] (MODEL.md 4.1)."""
        return _restitution_damping(self.contact.restitution, self.omega0)

    @property
    def wall_stiffness(self) -> float:
        """k_w [N m^-1]."""
        return self.contact.wall_stiffness_factor * self.stiffness

    @property
    def wall_omega0(self) -> float:
        """sqrt(k_w / m) [rad s^-1]: the wall contact's natural frequency (m_bar,w = m)."""
        return math.sqrt(self.wall_stiffness / self.spheres.mass)

    @property
    def gamma_n_wall(self) -> float:
        """Wall damping rate gamma_N,w [s^-1]: gamma_N ("same") or from wall_restitution."""
        if self.contact.wall_restitution == "same":
            return self.gamma_n
        return _restitution_damping(float(self.contact.wall_restitution), self.wall_omega0)

    @property
    def collision_time(self) -> float:
        """Duration t_c = pi / omega_d of a pair contact [s] (MODEL.md 4.1)."""
        g = self.gamma_n
        return math.pi / math.sqrt(self.omega0**2 - 0.25 * g * g)

    @property
    def dt(self) -> float:
        """Time step [s]: numerics.dt, or collision_time / the profile's divisor when "auto" (MODEL.md 7)."""
        if self.numerics.dt == "auto":
            return self.collision_time / self.profile.dt_divisor
        return float(self.numerics.dt)

    def numerics_record(self) -> dict[str, Any]:
        """What a manifest records of the numerics: profile, resolved k and dt, and where each came from."""
        return {"profile": self.numerics.profile, "provisional": self.profile.provisional,
                "stiffness": self.stiffness, "dt": self.dt, "collision_time": self.collision_time,
                "steps_per_collision": self.collision_time / self.dt,
                "stiffness_from": "profile" if self.contact.stiffness == "profile" else "contact.stiffness",
                "dt_from": "profile" if self.numerics.dt == "auto" else "numerics.dt"}

    @property
    def crest_x(self) -> float:
        """x_c, the crest position [m]."""
        return self.hill.crest * self.box.length

    @property
    def layer_edge(self) -> tuple[float, float]:
        """(x_0 [m], dx_e/dn [m per sphere]): the layer edge is x_0 + n dx_e/dn with n spheres in
        play (MODEL.md section 13, :class:`AnatomyParams`)."""
        d, a = self.spheres.diameter, self.anatomy
        return a.edge_margin * d, math.pi * d * d / (4.0 * a.edge_fill * self.box.width)

    @property
    def foot_x(self) -> float:
        """x_f, where the left slope starts [m] (0: at the left wall; MODEL.md section 6.1)."""
        return self.hill.foot * self.box.length

    @property
    def left_slope(self) -> float:
        """tan(theta_L) = h / (x_c - x_f) [-] (0 on a flat plate)."""
        return self.hill.height / (self.crest_x - self.foot_x)

    @property
    def right_slope(self) -> float:
        """s_R = right_slope_factor * tan(theta_L) [-]: the descent to the right of the crest."""
        return self.hill.right_slope_factor * self.left_slope

    # ---- conversion ---------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict with the TOML layout (for manifests and round trips)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            if f.name == "source":
                continue
            value = getattr(self, f.name)
            if f.name in ("smooth", "rough"):
                out.setdefault("species", {})[f.name] = dataclasses.asdict(value)
            else:
                out[f.name] = dataclasses.asdict(value)
        return out

    def with_overrides(self, overrides: Mapping[str, Any], source: str | None = None,
                       origin: str | None = None) -> "Params":
        """A copy with dotted-key overrides applied (``{"species.rough.mu_r": 5e-3}``).

        ``source`` becomes the copy's :attr:`source`; ``origin`` is what an error names as the
        overrides' source instead (``"overrides"``, ``"`axes`"``: the file was valid, the override
        is not).
        """
        src = source or self.source
        tree = self.to_dict()
        for key, value in overrides.items():
            _set_dotted(tree, key, value, origin or src)
        try:
            return params_from_dict(tree, src)
        except ConfigError as exc:
            msg = str(exc)
            if origin is None:
                raise
            raise ConfigError(f"{origin}: {msg[len(src) + 2:] if msg.startswith(src + ': ') else msg}") from None


# ---- TOML loading ---------------------------------------------------------------------------------
_SECTIONS = {
    "spheres": SpheresParams,
    "contact": ContactParams,
    "substrate": SubstrateParams,
    "drive": DriveParams,
    "box": BoxParams,
    "hill": HillParams,
    "numerics": NumericsParams,
    "anatomy": AnatomyParams,
}


def _set_dotted(tree: dict, key: str, value: Any, source: str) -> None:
    parts = key.split(".")
    node = tree
    for p in parts[:-1]:
        if p not in node or not isinstance(node[p], dict):
            raise ConfigError(f"{source}: unknown parameter '{key}'")
        node = node[p]
    if parts[-1] not in node:
        raise ConfigError(f"{source}: unknown parameter '{key}'")
    node[parts[-1]] = value


def _coerce(cls: type, name: str, raw: Mapping[str, Any], source: str):
    """Build dataclass ``cls`` from ``raw``, type-checking each key against the field's default."""
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{source}: [{name}] must be a table")
    known = {f.name: f for f in fields(cls)}
    kwargs = {}
    for key, value in raw.items():
        full = f"{name}.{key}"
        if key not in known:
            raise ConfigError(f"{source}: unknown key '{full}' (known: {', '.join(sorted(known))})")
        f = known[key]
        default = f.default if f.default is not dataclasses.MISSING else None
        kwargs[key] = _check_type(full, value, default, source)
    try:
        return cls(**kwargs)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None
    except TypeError as exc:
        raise ConfigError(f"{source}: [{name}] {exc}") from None


def _check_type(key: str, value: Any, default: Any, source: str) -> Any:
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{source}: {key} must be true or false (got {value!r})")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{source}: {key} must be an integer (got {value!r})")
        return value
    if isinstance(default, float) or default is None:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{source}: {key} must be a number (got {value!r})")
        return _float(value, key, source)
    if isinstance(default, str):
        # string-or-number fields ("auto" | seconds, "mean" | number, ...) and pure string fields
        if isinstance(value, bool) or not isinstance(value, (str, int, float)):
            raise ConfigError(f"{source}: {key} must be a string or a number (got {value!r})")
        return _float(value, key, source) if isinstance(value, int) else value
    return value


def _float(value, key: str, source: str) -> float:
    try:
        return float(value)
    except OverflowError:
        raise ConfigError(f"{source}: {key} is too large to be a number ({len(str(abs(value)))} digits)") from None


#: TOML 1.0: integers are 64-bit; a longer one "must" be an error (tomllib accepts any length).
_INT64 = 2**63


def check_toml_integers(tree: Any, source: str, prefix: str = "") -> None:
    """ConfigError naming the key of any integer outside the 64-bit range TOML allows."""
    if isinstance(tree, Mapping):
        for k, v in tree.items():
            check_toml_integers(v, source, f"{prefix}{k}.")
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            check_toml_integers(v, source, f"{prefix[:-1]}[{i}].")
    elif isinstance(tree, int) and not isinstance(tree, bool) and not -_INT64 <= tree < _INT64:
        raise ConfigError(f"{source}: {prefix[:-1] or 'value'} is an integer of {len(str(abs(tree)))} digits "
                          f"(TOML integers are 64-bit)")


def params_from_dict(tree: Mapping[str, Any], source: str = "<dict>") -> Params:
    """Build validated :class:`Params` from a nested dict with the TOML layout."""
    kwargs: dict[str, Any] = {}
    for name, raw in tree.items():
        if name == "species":
            if not isinstance(raw, Mapping):
                raise ConfigError(f"{source}: [species] must be a table")
            for sp, sraw in raw.items():
                if sp not in SPECIES_NAMES:
                    raise ConfigError(f"{source}: unknown species '{sp}' (known: smooth, rough)")
                if not isinstance(sraw, Mapping):
                    raise ConfigError(f"{source}: species.{sp} must be a table with mu_s, mu_k, mu_r "
                                      f"(got {sraw!r})")
                base = dataclasses.asdict(getattr(Params(), sp))
                unknown = set(sraw) - set(base)
                if unknown:
                    raise ConfigError(f"{source}: unknown key 'species.{sp}.{sorted(unknown)[0]}' "
                                      f"(known: mu_s, mu_k, mu_r)")
                merged = {**base, **{k: _check_type(f"species.{sp}.{k}", v, 0.0, source) for k, v in sraw.items()}}
                kwargs[sp] = SpeciesParams(**merged)
        elif name in _SECTIONS:
            kwargs[name] = _coerce(_SECTIONS[name], name, raw, source)
        else:
            raise ConfigError(f"{source}: unknown section [{name}] (known: species, {', '.join(_SECTIONS)})")
    try:
        return Params(**kwargs, source=source)
    except ConfigError as exc:
        msg = str(exc)
        raise ConfigError(msg if msg.startswith(source) else f"{source}: {msg}") from None


def config_path(name: str) -> Path:
    """Path of a shipped config (``"c1"`` -> ``taichi_seg/configs/c1.toml``)."""
    return Path(str(resources.files("taichi_seg") / "configs" / f"{name}.toml"))


def shipped_configs() -> list[str]:
    """Names of the configs shipped with the package."""
    folder = resources.files("taichi_seg") / "configs"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file, turning I/O and syntax errors into :class:`ConfigError`."""
    try:
        with open(path, "rb") as fh:
            tree = tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text (byte {exc.start}); TOML files must be UTF-8") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {exc}") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None
    check_toml_integers(tree, str(path))
    return tree


#: Keys a parameter file may leave out: options added after the file format was fixed, whose
#: defaults leave the model as it was (a file written before they existed still loads).
OPTIONAL_KEYS = ("hill.foot", "anatomy.edge_fill", "anatomy.edge_margin", "numerics.profile",
                 "contact.vertical_friction", "substrate.tilt_x", "substrate.tilt_y")


def _missing_keys(tree: Mapping[str, Any]) -> list[str]:
    """Dotted keys of :class:`Params` that ``tree`` (the TOML layout) does not set, less
    :data:`OPTIONAL_KEYS`."""
    have = set(_flatten(tree))
    return [k for k in flat_dict(Params()) if k not in have and k not in OPTIONAL_KEYS]


def load_params(name_or_path: str | Path = "c1", overrides: Mapping[str, Any] | None = None) -> Params:
    """Load parameters from a shipped config name or a TOML path, then apply dotted overrides.

    Args:
        name_or_path: ``"c1"``, ``"c2"`` (shipped configs) or a path to a TOML file.
        overrides: ``{"drive.amplitude": 0.02, "species.rough.mu_r": 5e-3}``; values in SI units.

    Returns:
        A frozen, validated :class:`Params`.
    """
    text = str(name_or_path)
    if isinstance(name_or_path, Path) or text.endswith(".toml") or "/" in text:
        path = Path(text)
    else:
        if text not in shipped_configs():
            raise ConfigError(f"unknown config '{text}' (shipped: {', '.join(shipped_configs())}; "
                              f"or give a path to a .toml file)")
        path = config_path(text)
    tree = read_toml(path)
    params = params_from_dict(tree, source=str(path))
    missing = _missing_keys(tree)
    if missing:
        # no silent defaults: an empty or partial file would run the built-in values (a flat
        # plate under a hill scenario) without a word
        required = [k for k in flat_dict(params) if k not in OPTIONAL_KEYS]
        what = "sets no parameters" if len(missing) == len(required) else \
            f"does not set {', '.join(missing[:3])}" + (f" and {len(missing) - 3} more" if len(missing) > 3 else "")
        raise ConfigError(f"{path}: {what}; a parameter file must set every parameter "
                          f"(taichi_seg/configs/c2.toml lists them all)")
    if overrides:
        params = params.with_overrides(overrides, source=str(path))
    return params


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``"key=value"`` from the command line; the value is read as a TOML literal.

    ``drive.amplitude=0.02`` gives a float, ``substrate.sliding=false`` a bool, and a bare word
    such as ``substrate.rolling_friction=force`` a string.
    """
    if "=" not in text:
        raise ConfigError(f"override '{text}' must look like key=value")
    key, raw = (s.strip() for s in text.split("=", 1))
    if not key:
        raise ConfigError(f"override '{text}' has no key")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    check_toml_integers({key: value}, "override")
    return key, value


def parse_overrides(items, argument: str = "overrides") -> dict[str, Any]:
    """``{key: value}`` of repeated ``key=value`` options (:func:`parse_override`); a key given
    twice is an error (the second would silently replace the first) that starts with
    ``argument`` (:attr:`ConfigError.argument`: a command line names its option there)."""
    out: dict[str, Any] = {}
    for text in items or ():
        key, value = parse_override(text)
        if key in out:
            raise ConfigError(f"{argument} gives {key} twice ({out[key]!r} and {value!r}); give each key once",
                              argument=argument)
        out[key] = value
    return out


#: Fields that may differ between the replicas of one Simulation (per-replica parameters).
PER_REPLICA_KEYS = (
    "drive.amplitude",
    "drive.frequency",
    "species.smooth.mu_s", "species.smooth.mu_k", "species.smooth.mu_r",
    "species.rough.mu_s", "species.rough.mu_k", "species.rough.mu_r",
    "contact.restitution",
    "contact.sphere_friction",
    "contact.wall_restitution",
    "contact.wall_friction",
    "hill.height",
    "hill.right_slope_factor",
)


#: Help text of the commands' ``--profile`` option.
PROFILE_HELP = ('numerics profile: "reference" (k = 1e4 m g/d, dt = t_c/50; the default) or "fast" '
                "(k = 1e4 m g/d, dt = t_c/20, 2.5x fewer steps; checked against the reference by the "
                "convergence study, docs/results/numerics-convergence); an explicit "
                "contact.stiffness or numerics.dt (config, --set) wins over it")


def profile_overrides(profile: str | None) -> dict[str, Any]:
    """``{"numerics.profile": profile}`` for a command's ``--profile`` (empty for None); checks the name."""
    if profile is None:
        return {}
    if profile not in PROFILES:
        raise ConfigError(f"unknown numerics profile '{profile}' (known: {', '.join(PROFILES)})")
    return {"numerics.profile": profile}


def _flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out = {}
    for k, v in tree.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def flat_dict(params: Params) -> dict[str, Any]:
    """``{"drive.amplitude": 0.018, ...}``: every parameter under its dotted key."""
    return _flatten(params.to_dict())


def check_replica_compatible(base: Params, other: Params) -> None:
    """Raise ConfigError unless ``other`` differs from ``base`` only in :data:`PER_REPLICA_KEYS`.

    Modes must agree too: a replica cannot switch "mean" sphere friction to a number alone.
    """
    a, b = flat_dict(base), flat_dict(other)
    for key in a:
        if a[key] == b[key]:
            continue
        if key not in PER_REPLICA_KEYS:
            raise ConfigError(f"{other.source}: '{key}' cannot differ between replicas of one simulation "
                              f"(per-replica keys: {', '.join(PER_REPLICA_KEYS)})")
        if isinstance(a[key], str) != isinstance(b[key], str):
            raise ConfigError(f"{other.source}: '{key}' must use the same mode in every replica "
                              f"({a[key]!r} vs {b[key]!r})")


__all__ = [
    "GRAVITY", "SMOOTH", "ROUGH", "ABSENT", "SPECIES_NAMES", "Params", "SpheresParams", "SpeciesParams",
    "ContactParams", "SubstrateParams", "DriveParams", "BoxParams", "HillParams", "NumericsParams", "AnatomyParams",
    "NumericsProfile", "PROFILES", "DEFAULT_PROFILE", "PROFILE_HELP", "profile_overrides",
    "load_params", "params_from_dict", "parse_override", "parse_overrides", "shipped_configs", "config_path",
    "PER_REPLICA_KEYS", "OPTIONAL_KEYS", "flat_dict", "check_replica_compatible", "replace",
]
