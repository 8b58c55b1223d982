"""The engine: R independent replicas of N spheres on the shaken plate, advanced by Taichi kernels.

:class:`Simulation` owns the state (fields shaped ``(R, N)``), the per-replica parameters and the
energy books, holds the neighbour structure (:class:`taichi_seg.physics.neighbours.Neighbours`,
``sim.nl``) and the guards (:class:`taichi_seg.physics.guards.Guards`, ``sim.guards``), and
writes the order of one time step out once (:meth:`Simulation._replica_step` and its parallel
twin), following MODEL.md section 7 in the frame co-moving with the plate (section 1):

1. forces at t_n from x_n, v_n, w_n: pairs (Verlet list) -> F, tau_z; walls; slope ``-m g sin``;
   pseudo-force ``+m A w^2 sin(w t_n)``; rolling friction (rolling spheres only, section 3.3);
   with ``contact.vertical_friction`` (section 4.3) pairs and walls also give horizontal-axis
   torques and a vertical force F_z that lightens the load (held >= 0, counted in ``lifts``);
2. ``v* = v + dt F/m``; ``w_z += dt tau_z / I`` (w_x, w_y unchanged, except by the torques of 4.3);
3. substrate projection (section 3.2) -> v_{n+1}, w_x, w_y, rolling flag;
4. ``x_{n+1} = x_n + dt v_{n+1}``; periodic wrap; absorbing right wall; guards; list check.

Three execution modes share those functions:

- ``"serial"`` (CPU default): one kernel launch advances every replica by many steps in
  serialized loops with a half Verlet list (each pair once). Bit-identical from run to run.
- ``"replicas"``: as "serial", but replicas are spread over the CPU threads (one thread runs whole
  replicas), with plain, non-atomic updates since a replica belongs to one thread. Bit-identical
  to "serial". The CPU default when R >= 2 and Taichi has several threads.
- ``"particles"`` (CUDA default): one launch per step, parallel over every (replica, sphere),
  full list gathered per sphere. Also runs on the CPU, which is how the tests check it.

Energy books per replica (float64, joules): work of the pseudo-force and of gravity along the hill,
and the dissipation of each channel of :data:`taichi_seg.snapshot.DISSIPATION_CHANNELS`. Over any
run ``work in = change in (kinetic + elastic) + dissipation`` up to the integrator's error (the
tests bound it); :attr:`Snapshot.energy_residual` reports it.
"""



import math
import os
import time as _time
from typing import Callable, Sequence

import numpy as np

from . import limits, runtime
from .errors import ConfigError, SimulationError, TaichiSegError
from .params import GRAVITY, Params, check_replica_compatible
from .snapshot import DISSIPATION_CHANNELS, Snapshot

ti = runtime._taichi()

from .physics import guards as _guards  # noqa: E402
from .physics.contact import contact_force, contact_force_3d  # noqa: E402
from .physics.guards import Guards  # noqa: E402
from .physics.neighbours import Neighbours, check_box  # noqa: E402
from .physics.walls import wall_distance, wall_force, wall_force_3d  # noqa: E402
from .physics.hill import foot_factors, plane_factors, slope_factors  # noqa: E402
from .physics.substrate import project, rolling_friction  # noqa: E402

MODES = ("auto", "serial", "replicas", "particles")

# Layout of the per-replica energy books (float64).
_B_DRIVE, _B_GRAVITY = 0, 1
_B_NORMAL, _B_TANGENTIAL, _B_WALLS, _B_SUBSTRATE, _B_ROLLING, _B_ABSORBED = 2, 3, 4, 5, 6, 7
_N_BOOKS = 8

# Fields of the escape anatomy (MODEL.md section 13), part of the state for bitwise resume.
_ANATOMY_FIELDS = ("an_on", "an_max", "an_crossed", "an_hist", "an_time", "an_left", "an_left_prev")

#: Fields of :meth:`Simulation.get_state`, and every key a state dict must hold.
_STATE_FIELDS = ("x", "v", "w", "rolling", "species", "active", "books", "nbr", "nbr_count", "x_ref",
                 "need_rebuild", "rp_mu", "rp_drive", "rp_gamma", "rp_nu", "rp_slope")
STATE_KEYS = _STATE_FIELDS + ("step_count", "initial_energy", "shape")


@ti.data_oriented
class Simulation:
    """R replicas of N sphere slots on the shaken plate (MODEL.md sections 1-8).

    Args:
        params: model parameters (SI units); replica 0 uses them unless ``replica_params`` is given.
        species: (R, N) int array: 0 smooth (light), 1 rough (dark), -1 empty slot.
        arch: "cpu", "cuda" or "auto".
        seed: seed of :attr:`rng`, the generator scenarios use to build initial states; recorded
            in provenance. The kernels themselves are deterministic.
        replica_params: optional list of R Params that differ from ``params`` only in
            :data:`taichi_seg.params.PER_REPLICA_KEYS` (drive, friction coefficients, restitution,
            hill height); all replicas still advance in the same kernel launches.
        mode: "auto", "serial", "replicas" or "particles" (module docstring).
        threads: CPU threads for Taichi (None: all cores; "serial" uses one either way).

    The initial state is every slot at rest on a triangular lattice filling the box from the left
    (when N fits there); use :meth:`set_state` to set positions, velocities and spins.
    """

    #: the guards' class (a profiling subclass may swap in one whose flag does nothing)
    guards_class = Guards

    def __init__(self, params: Params, species, arch: str = "cpu", seed: int = 0,
                 replica_params: Sequence[Params] | None = None, mode: str = "auto",
                 threads: int | None = None):
        species = np.asarray(species)
        if species.ndim != 2 or species.shape[0] < 1 or species.shape[1] < 1:
            raise ConfigError(f"species must be an (R, N) integer array with R, N >= 1 (got shape {species.shape})")
        if not np.issubdtype(species.dtype, np.integer) or species.min() < -1 or species.max() > 1:
            raise ConfigError("species values must be 0 (smooth), 1 (rough) or -1 (empty slot)")
        if mode not in MODES:
            raise ConfigError(f"unknown mode '{mode}' (choose from {', '.join(MODES)})")
        self.R, self.N = (int(s) for s in species.shape)
        self.params = params
        if replica_params is None:
            replica_params = [params] * self.R
        replica_params = list(replica_params)
        if len(replica_params) != self.R:
            raise ConfigError(f"replica_params has {len(replica_params)} entries for {self.R} replicas")
        for rp in replica_params:
            check_replica_compatible(params, rp)
        self.replica_params = replica_params
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        limits.check_engine(params, self.R, self.N)  # before Taichi allocates (or dumps its stack)

        cfg = runtime.ensure(arch, params.numerics.precision, threads)
        self.arch = cfg.arch
        self._generation = runtime.generation()
        if mode == "auto":
            if self.arch == "cuda":
                mode = "particles"
            else:
                mode = "replicas" if self.R >= 2 and (cfg.threads or os.cpu_count() or 1) >= 2 else "serial"
        self.mode = mode
        self.half_list = mode in ("serial", "replicas")
        self.step_count = 0
        self._steps_per_launch = 64
        self._initial_energy = np.zeros(self.R)

        self._set_constants(params)
        self._allocate()
        self.set_species(species)
        for r, rp in enumerate(replica_params):
            self._write_replica_params(r, rp)
        self._set_lattice_state()

    # ---- construction ---------------------------------------------------------------------------
    def _set_constants(self, p: Params) -> None:
        """Compile-time constants (baked into the kernels once per Simulation)."""
        self.d = p.spheres.diameter
        self.radius = p.spheres.radius
        self.mass = p.spheres.mass
        self.inertia = p.spheres.inertia
        self.k = p.stiffness
        self.k_wall = p.wall_stiffness
        self.m_bar = p.reduced_mass
        self.dt = p.dt
        self.length = p.box.length
        self.width = p.box.width
        self.periodic = p.box.transverse == "periodic"
        self.crest_x = p.crest_x
        self.foot_x = p.foot_x
        # escape anatomy (MODEL.md section 13): layer edge x_0 + n dx, reach bins of d/4 up to x_c
        self.edge_x0, self.edge_dx = p.layer_edge
        self.reach_bin = 0.25 * self.d
        self.n_reach_bins = int(self.crest_x / self.reach_bin) + 2  # the last bin counts crossings
        self.absorbing = bool(p.hill.absorbing_right_wall)
        self.sliding = bool(p.substrate.sliding)
        self.roll_factor = p.substrate.rolling_force_factor
        self.roll_always = bool(p.substrate.rolling_friction_while_sliding)
        # a tilted plate (MODEL.md 3.5): the constant in-plane part of gravity, -m g sin(tilt) [N]
        self.tilted = p.substrate.tilt_x != 0.0 or p.substrate.tilt_y != 0.0  # False compiles today's step
        self.tilt_fx = -p.spheres.mass * GRAVITY * math.sin(p.substrate.tilt_x)
        self.tilt_fy = -p.spheres.mass * GRAVITY * math.sin(p.substrate.tilt_y)
        self.nu_mean = p.contact.sphere_friction == "mean"
        self.nu_wall_species = p.contact.wall_friction == "species"
        self.vertical = bool(p.contact.vertical_friction)  # MODEL.md 4.3; False compiles today's step
        self.max_overlap = p.numerics.max_overlap * self.d
        check_box(self.width, self.periodic, self.d, p.numerics.skin, p.source)  # before allocating
        # (axis, inward sign, position) of each wall: x = 0, x = L, and y = 0, y = W unless periodic
        self._walls = [(0, 1.0, 0.0), (0, -1.0, self.length)]
        if not self.periodic:
            self._walls += [(1, 1.0, 0.0), (1, -1.0, self.width)]
        self.serialize = self.mode == "serial"
        self.spread = 1024 if self.mode == "replicas" else 1

    def _allocate(self) -> None:
        R, N = self.R, self.N
        self.x = ti.Vector.field(2, float, shape=(R, N))
        self.v = ti.Vector.field(2, float, shape=(R, N))
        self.w = ti.Vector.field(3, float, shape=(R, N))
        self.f = ti.Vector.field(2, float, shape=(R, N))
        self.tz = ti.field(float, shape=(R, N))
        # contact.vertical_friction (MODEL.md 4.3): horizontal-axis torque and vertical force sums
        # of the contacts, and per replica the sphere-steps whose load would have gone negative
        self.th = ti.Vector.field(2, float, shape=(R, N))
        self.fz = ti.field(float, shape=(R, N))
        self.lifts = ti.field(ti.i64, shape=R)
        self.rolling = ti.field(ti.i32, shape=(R, N))
        self.species = ti.field(ti.i32, shape=(R, N))
        self.active = ti.field(ti.i32, shape=(R, N))
        self.books = ti.field(ti.f64, shape=(R, _N_BOOKS))
        # per-replica parameters
        self.rp_mu = ti.Vector.field(3, float, shape=(R, 2))  # (mu_s, mu_k, mu_r) per species
        self.rp_drive = ti.Vector.field(2, float, shape=R)  # (A [m], omega [rad/s])
        self.rp_gamma = ti.Vector.field(2, float, shape=R)  # (gamma_N pair, gamma_N wall) [1/s]
        self.rp_nu = ti.Vector.field(2, float, shape=R)  # (nu sphere, nu wall) when constant
        self.rp_slope = ti.Vector.field(2, float, shape=R)  # (tan theta_L, s_R)
        # guards (first error per replica) and the neighbour structure (cell list -> Verlet list)
        p = self.params
        self.guards = self.guards_class(R)
        self.nl = Neighbours(self.x, self.active, self.guards, length=self.length, width=self.width,
                             periodic=self.periodic, diameter=self.d, skin=p.numerics.skin,
                             cell_capacity=p.numerics.cell_capacity,
                             neighbour_capacity=p.numerics.neighbour_capacity, half_list=self.half_list)
        # escape anatomy (MODEL.md section 13)
        self.an_on = ti.field(ti.i32, shape=(R, N))  # 1 while sphere i is on an excursion
        self.an_max = ti.field(float, shape=(R, N))  # largest x of the current excursion [m]
        self.an_crossed = ti.field(ti.i32, shape=(R, N))  # 1 once i has crossed (out of play)
        self.an_hist = ti.field(ti.i64, shape=(R, 2, self.n_reach_bins))  # finished excursions by reach
        self.an_time = ti.field(ti.f64, shape=(R, 2))  # sphere-seconds in play per species [s]
        self.an_left = ti.field(ti.i32, shape=R)  # spheres in play now
        self.an_left_prev = ti.field(ti.i32, shape=R)  # ... at the start of the step (sets the edge)
        # every field of the state dict, by its name there
        own = self.nl.state_fields()
        self._state = {name: own[name] if name in own else getattr(self, name)
                       for name in _STATE_FIELDS + _ANATOMY_FIELDS}

    def _write_replica_params(self, r: int, p: Params) -> None:
        for s, sp in enumerate(p.species):
            self.rp_mu[r, s] = (sp.mu_s, sp.mu_k, sp.mu_r)
        self.rp_drive[r] = (p.drive.amplitude, p.drive.omega)
        self.rp_gamma[r] = (p.gamma_n, p.gamma_n_wall)
        nu = 0.0 if p.contact.sphere_friction == "mean" else float(p.contact.sphere_friction)
        nu_w = 0.0 if p.contact.wall_friction == "species" else float(p.contact.wall_friction)
        self.rp_nu[r] = (nu, nu_w)
        self.rp_slope[r] = (p.left_slope, p.right_slope)

    def set_replica_params(self, r: int, params: Params) -> None:
        """Give replica ``r`` new per-replica parameters (drive, mu, e, hill) without recompiling.

        Raises ConfigError if ``params`` differs from the simulation's in a key that is not in
        :data:`taichi_seg.params.PER_REPLICA_KEYS`.
        """
        self._check_alive()
        if not 0 <= r < self.R:
            raise ConfigError(f"replica {r} out of range 0..{self.R - 1}")
        check_replica_compatible(self.params, params)
        self.replica_params[r] = params
        self._write_replica_params(r, params)

    def set_species(self, species) -> None:
        """Set the species of every slot, (R, N) int: 0 smooth, 1 rough, -1 empty (inactive)."""
        self._check_alive()
        species = np.asarray(species, dtype=np.int32)
        if species.shape != (self.R, self.N):
            raise ConfigError(f"species must have shape {(self.R, self.N)} (got {species.shape})")
        self.species.from_numpy(species)
        self.active.from_numpy((species >= 0).astype(np.int32))
        self._invalidate_lists()

    def _set_lattice_state(self) -> None:
        """Every slot at rest on a triangular lattice from the left wall (spacing 1.05 d, tightened
        to 1.0 d if needed). If N still does not fit, positions stay unset: :meth:`set_state`
        must give them before the first step."""
        self._positions_set = False
        for spacing in self.d * np.linspace(1.05, 1.0, 11):
            rows = max(1, int((self.width - self.d) / (spacing * math.sqrt(3) / 2)) + 1)
            cols = max(1, int((self.length - self.d - 0.5 * spacing) / spacing) + 1)
            if rows * cols >= self.N:
                break
        else:
            return
        idx = np.arange(self.N)
        col, row = idx // rows, idx % rows
        pos = np.stack([self.radius + 0.01 * self.d + col * spacing + 0.5 * spacing * (row % 2),
                        self.radius + 0.01 * self.d + row * spacing * math.sqrt(3) / 2], axis=1)
        self.set_state(position=np.broadcast_to(pos, (self.R, self.N, 2)),
                       velocity=np.zeros((self.R, self.N, 2)),
                       angular_velocity=np.zeros((self.R, self.N, 3)),
                       rolling=np.zeros((self.R, self.N), dtype=bool))

    # ---- state in and out -----------------------------------------------------------------------
    def _check_alive(self) -> None:
        if runtime.generation() != self._generation:
            raise TaichiSegError("this Simulation belongs to an earlier Taichi runtime (Taichi was "
                                 "re-initialised for another arch or precision); create it again")

    def _invalidate_lists(self) -> None:
        self.nl.invalidate()

    def _check_shape(self, name: str, a, last: int) -> np.ndarray:
        a = np.asarray(a, dtype=np.float64)
        if a.shape != (self.R, self.N, last):
            raise ConfigError(f"{name} must have shape {(self.R, self.N, last)} (got {a.shape})")
        if not np.all(np.isfinite(a)):
            raise ConfigError(f"{name} contains NaN or infinite values")
        return a

    def set_state(self, position=None, velocity=None, angular_velocity=None, rolling=None) -> None:
        """Set positions (R,N,2) [m], velocities (R,N,2) [m/s], spins (R,N,3) [rad/s], in the plate frame.

        Omitted arrays keep their values. ``rolling`` (R,N) bool sets the substrate-contact state
        (default False: the first step decides with the kinetic cap). Neighbour lists are rebuilt.
        A new state clears the stability guard's last error, so the run can go on from it.

        Raises:
            ConfigError: bad shape, NaN, or two active spheres of a replica at exactly the same
                position (no contact law acts between them: they would move as one, unseen).
        """
        self._check_alive()
        dtype = np.float64 if self.params.numerics.precision == "f64" else np.float32
        if position is not None:
            pos = self._check_shape("position", position, 2).astype(dtype)
            self._check_coincident(pos)
            self.x.from_numpy(pos)
            self._positions_set = True
            self._invalidate_lists()
        if velocity is not None:
            self.v.from_numpy(self._check_shape("velocity", velocity, 2).astype(dtype))
        if angular_velocity is not None:
            self.w.from_numpy(self._check_shape("angular_velocity", angular_velocity, 3).astype(dtype))
        if rolling is not None:
            rolling = np.asarray(rolling)
            if rolling.shape != (self.R, self.N):
                raise ConfigError(f"rolling must have shape {(self.R, self.N)} (got {rolling.shape})")
            self.rolling.from_numpy(rolling.astype(np.int32))
        if position is not None:
            self.reset_anatomy()
        self._clear_error()

    def _clear_error(self) -> None:
        """Forget the guard's last error (a new state was given)."""
        self.guards.clear()

    def _check_coincident(self, pos: np.ndarray) -> None:
        active = self.active.to_numpy().astype(bool)
        for r in range(self.R):
            idx = np.flatnonzero(active[r])
            if len(idx) < 2:
                continue
            p = pos[r, idx]
            order = np.lexsort((p[:, 1], p[:, 0]))
            same = np.flatnonzero(np.all(p[order[1:]] == p[order[:-1]], axis=1))
            if len(same):
                i, j = sorted((int(idx[order[same[0]]]), int(idx[order[same[0] + 1]])))
                raise ConfigError(f"spheres {i} and {j} of replica {r} are at the same position "
                                  f"({p[order[same[0]], 0]:.6g}, {p[order[same[0]], 1]:.6g}) m; no contact "
                                  f"force acts between coincident centres: move one of them")

    @property
    def time(self) -> float:
        """Simulated time t = step_count * dt [s]; the plate is at x_s = A sin(omega t)."""
        return self.step_count * self.dt

    @time.setter
    def time(self, value: float) -> None:
        self.step_count = int(round(value / self.dt))

    @property
    def n_replicas(self) -> int:
        return self.R

    @property
    def n_slots(self) -> int:
        return self.N

    def reset_energy_books(self) -> None:
        """Zero the work and dissipation books; the current energy becomes the reference. The
        escape anatomy restarts too (:meth:`reset_anatomy`): both count from the same instant."""
        self._check_alive()
        self.books.fill(0.0)
        self.lifts.fill(0)
        snap = self.snapshot()
        self._initial_energy = snap.kinetic + snap.elastic
        self.reset_anatomy()

    def reset_anatomy(self) -> None:
        """Start the escape anatomy afresh (MODEL.md section 13): every active sphere left of the
        crest is in play and off excursion; spheres beyond the crest are out of play."""
        self._check_alive()
        x = self.x.to_numpy()[..., 0]
        in_play = self.active.to_numpy().astype(bool) & (x < self.crest_x)
        self.an_on.fill(0)
        self.an_max.fill(0.0)
        self.an_crossed.from_numpy((~in_play).astype(np.int32))
        self.an_hist.fill(0)
        self.an_time.fill(0.0)
        left = in_play.sum(axis=1).astype(np.int32)
        self.an_left.from_numpy(left)
        self.an_left_prev.from_numpy(left)

    def anatomy(self) -> dict[str, np.ndarray]:
        """The escape anatomy since the last reset (MODEL.md section 13), as numpy.

        Returns a dict: ``reach_hist`` (R, 2, B) int, finished excursions of each species by the
        largest x reached, in bins of ``bin_width`` [m] from x = 0 (the last bin: excursions
        that crossed the crest); ``exposure`` (R, 2) [s], sphere-seconds in play per species;
        ``open`` (R, 2) excursions under way; ``in_play`` (R,) spheres in play; ``crossed`` (R, 2)
        spheres out of play by crossing; scalars ``bin_width``, ``crest_x``, ``edge_x0`` [m] and
        ``edge_dx`` [m per sphere] (edge = edge_x0 + n edge_dx).
        """
        self._check_alive()
        species = self.species.to_numpy()
        on = self.an_on.to_numpy().astype(bool)
        hist = self.an_hist.to_numpy().astype(np.int64)
        return {
            "reach_hist": hist,
            "exposure": self.an_time.to_numpy().astype(np.float64),
            "open": np.stack([(on & (species == k)).sum(axis=1) for k in (0, 1)], axis=1),
            "in_play": self.an_left.to_numpy().astype(np.int64),
            "crossed": hist[:, :, -1].copy(),
            "bin_width": np.float64(self.reach_bin), "crest_x": np.float64(self.crest_x),
            "edge_x0": np.float64(self.edge_x0), "edge_dx": np.float64(self.edge_dx),
            "time": np.float64(self.time),
        }

    def get_state(self) -> dict[str, np.ndarray]:
        """Everything needed to continue the run bit-identically (for checkpoints), as numpy."""
        self._check_alive()
        out = {name: self._state[name].to_numpy() for name in _STATE_FIELDS + _ANATOMY_FIELDS}
        out["step_count"] = np.asarray(self.step_count, dtype=np.int64)
        out["initial_energy"] = np.asarray(self._initial_energy, dtype=np.float64)
        out["shape"] = np.asarray([self.R, self.N, self.nl.nbr_cap], dtype=np.int64)
        if self.vertical:
            out["load_lifts"] = self.load_lifts()
        return out

    def load_state(self, state: dict) -> None:
        """Restore a :meth:`get_state` dict (same R, N and capacities)."""
        self._check_alive()
        missing = [k for k in STATE_KEYS if k not in state]
        if missing:
            raise ConfigError(f"state lacks {', '.join(missing)}")
        shape = tuple(int(s) for s in np.asarray(state["shape"]))
        if shape != (self.R, self.N, self.nl.nbr_cap):
            raise ConfigError(f"state is for (R, N, slots) = {shape}, this simulation has "
                              f"{(self.R, self.N, self.nl.nbr_cap)}")
        for name in _STATE_FIELDS:
            field = self._state[name]
            field.from_numpy(np.asarray(state[name]).astype(field.to_numpy().dtype, copy=False))
        self.step_count = int(state["step_count"])
        self._positions_set = True
        if all(name in state for name in _ANATOMY_FIELDS):
            for name in _ANATOMY_FIELDS:
                field = self._state[name]
                field.from_numpy(np.asarray(state[name]).astype(field.to_numpy().dtype, copy=False))
        else:  # a checkpoint from before the anatomy existed: count from here on
            self.reset_anatomy()
        self._initial_energy = np.asarray(state["initial_energy"], dtype=np.float64)
        self.lifts.from_numpy(np.asarray(state["load_lifts"] if "load_lifts" in state else np.zeros(self.R),
                                        dtype=np.int64))
        self._clear_error()

    def snapshot(self) -> Snapshot:
        """Numpy copies of the state and energy books now (see :class:`Snapshot`)."""
        self._check_alive()
        x = self.x.to_numpy().astype(np.float64)
        v = self.v.to_numpy().astype(np.float64)
        w = self.w.to_numpy().astype(np.float64)
        species = self.species.to_numpy().astype(np.int8)
        active = self.active.to_numpy().astype(bool)
        books = self.books.to_numpy()
        live = active[..., None]
        kinetic = (0.5 * self.mass * np.sum(np.where(live, v, 0.0) ** 2, axis=(1, 2))
                   + 0.5 * self.inertia * np.sum(np.where(live, w, 0.0) ** 2, axis=(1, 2)))
        return Snapshot(
            time=self.time, step=self.step_count, position=x, velocity=v, angular_velocity=w,
            species=species, rolling=self.rolling.to_numpy().astype(bool), active=active,
            kinetic=kinetic, elastic=self._elastic_energy(x, active),
            work_drive=books[:, _B_DRIVE].copy(), work_gravity=books[:, _B_GRAVITY].copy(),
            dissipation={c: books[:, _B_NORMAL + i].copy() for i, c in enumerate(DISSIPATION_CHANNELS)},
            initial_energy=self._initial_energy.copy(),
            load_lifts=self.load_lifts(),
        )

    def load_lifts(self) -> np.ndarray | None:
        """(R,) int: sphere-steps since the books' last reset at which the contacts' upward friction
        exceeded the substrate load (held at zero then; MODEL.md 4.3), or None without
        contact.vertical_friction."""
        self._check_alive()
        return self.lifts.to_numpy().astype(np.int64) if self.vertical else None

    def _elastic_energy(self, x: np.ndarray, active: np.ndarray) -> np.ndarray:
        """Spring energy (1/2) k delta^2 of every pair and wall contact now, (R,) [J]."""
        from .physics.overlaps import pair_overlaps

        out = np.zeros(self.R)
        r_ = self.radius
        for r in range(self.R):
            pos = x[r][active[r]]
            if len(pos) == 0:
                continue
            delta = pair_overlaps(pos, self.d, self.length, self.width, self.periodic)
            if len(delta):
                out[r] += 0.5 * self.k * np.sum(delta**2)
            walls = [np.maximum(r_ - pos[:, 0], 0), np.maximum(pos[:, 0] - (self.length - r_), 0)]
            if not self.periodic:
                walls += [np.maximum(r_ - pos[:, 1], 0), np.maximum(pos[:, 1] - (self.width - r_), 0)]
            out[r] += 0.5 * self.k_wall * sum(np.sum(wl**2) for wl in walls)
        return out

    # ---- one step --------------------------------------------------------------------------------
    @ti.func
    def _pair(self, r, i, j):
        """contact_force between spheres i and j of replica r (MODEL.md 4.1-4.2)."""
        return self._pair_from(r, self.x[r, i], self.v[r, i], self.w[r, i][2],
                               self.rp_mu[r, self.species[r, i]][1], j)

    @ti.func
    def _pair_from(self, r, xi, vi, wzi, nu_i, j):
        """contact_force on a sphere with position xi, velocity vi, spin wzi and kinetic mu nu_i
        from sphere j (the caller hoists i's loads out of its neighbour loop)."""
        dr = self.nl.min_image(xi - self.x[r, j])
        return contact_force(dr, vi - self.v[r, j], wzi + self.w[r, j][2],
                             self.d, self.radius, self.k, self.rp_gamma[r][0], self.m_bar, self._pair_nu(r, nu_i, j))

    @ti.func
    def _pair_nu(self, r, nu_i, j):
        """nu_k of the pair (i, j): the constant of the replica, or the mean of the two mu_k."""
        nu = self.rp_nu[r][0]
        if ti.static(self.nu_mean):
            nu = 0.5 * (nu_i + self.rp_mu[r, self.species[r, j]][1])
        return nu

    @ti.func
    def _pair_from_3d(self, r, xi, vi, wi, nu_i, j):
        """contact_force_3d on a sphere with position xi, velocity vi, spin wi (vec3) and kinetic
        mu nu_i from sphere j (MODEL.md 4.3, contact.vertical_friction)."""
        dr = self.nl.min_image(xi - self.x[r, j])
        return contact_force_3d(dr, vi - self.v[r, j], wi + self.w[r, j], self.d, self.radius, self.k,
                                self.rp_gamma[r][0], self.m_bar, self._pair_nu(r, nu_i, j))

    @ti.func
    def _gather_3d(self, r, i):
        """:meth:`_gather` with friction on the full slip (MODEL.md 4.3): also sums the
        horizontal-axis torques into th[r, i] and the vertical forces into fz[r, i]."""
        force = ti.Vector([0.0, 0.0])
        torque = ti.Vector([0.0, 0.0, 0.0])
        f_z = 0.0
        books = ti.Vector([0.0, 0.0])
        if self.active[r, i] == 1:
            xi = self.x[r, i]
            vi = self.v[r, i]
            wi = self.w[r, i]
            nu_i = self.rp_mu[r, self.species[r, i]][1]
            for q in range(self.nl.nbr_count[r, i]):
                res = self._pair_from_3d(r, xi, vi, wi, nu_i, self.nl.nbr[r, i, q])
                force += ti.Vector([res[0], res[1]])
                torque += ti.Vector([res[2], res[3], res[4]])
                f_z += res[5]
                books += 0.5 * ti.Vector([res[6], res[7]])
                if res[8] > self.max_overlap:
                    self.guards.flag(r, _guards.OVERLAP, i, res[8])
        self.f[r, i] = force
        self.th[r, i] = ti.Vector([torque[0], torque[1]])
        self.tz[r, i] = torque[2]
        self.fz[r, i] = f_z
        return books

    @ti.func
    def _scatter_3d(self, r, i):
        """:meth:`_scatter` with friction on the full slip (MODEL.md 4.3): the torque (all three
        axes) goes to both partners with the same sign, the vertical force F_z to i and -F_z to j."""
        books = ti.Vector([0.0, 0.0])
        if self.active[r, i] == 1:
            xi = self.x[r, i]
            vi = self.v[r, i]
            wi = self.w[r, i]
            nu_i = self.rp_mu[r, self.species[r, i]][1]
            fi = self.f[r, i]
            thi = self.th[r, i]
            tzi = self.tz[r, i]
            fzi = self.fz[r, i]
            for q in range(self.nl.nbr_count[r, i]):
                j = self.nl.nbr[r, i, q]
                res = self._pair_from_3d(r, xi, vi, wi, nu_i, j)
                fij = ti.Vector([res[0], res[1]])
                tij = ti.Vector([res[2], res[3]])
                fi = fi + fij
                self.f[r, j] = self.f[r, j] - fij
                thi = thi + tij
                self.th[r, j] = self.th[r, j] + tij
                tzi = tzi + res[4]
                self.tz[r, j] = self.tz[r, j] + res[4]
                fzi = fzi + res[5]
                self.fz[r, j] = self.fz[r, j] - res[5]
                books += ti.Vector([res[6], res[7]])
                if res[8] > self.max_overlap:
                    self.guards.flag(r, _guards.OVERLAP, i, res[8])
            self.f[r, i] = fi
            self.th[r, i] = thi
            self.tz[r, i] = tzi
            self.fz[r, i] = fzi
        return books

    @ti.func
    def _pairs_of(self, r, i):
        """Pair forces of sphere i by the list this mode keeps (half: scatter, full: gather), with
        the law contact.vertical_friction selects; returns (P_normal, P_tangential) [W]."""
        books = ti.Vector([0.0, 0.0])
        if ti.static(self.vertical):
            if ti.static(self.half_list):
                books = self._scatter_3d(r, i)
            else:
                books = self._gather_3d(r, i)
        else:
            if ti.static(self.half_list):
                books = self._scatter(r, i)
            else:
                books = self._gather(r, i)
        return books

    @ti.func
    def _gather(self, r, i):
        """Sum the pair forces on sphere i over its full list; returns vec2 (P_normal, P_tangential).

        Each pair is seen from both spheres, so each side books half of its dissipation.
        """
        force = ti.Vector([0.0, 0.0])
        torque = 0.0
        books = ti.Vector([0.0, 0.0])
        if self.active[r, i] == 1:
            for q in range(self.nl.nbr_count[r, i]):
                res = self._pair(r, i, self.nl.nbr[r, i, q])
                force += ti.Vector([res[0], res[1]])
                torque += res[2]
                books += 0.5 * ti.Vector([res[3], res[4]])
                if res[5] > self.max_overlap:
                    self.guards.flag(r, _guards.OVERLAP, i, res[5])
        self.f[r, i] = force
        self.tz[r, i] = torque
        return books

    @ti.func
    def _scatter(self, r, i):
        """Half-list pair forces of sphere i, added to both partners; returns (P_normal, P_tangential).

        Sphere i's data and its force sum stay in registers over its list (j > i never aliases
        i); the additions happen in the same order as with field updates, so results are the same
        to the bit.
        """
        books = ti.Vector([0.0, 0.0])
        if self.active[r, i] == 1:
            xi = self.x[r, i]
            vi = self.v[r, i]
            wzi = self.w[r, i][2]
            nu_i = self.rp_mu[r, self.species[r, i]][1]
            fi = self.f[r, i]
            tzi = self.tz[r, i]
            for q in range(self.nl.nbr_count[r, i]):
                j = self.nl.nbr[r, i, q]
                res = self._pair_from(r, xi, vi, wzi, nu_i, j)
                fij = ti.Vector([res[0], res[1]])
                # plain read-modify-write: replica r belongs to one thread, so no atomics are needed
                fi = fi + fij
                self.f[r, j] = self.f[r, j] - fij
                tzi = tzi + res[2]
                self.tz[r, j] = self.tz[r, j] + res[2]
                books += ti.Vector([res[3], res[4]])
                if res[5] > self.max_overlap:
                    self.guards.flag(r, _guards.OVERLAP, i, res[5])
            self.f[r, i] = fi
            self.tz[r, i] = tzi
        return books

    @ti.func
    def _wall_forces(self, r, i, x, v, wz, mu, pair_force, pair_torque):
        """Step 1, walls (MODEL.md 5): each touching wall's force and torque added, wall by wall,
        to the pair sums of sphere i; an overlap past the guard is flagged. Returns vec4
        ``(F_x, F_y, tau_z, P_walls)``: the sums [N], [N m] and the walls' dissipated power [W]."""
        nu_w = self.rp_nu[r][1]
        if ti.static(self.nu_wall_species):
            nu_w = mu[1]
        force = ti.Vector([pair_force[0], pair_force[1]])
        torque = pair_torque
        p_wall = 0.0
        for axis, sign, origin in ti.static(self._walls):
            dist = wall_distance(x, axis, sign, origin)
            if dist < self.radius:
                res = wall_force(dist, axis, sign, v, wz, self.radius, self.k_wall, self.rp_gamma[r][1], self.mass,
                                 nu_w)
                force += ti.Vector([res[0], res[1]])
                torque += res[2]
                p_wall += res[3] + res[4]
                if res[5] > self.max_overlap:
                    self.guards.flag(r, _guards.OVERLAP, i, res[5])
        return ti.Vector([force[0], force[1], torque, p_wall])

    @ti.func
    def _wall_forces_3d(self, r, i, x, v, w, mu):
        """Step 1, walls with friction on the full slip (MODEL.md 4.3): as :meth:`_wall_forces`,
        on the pair sums in f, th, tz, fz of sphere i. Returns vec7 ``(F_x, F_y, tau_x, tau_y,
        tau_z, F_z, P_walls)``: the sums [N], [N m], the vertical force (up is +) [N] and the
        walls' dissipated power [W]."""
        nu_w = self.rp_nu[r][1]
        if ti.static(self.nu_wall_species):
            nu_w = mu[1]
        force = self.f[r, i]
        torque = ti.Vector([self.th[r, i][0], self.th[r, i][1], self.tz[r, i]])
        f_z = self.fz[r, i]
        p_wall = 0.0
        for axis, sign, origin in ti.static(self._walls):
            dist = wall_distance(x, axis, sign, origin)
            if dist < self.radius:
                res = wall_force_3d(dist, axis, sign, v, w, self.radius, self.k_wall, self.rp_gamma[r][1],
                                    self.mass, nu_w)
                force += ti.Vector([res[0], res[1]])
                torque += ti.Vector([res[2], res[3], res[4]])
                f_z += res[5]
                p_wall += res[6] + res[7]
                if res[8] > self.max_overlap:
                    self.guards.flag(r, _guards.OVERLAP, i, res[8])
        return ti.Vector([force[0], force[1], torque[0], torque[1], torque[2], f_z, p_wall])

    @ti.func
    def _lifted_load(self, r, load, f_z):
        """The substrate load under an upward contact force f_z [N] (MODEL.md 4.3): ``N - f_z``,
        never below zero; an instant where it would be is counted in lifts[r] (the hop itself
        is not followed)."""
        lifted = load - f_z
        if lifted < 0.0:
            self.lifts[r] += 1
            lifted = 0.0
        return lifted

    @ti.func
    def _plate_forces(self, r, i, x, v, mu, shared, f_z):
        """Step 1, the plate (MODEL.md 1, 3.3, 6): vec5 ``(load, F_gravity, F_drive, F_roll_x,
        F_roll_y)``: the normal load m g cos [N], the slope force -m g sin along x [N], the
        pseudo-force m A w^2 sin(w t_n) [N] and the rolling friction [N] (rolling spheres only,
        unless open choice 5 applies it while sliding too). ``f_z`` is the contacts' vertical
        force on the sphere [N], which lightens the load (only with contact.vertical_friction,
        MODEL.md 4.3)."""
        sc = plane_factors(x[0], self.crest_x, ti.Vector([shared[1], shared[2]]), ti.Vector([shared[3], shared[4]]))
        if ti.static(self.foot_x > 0):
            sc = foot_factors(x[0], self.foot_x, sc)
        m = self.mass
        load = m * GRAVITY * sc[1]
        if ti.static(self.vertical):
            load = self._lifted_load(r, load, f_z)
        f_gravity = -m * GRAVITY * sc[0]
        drive = self.rp_drive[r]
        f_drive = m * drive[0] * drive[1] * drive[1] * shared[0]
        f_roll = ti.Vector([0.0, 0.0])
        if self.rolling[r, i] == 1 or ti.static(self.roll_always):
            f_roll = rolling_friction(v, mu[2], load, self.roll_factor, m, self.dt)
        return ti.Vector([load, f_gravity, f_drive, f_roll[0], f_roll[1]])

    @ti.func
    def _drift_and_guards(self, r, i, sp, x, v_new, w_new, e_after):
        """Step 4 (MODEL.md 7): ``x_{n+1} = x_n + dt v_{n+1}``, the periodic wrap, the guards
        (outside the box, NaN), the absorbing right wall, the list check and the escape anatomy;
        stores x, v, w of sphere i. Returns the energy absorbed with the sphere [J] (0 if kept)."""
        absorbed = 0.0
        v_end = ti.Vector([v_new[0], v_new[1]])
        w_end = ti.Vector([w_new[0], w_new[1], w_new[2]])
        x_new = x + self.dt * v_end
        if ti.static(self.periodic):
            x_new[1] -= self.width * ti.floor(x_new[1] / self.width)
        # guards: NaN anywhere shows as a failed comparison
        if not (ti.abs(x_new[0] - 0.5 * self.length) < 0.5 * self.length + self.d
                and ti.abs(x_new[1] - 0.5 * self.width) < 0.5 * self.width + self.d):
            code = _guards.OUTSIDE
            if not (ti.abs(v_end[0]) < 1e30 and ti.abs(v_end[1]) < 1e30 and ti.abs(x_new[0]) < 1e30):
                code = _guards.NAN
            self.guards.flag(r, code, i, x_new[0])
        if ti.static(self.absorbing):
            if x_new[0] > self.length - self.d:
                # an absorbed sphere leaves the system with its kinetic energy
                absorbed = e_after + 0.5 * self.inertia * w_end[2] * w_end[2]
                v_end = ti.Vector([0.0, 0.0])
                w_end = ti.Vector([0.0, 0.0, 0.0])
                self.active[r, i] = 0
                self.nl.need_rebuild[r] = 1
        self.x[r, i] = x_new
        self.v[r, i] = v_end
        self.w[r, i] = w_end
        self.nl.check_moved(r, i, x_new)
        self._track(r, i, sp, x_new[0])
        return absorbed

    @ti.func
    def _replica_factors(self, r, t):
        """What every sphere of replica r shares at time t: vec5 ``(sin(w t), sin(theta_L),
        cos(theta_L), sin(theta_R), cos(theta_R))`` (MODEL.md 1 and 6), computed once per step."""
        sin_wt = ti.cast(ti.sin(ti.cast(self.rp_drive[r][1], ti.f64) * t), float)
        left = slope_factors(self.rp_slope[r][0])
        right = slope_factors(-self.rp_slope[r][1])
        return ti.Vector([sin_wt, left[0], left[1], right[0], right[1]])

    @ti.func
    def _update(self, r, i, shared):
        """Steps 1 (per-sphere forces) to 4 of MODEL.md section 7 for sphere i, as named stages.

        ``shared`` is :meth:`_replica_factors` of this step. Consumes the pair force in f[r, i],
        tz[r, i] and clears it. Returns the energy-book
        increments vec6 ``(W_drive, W_gravity, D_walls, D_substrate, D_rolling, D_absorbed)`` [J].
        """
        out = ti.Vector([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        if self.active[r, i] == 1:
            dt = self.dt
            m = self.mass
            x = self.x[r, i]
            v = self.v[r, i]
            w = self.w[r, i]
            sp = self.species[r, i]
            mu = self.rp_mu[r, sp]
            # 1. forces at t_n: pairs (already in f, tz), walls, slope and load, drive, rolling friction
            force = ti.Vector([0.0, 0.0])
            torque = ti.Vector([0.0, 0.0, 0.0])
            p_walls = 0.0
            f_z = 0.0
            if ti.static(self.vertical):
                walls = self._wall_forces_3d(r, i, x, v, w, mu)
                force = ti.Vector([walls[0], walls[1]])
                torque = ti.Vector([walls[2], walls[3], walls[4]])
                f_z = walls[5]
                p_walls = walls[6]
            else:
                walls = self._wall_forces(r, i, x, v, w[2], mu, self.f[r, i], self.tz[r, i])
                force = ti.Vector([walls[0], walls[1]])
                torque[2] = walls[2]
                p_walls = walls[3]
            plate = self._plate_forces(r, i, x, v, mu, shared, f_z)
            load, f_gravity, f_drive = plate[0], plate[1], plate[2]
            f_roll = ti.Vector([plate[3], plate[4]])
            # 2. kick
            f_plate = ti.Vector([f_gravity + f_drive, 0.0])
            if ti.static(self.tilted):  # MODEL.md 3.5: the tilt's constant pull
                f_plate += ti.Vector([self.tilt_fx, self.tilt_fy])
            v_star = v + (dt / m) * (force + f_roll + f_plate)
            if ti.static(self.vertical):
                w[0] += dt * torque[0] / self.inertia
                w[1] += dt * torque[1] / self.inertia
            w[2] += dt * torque[2] / self.inertia
            v_mid = 0.5 * (v + v_star)
            # 3. substrate projection (MODEL.md 3.2)
            res = project(v_star, w, self.rolling[r, i], mu[0], mu[1], load, m, self.inertia,
                          self.radius, dt, self.sliding)
            v_new = ti.Vector([res[0], res[1]])
            w_new = ti.Vector([res[2], res[3], w[2]])
            e_before = 0.5 * m * v_star.dot(v_star) + 0.5 * self.inertia * (w[0] * w[0] + w[1] * w[1])
            e_after = 0.5 * m * v_new.dot(v_new) + 0.5 * self.inertia * (w_new[0] * w_new[0] + w_new[1] * w_new[1])
            out = ti.Vector([f_drive * v_mid[0] * dt, f_gravity * v_mid[0] * dt, p_walls * dt,
                             e_before - e_after, -f_roll.dot(v_mid) * dt, 0.0])
            if ti.static(self.tilted):  # the tilt's work goes into the gravity book
                out[1] += (self.tilt_fx * v_mid[0] + self.tilt_fy * v_mid[1]) * dt
            self.rolling[r, i] = ti.cast(res[4], ti.i32)
            self.f[r, i] = ti.Vector([0.0, 0.0])
            self.tz[r, i] = 0.0
            if ti.static(self.vertical):
                self.th[r, i] = ti.Vector([0.0, 0.0])
                self.fz[r, i] = 0.0
            # 4. drift, guards, absorption, list check
            out[5] = self._drift_and_guards(r, i, sp, x, v_new, w_new, e_after)
        return out

    @ti.func
    def _track(self, r, i, sp, x):
        """Escape anatomy of sphere i after its step, at its new x [m] (MODEL.md section 13).

        An excursion starts when a sphere in play passes the layer edge, records its largest x,
        and ends when the sphere falls back below the edge (binned by that largest x) or passes
        the crest (the last bin; the sphere is then out of play for good). Changes no dynamics.
        """
        if self.an_crossed[r, i] == 0:
            self.an_time[r, sp] += ti.cast(self.dt, ti.f64)
            edge = self.edge_x0 + self.edge_dx * ti.cast(self.an_left_prev[r], float)
            last = self.n_reach_bins - 1
            if x > self.crest_x:
                self.an_hist[r, sp, last] += 1
                self.an_on[r, i] = 0
                self.an_crossed[r, i] = 1
                self.an_left[r] -= 1
            elif self.an_on[r, i] == 1:
                if x < edge:
                    b = ti.min(ti.cast(self.an_max[r, i] / self.reach_bin, ti.i32), last - 1)
                    self.an_hist[r, sp, b] += 1
                    self.an_on[r, i] = 0
                else:
                    self.an_max[r, i] = ti.max(self.an_max[r, i], x)
            elif x > edge:
                self.an_on[r, i] = 1
                self.an_max[r, i] = x

    @ti.func
    def _replica_step(self, r, t, step):
        """One time step of replica r in serialized loops (modes "serial" and "replicas")."""
        if self.nl.need_rebuild[r] == 1:
            self.nl.build_serial(r)
        pair_books = ti.Vector([0.0, 0.0])
        for i in range(self.N):
            pair_books += self._pairs_of(r, i)
        sphere_books = ti.Vector([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        shared = self._replica_factors(r, t)
        for i in range(self.N):
            sphere_books += self._update(r, i, shared)
        self.an_left_prev[r] = self.an_left[r]
        self._add_books(r, pair_books, sphere_books)
        if self.guards.err[r] != 0:
            self.guards.err_step[r] = step

    @ti.func
    def _add_books(self, r, pair_books, sphere_books):
        dt = self.dt
        self.books[r, _B_NORMAL] += pair_books[0] * dt
        self.books[r, _B_TANGENTIAL] += pair_books[1] * dt
        self.books[r, _B_DRIVE] += sphere_books[0]
        self.books[r, _B_GRAVITY] += sphere_books[1]
        self.books[r, _B_WALLS] += sphere_books[2]
        self.books[r, _B_SUBSTRATE] += sphere_books[3]
        self.books[r, _B_ROLLING] += sphere_books[4]
        self.books[r, _B_ABSORBED] += sphere_books[5]

    @ti.kernel
    def _advance_serial(self, n: ti.i32, step0: ti.i64):
        """Modes "serial" / "replicas": every replica advances n steps in one launch.

        Taichi's CPU thread pool does not split a loop of a few iterations over its threads, so
        in mode "replicas" the loop runs over R * spread indices and replica r is the index
        r * spread: the threads' contiguous blocks then hold R / threads replicas each.
        """
        ti.loop_config(serialize=self.serialize)
        for idx in range(self.R * self.spread):
            if idx % self.spread == 0:
                r = idx // self.spread
                for s in range(n):
                    if self.guards.err[r] == 0:
                        step = step0 + s
                        self._replica_step(r, ti.cast(step, ti.f64) * self.dt, step)

    # mode "particles": one launch per step; the top-level loops run in order, each in parallel
    @ti.kernel
    def _step_particles(self, step: ti.i64):
        for r, cx, cy in ti.ndrange(self.R, self.nl.ncx, self.nl.ncy):
            if self.nl.need_rebuild[r] == 1:
                self.nl.clear_cell(r, cx, cy)
        for r, i in ti.ndrange(self.R, self.N):
            if self.nl.need_rebuild[r] == 1:
                self.nl.bin_sphere(r, i)
        for r, i in ti.ndrange(self.R, self.N):
            if self.nl.need_rebuild[r] == 1:
                self.nl.build_list(r, i)
        for r in range(self.R):
            self.nl.need_rebuild[r] = 0
        for r, i in ti.ndrange(self.R, self.N):
            if self.guards.err[r] == 0:
                self._add_books(r, self._pairs_of(r, i), ti.Vector([0.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
        t = ti.cast(step, ti.f64) * self.dt
        for r, i in ti.ndrange(self.R, self.N):
            if self.guards.err[r] == 0:
                self._add_books(r, ti.Vector([0.0, 0.0]), self._update(r, i, self._replica_factors(r, t)))
        for r in range(self.R):
            self.an_left_prev[r] = self.an_left[r]
        for r in range(self.R):
            if self.guards.err[r] != 0 and self.guards.err_step[r] == 0:
                self.guards.err_step[r] = step

    # ---- driving the kernels ---------------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Advance every replica by ``n`` time steps of :attr:`dt` seconds."""
        self._check_alive()
        n = int(n)
        if n < 0:
            raise ConfigError(f"step count must be >= 0 (got {n})")
        if not self._positions_set:
            raise ConfigError(f"{self.N} spheres do not fit on the default lattice of the "
                              f"{self.length} m x {self.width} m box: give positions with set_state()")
        done = 0
        while done < n:
            chunk = min(n - done, self._steps_per_launch)
            start = _time.perf_counter()
            if self.mode == "particles":
                for s in range(chunk):
                    self._step_particles(self.step_count + s)
            else:
                self._advance_serial(chunk, self.step_count)
            self._raise_if_failed(chunk)
            self.step_count += chunk
            done += chunk
            # aim for ~0.2 s per launch: few launches, yet responsive to Ctrl-C and progress bars
            elapsed = _time.perf_counter() - start
            if chunk == self._steps_per_launch:
                target = int(chunk * 0.2 / max(elapsed, 1e-6))
                self._steps_per_launch = int(min(max(target, 16), 4 * chunk, 1 << 20))

    def run(self, seconds: float, callback: Callable[["Simulation"], None] | None = None,
            every: float | None = None) -> None:
        """Advance by ``seconds`` of simulated time (rounded to whole steps).

        Args:
            seconds: simulated time to add [s].
            callback: called as ``callback(sim)`` every ``every`` seconds of simulated time (and
                not at the start).
            every: callback interval [s]; default: once, at the end.
        """
        if not (seconds >= 0 and math.isfinite(seconds)):
            raise ConfigError(f"seconds must be a non-negative number (got {seconds})")
        total = int(round(seconds / self.dt))
        if callback is None:
            self.step(total)
            return
        stride = total if not every else max(1, int(round(every / self.dt)))
        done = 0
        while done < total:
            chunk = min(stride, total - done)
            self.step(chunk)
            done += chunk
            callback(self)

    def _raise_if_failed(self, chunk: int) -> None:
        e = self.guards.first_error()
        if e is None:
            return
        k_mgd = self.params.stiffness * self.d / (self.mass * GRAVITY)
        msg = _guards.message(e, dt=self.dt, d=self.d, max_overlap=self.max_overlap, cell_cap=self.nl.cell_cap,
                              nbr_cap=self.nl.nbr_cap, collision_time=self.params.collision_time,
                              stiffness=self.params.stiffness, k_mgd=k_mgd)
        raise SimulationError(msg, replica=e.replica, sphere=e.sphere, time=e.step * self.dt)

    # ---- for tests and diagnostics ---------------------------------------------------------------
    def contact_pairs(self) -> list[set[tuple[int, int]]]:
        """Per replica, the set of pairs (i < j) the Verlet lists see in contact now (dist < d)."""
        self._check_alive()
        self._rebuild_now()
        return self.nl.pairs_in_contact(self.d)

    def _rebuild_now(self) -> None:
        self.nl.rebuild_all()
        self._raise_if_failed(0)
