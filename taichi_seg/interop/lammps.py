"""LAMMPS as a referee: our Params mapped onto GRANULAR keywords, input decks, a runner, parsers.

LAMMPS's GRANULAR package (Debian's ``lammps``, 29 Sep 2021 update 2; ``benchmarks/lammps/
install.sh``) is what a granular physicist would use instead of us. This module writes a deck that
runs the same physics as our engine from the same :class:`~taichi_seg.params.Params` and the same
initial state, runs ``lmp`` in a temporary folder and reads its thermo output and dump files back
into our plate-frame arrays.

How the model (MODEL.md sections 3-5) maps onto LAMMPS (SI units, 3D):

- The quasi-2D model becomes a real 3D monolayer: gravity g along -z and a floor
  ``fix wall/gran ... zplane 0.0 NULL`` that stands for the substrate. ``fix enforce2d`` is not
  used: it zeroes omega_x and omega_y, the spins that make rolling.
- Sphere pairs: ``pair_style granular``, ``hooke k gamma_N`` + ``damping mass_velocity``. LAMMPS's
  mass_velocity damping force is ``-eta_n0 m_eff v_n`` with m_eff the reduced mass, so its
  coefficient eta_n0 is our rate gamma_N [s^-1] (MODEL.md 4.1: F = -gamma_N m_bar v_n), not
  gamma_N m_bar. Tangential: ``linear_nohistory 0.5 nu_k`` (force -min(0.5 eta_n |v_t|, nu_k
  |F_n|), i.e. gamma_S = gamma_N / 2 with the Coulomb cap on the total normal force), nu_k per
  pair of types (the mean of the two mu_k by default).
- Walls (x and y): ``fix wall/gran`` hooke with k_w and gamma_N,w (m_eff = m for a wall, as in
  MODEL.md 5), ``linear_nohistory 0.5 nu_w``; one fix per species because nu_w is the species'
  mu_k. The container moves as a rigid body: every wall and the floor ``wiggle x A 1/f``.
- Substrate: one floor fix per species (friction differs by species). Tangential
  ``linear_history k_t 0.5 mu_k`` (a stiff spring with a Coulomb slider: static while rolling, a
  kinetic force mu_k N while sliding), ``rolling sds k_r gamma_r mu_r'`` (a rolling torque capped
  at mu_r' N R), normal hooke with a stiff, strongly damped spring (the model has no vertical
  motion; floor_restitution sets how fast a vertical bounce dies).

Limits of the mapping (why the codes can differ):

- LAMMPS has one friction coefficient per contact: no static/kinetic split. The floor uses mu_k.
  Our mu_s only caps static friction while rolling; a collision always exceeds it, and the plate
  alone needs (2/7) Gamma < mu (MODEL.md 3.4), so mu_k in its place changes nothing in C1/C2 at
  Gamma = 0.13 but would move the sliding threshold of test T4.
- ``rolling sds`` is a torque, so a rolling sphere decelerates at (5/7) mu_r g: our
  ``substrate.rolling_friction = "force"`` convention. Our default "deceleration" convention is
  mapped by passing mu_r' = (7/5) mu_r (``Params.substrate.rolling_force_factor``), which gives the
  same rolling dynamics. LAMMPS also applies the rolling torque while a sphere slides; our default
  applies rolling friction only while rolling (open choice 5); the difference is mu_r / mu_k ~ 2 %
  of the sliding deceleration.
- LAMMPS's tangential slip at a sphere-sphere or sphere-wall contact is the full 3D one, so the
  rolling spins omega_x, omega_y give a *vertical* slip R (omega_i + omega_j) x n and a vertical
  friction force with a torque on the rolling spins. The EPL model leaves exactly this force out
  (MODEL.md 4.2, "not included"), so collisions of rolling spheres differ unless the pair and wall
  tangential friction is switched off in both codes (``sphere_friction = 0``,
  ``wall_friction = 0``), which the comparisons do for their analytic rows. Our
  ``contact.vertical_friction = true`` (MODEL.md 4.3) adds that force, and then the codes agree
  with friction on (``crosscheck.vertical_friction``).
- The floor is a spring: a sphere sits mg/k_f below R and vertical forces in collisions change the
  normal load N; our model has N = m g exactly.
- Time integration: velocity Verlet (``nve/sphere``) against our symplectic Euler with a
  velocity-level Coulomb projection; both at the same dt.
- Drive phase: LAMMPS wiggles as x = A - A cos(omega t'). The deck puts the walls at lo = -A and
  starts the step counter at round(T / (4 dt)) (``reset_timestep``), so that in LAMMPS's ``time``
  the plate is at x_s = A sin(omega t) with velocity A omega cos(omega t), our drive, to within
  half a step of phase.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import tempfile
import time as _time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import TaichiSegError
from ..params import GRAVITY, Params, _restitution_damping
from . import formats

#: Dump columns the decks ask for.
DUMP_COLUMNS = formats.DUMP_COLUMNS


#: |u| [m/s] below which a sphere counts as rolling when rolling is read off velocities (both codes).
SLIP_TOLERANCE = 1.0e-4


class LammpsError(TaichiSegError):
    """``lmp`` is missing, failed, or wrote output we cannot read."""


def lammps_executable() -> str | None:
    """Path of ``lmp`` ($TAICHI_SEG_LMP, else PATH), or None when LAMMPS is not installed."""
    exe = os.environ.get("TAICHI_SEG_LMP") or shutil.which("lmp")
    return exe if exe and os.access(exe, os.X_OK) else None


def mpirun_executable() -> str | None:
    """Path of ``mpirun`` (Open MPI, a dependency of Debian's lammps), or None."""
    return shutil.which("mpirun")


# ---- parameter mapping ----------------------------------------------------------------------------
@dataclass(frozen=True)
class LammpsMapping:
    """Our parameters in LAMMPS's terms (SI). Build with :func:`mapping`.

    Attributes (species-indexed tuples are (smooth, rough) = types (1, 2)):
        dt: time step [s]; radius, diameter [m]; density [kg m^-3]; mass [kg].
        k_pair [N/m], gamma_pair [s^-1] (eta_n0 of damping mass_velocity), nu_pair: {(ti, tj): nu_k}.
        k_wall [N/m], gamma_wall [s^-1], nu_wall: per species.
        k_floor [N/m], gamma_floor [s^-1], kt_floor [N/m], mu_floor: per species (mu_k).
        k_roll [N/m], gamma_roll [N s/m], mu_roll: per species (rolling_force_factor * mu_r).
        amplitude A [m], period 1/f [s] (0: no drive), phase_steps: the step counter at t = 0.
        length, width [m], transverse: "walls" | "periodic"; gravity [m s^-2].
    """

    dt: float
    radius: float
    diameter: float
    density: float
    mass: float
    k_pair: float
    gamma_pair: float
    nu_pair: dict
    k_wall: float
    gamma_wall: float
    nu_wall: tuple
    k_floor: float
    gamma_floor: float
    kt_floor: float
    mu_floor: tuple
    k_roll: float
    gamma_roll: float
    mu_roll: tuple
    amplitude: float
    period: float
    phase_steps: int
    length: float
    width: float
    transverse: str
    gravity: float = GRAVITY

    @property
    def omega(self) -> float:
        """Drive angular frequency [rad s^-1] (0 without drive)."""
        return 2 * math.pi / self.period if self.period > 0 else 0.0

    @property
    def floor_sink(self) -> float:
        """Static overlap m g / k_floor of a sphere resting on the floor [m]."""
        return self.mass * self.gravity / self.k_floor

    def plate_position(self, t) -> np.ndarray:
        """x_s(t) = A sin(omega t) [m]."""
        return self.amplitude * np.sin(self.omega * np.asarray(t))

    def plate_velocity(self, t) -> np.ndarray:
        """V_s(t) = A omega cos(omega t) [m s^-1]."""
        return self.amplitude * self.omega * np.cos(self.omega * np.asarray(t))


def mapping(params: Params, *, floor_stiffness_factor: float = 2.0, floor_restitution: float = 0.3,
            k_roll: float = 1.0e3, gamma_roll: float = 0.3) -> LammpsMapping:
    """Map ``params`` onto LAMMPS coefficients (see the module docstring for each choice).

    Args:
        params: our parameters.
        floor_stiffness_factor: k_floor / k [-] (default 2: the walls' stiffness).
        floor_restitution: normal restitution of the floor spring (the model has no vertical motion;
            a low value damps vertical bounces quickly).
        k_roll: ``rolling sds`` spring [N/m]; gamma_roll: its dashpot [N s/m]. Both only set how fast
            the rolling torque reaches its cap mu_r' N R (here within a few nm of rolling).

    Returns:
        the mapping; the floor's tangential spring is k_t = (2/7) k_floor so that its stick-slip
        oscillation has the normal contact's frequency (effective tangential mass (2/7) m).
    """
    sp = params.spheres
    m = sp.mass
    mu_k = (params.smooth.mu_k, params.rough.mu_k)
    nu = {}
    for i in (0, 1):
        for j in (i, 1):
            if params.contact.sphere_friction == "mean":
                nu[(i + 1, j + 1)] = 0.5 * (mu_k[i] + mu_k[j])
            else:
                nu[(i + 1, j + 1)] = float(params.contact.sphere_friction)
    if params.contact.wall_friction == "species":
        nu_w = mu_k
    else:
        nu_w = (float(params.contact.wall_friction),) * 2
    k_floor = floor_stiffness_factor * params.stiffness
    gamma_floor = _restitution_damping(floor_restitution, math.sqrt(k_floor / m))
    factor = params.substrate.rolling_force_factor
    period = 1.0 / params.drive.frequency if params.drive.amplitude > 0 and params.drive.frequency > 0 else 0.0
    dt = params.dt
    return LammpsMapping(
        dt=dt, radius=sp.radius, diameter=sp.diameter, density=sp.density, mass=m,
        k_pair=params.stiffness, gamma_pair=params.gamma_n, nu_pair=nu,
        k_wall=params.wall_stiffness, gamma_wall=params.gamma_n_wall, nu_wall=tuple(nu_w),
        k_floor=k_floor, gamma_floor=gamma_floor, kt_floor=2.0 / 7.0 * k_floor, mu_floor=mu_k,
        k_roll=k_roll, gamma_roll=gamma_roll,
        mu_roll=(factor * params.smooth.mu_r, factor * params.rough.mu_r),
        amplitude=params.drive.amplitude if period else 0.0, period=period,
        phase_steps=int(round(period / (4 * dt))) if period else 0,
        length=params.box.length, width=params.box.width, transverse=params.box.transverse,
    )


# ---- decks ----------------------------------------------------------------------------------------
def _g(x: float) -> str:
    return repr(float(x))


def data_file_text(mp: LammpsMapping, position, species, velocity=None, angular_velocity=None) -> str:
    """The LAMMPS data file of a plate-frame state at t = 0, in LAMMPS's lab frame.

    Positions are unchanged (the deck puts the plate at x_s(0) = 0); velocities get the plate's
    V_s(0) = A omega added; centres sit at z = R - m g / k_floor (resting on the floor spring).

    Args:
        mp: the mapping; position: (N, 2) [m]; species: (N,) 0/1 (-1 left out);
        velocity: (N, 2) [m s^-1] relative to the plate; angular_velocity: (N, 3) [rad s^-1].
    """
    position = np.asarray(position, dtype=np.float64)
    n = len(position)
    vel = np.zeros((n, 2)) if velocity is None else np.array(velocity, dtype=np.float64)
    vel[:, 0] += float(mp.plate_velocity(0.0))
    omg = np.zeros((n, 3)) if angular_velocity is None else np.asarray(angular_velocity, dtype=np.float64)
    pad = 2 * mp.diameter
    if mp.transverse == "periodic":
        ylo, yhi = 0.0, mp.width
    else:
        ylo, yhi = -pad, mp.width + pad
    bounds = ((-mp.amplitude - pad, mp.length + mp.amplitude + pad), (ylo, yhi), (-pad, 4 * mp.diameter))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "init.data"
        formats.write_lammps_data(path, position, species, diameter=mp.diameter, density=mp.density,
                                  bounds=bounds, z=np.full(n, mp.radius - mp.floor_sink), velocity=vel,
                                  angular_velocity=omg, title="taichi-seg initial state (LAMMPS lab frame)")
        return path.read_text()


def deck(params: Params, n_steps: int, *, dump_every: int | None = None, thermo_every: int | None = None,
         data_file: str = "init.data", dump_file: str = "dump.lammpstrj", mp: LammpsMapping | None = None,
         skin: float | None = None) -> str:
    """A LAMMPS input deck running ``params`` for ``n_steps`` steps from ``data_file``.

    Args:
        params: our parameters (see :func:`mapping` for how each is used).
        n_steps: steps to run.
        dump_every: write a ``dump custom`` frame (DUMP_COLUMNS) every this many steps (None: no dump).
        thermo_every: thermo output interval (default n_steps // 10).
        data_file: the data file to read (:func:`data_file_text`).
        dump_file: the dump's name in the run folder.
        mp: a precomputed mapping (default ``mapping(params)``).
        skin: neighbour skin [m] (default params.numerics.skin * d).

    Returns:
        the deck text. Thermo columns: Step, Time [s], c_tke (translational, lab frame) [J], c_rke (rotational) [J].
    """
    mp = mp or mapping(params)
    skin = params.numerics.skin * mp.diameter if skin is None else skin
    thermo_every = thermo_every or max(1, n_steps // 10)
    wig = f" wiggle x {_g(mp.amplitude)} {_g(mp.period)}" if mp.period else ""
    y_bound = "p" if mp.transverse == "periodic" else "f"
    lines = [
        f"# generated by taichi_seg.interop.lammps from {params.source}",
        "units           si",
        "atom_style      sphere",
        "atom_modify     map array",
        "dimension       3",
        f"boundary        f {y_bound} m",
        "newton          off",
        "comm_modify     vel yes",
        "processors      * * 1",
        f"read_data       {data_file}",
        "group           smooth type 1",
        "group           rough type 2",
        f"neighbor        {_g(skin)} bin",
        "neigh_modify    delay 0 every 1 check yes",
        "pair_style      granular",
    ]
    for (ti, tj), nu in sorted(mp.nu_pair.items()):
        lines.append(f"pair_coeff      {ti} {tj} hooke {_g(mp.k_pair)} {_g(mp.gamma_pair)} "
                     f"tangential linear_nohistory 0.5 {_g(nu)} damping mass_velocity")
    lines += [
        f"fix             grav all gravity {_g(mp.gravity)} vector 0 0 -1",
        "fix             nve all nve/sphere",
    ]
    for s, group in enumerate(("smooth", "rough")):
        lines.append(
            f"fix             floor_{group} {group} wall/gran granular hooke {_g(mp.k_floor)} {_g(mp.gamma_floor)} "
            f"tangential linear_history {_g(mp.kt_floor)} 0.5 {_g(mp.mu_floor[s])} "
            f"rolling sds {_g(mp.k_roll)} {_g(mp.gamma_roll)} {_g(mp.mu_roll[s])} damping mass_velocity "
            f"zplane 0.0 NULL{wig}")
        wall = (f"wall/gran granular hooke {_g(mp.k_wall)} {_g(mp.gamma_wall)} tangential linear_nohistory 0.5 "
                f"{_g(mp.nu_wall[s])} damping mass_velocity")
        lines.append(f"fix             xwall_{group} {group} {wall} xplane {_g(-mp.amplitude)} "
                     f"{_g(mp.length - mp.amplitude)}{wig}")
        if mp.transverse == "walls":
            lines.append(f"fix             ywall_{group} {group} {wall} yplane 0.0 {_g(mp.width)}{wig}")
    lines += [
        f"timestep        {_g(mp.dt)}",
        # the wiggle phase counts from step 0: starting at T/4 turns A - A cos into A sin (module doc)
        f"reset_timestep  {mp.phase_steps}",
        "compute         tke all ke",
        "compute         rke all erotate/sphere",
        "thermo_style    custom step time c_tke c_rke",
        "thermo_modify   format float %.15g",
        f"thermo          {thermo_every}",
    ]
    if dump_every:
        # frames at t = 0, dump_every, 2 dump_every, ... steps after the phase offset, not at
        # multiples of dump_every in LAMMPS's step counter
        n0, k = mp.phase_steps, int(dump_every)
        lines += [f"variable        dnext equal {n0}+{k}*(floor((step-{n0})/{k})+1)",
                  f"dump            d all custom {k} {dump_file} " + " ".join(DUMP_COLUMNS),
                  "dump_modify     d sort id format float %.17g every v_dnext first yes"]
    lines.append(f"run             {int(n_steps)}")
    return "\n".join(lines) + "\n"


# ---- running --------------------------------------------------------------------------------------
@dataclass
class LammpsRun:
    """Output of one ``lmp`` run.

    Attributes:
        log: the log text; thermo: list of runs, each column name -> (rows,) array;
        dumps: frames of the dump file (:func:`formats.read_lammps_dump`), [] without one;
        wall_seconds: wall time of the whole process [s]; loop_seconds: LAMMPS's "Loop time" of the
        last run [s]; nprocs: MPI ranks.
    """

    log: str
    thermo: list
    dumps: list = field(default_factory=list)
    wall_seconds: float = 0.0
    loop_seconds: float = float("nan")
    nprocs: int = 1


def mpi_prefix(nprocs: int) -> list[str]:
    """``mpirun`` arguments for ``nprocs`` ranks ([] for 1); root is allowed, as in containers."""
    if nprocs <= 1:
        return []
    mpirun = mpirun_executable()
    if mpirun is None:
        raise LammpsError("mpirun not found: install Open MPI (a dependency of Debian's lammps package)")
    # yield when idle: on a shared machine busy-polling ranks steal each other's cores
    prefix = [mpirun, "-np", str(nprocs), "--bind-to", "none", "--mca", "mpi_yield_when_idle", "1"]
    if nprocs > (os.cpu_count() or 1):
        prefix.append("--oversubscribe")
    if os.geteuid() == 0:
        prefix.insert(1, "--allow-run-as-root")
    return prefix


def run_lammps(deck_text: str, files: dict | None = None, *, nprocs: int = 1, timeout: float = 600.0,
               dump_file: str = "dump.lammpstrj", keep: str | Path | None = None) -> LammpsRun:
    """Run ``lmp`` on ``deck_text`` in a temporary folder and parse what it wrote.

    Args:
        deck_text: the input deck; files: other input files, name -> text (the data file).
        nprocs: MPI ranks (through mpirun when > 1).
        timeout: seconds before the run is killed.
        dump_file: the dump to read back, if the deck writes it.
        keep: copy the run folder here (for inspection) instead of discarding it.

    Raises:
        LammpsError: lmp missing, non-zero exit (with the log's ERROR line), or a timeout.
    """
    exe = lammps_executable()
    if exe is None:
        raise LammpsError("LAMMPS not found: run benchmarks/lammps/install.sh (Debian package 'lammps')")
    with tempfile.TemporaryDirectory(prefix="taichi-seg-lammps-") as tmp:
        tmp = Path(tmp)
        (tmp / "in.deck").write_text(deck_text)
        for name, text in (files or {}).items():
            (tmp / name).write_text(text)
        cmd = mpi_prefix(nprocs) + [exe, "-in", "in.deck", "-log", "log.lammps", "-screen", "none", "-nocite"]
        env = dict(os.environ, OMP_NUM_THREADS="1")
        t0 = _time.perf_counter()
        try:
            proc = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True, timeout=timeout, env=env)
        except subprocess.TimeoutExpired:
            raise LammpsError(f"lmp ran past {timeout} s") from None
        wall = _time.perf_counter() - t0
        log = (tmp / "log.lammps").read_text() if (tmp / "log.lammps").exists() else ""
        if proc.returncode != 0 or "ERROR" in log:
            err = next((ln for ln in (log + proc.stdout + proc.stderr).splitlines() if "ERROR" in ln),
                       (proc.stderr or proc.stdout).strip()[-300:])
            raise LammpsError(f"lmp failed (exit {proc.returncode}): {err.strip()}")
        dumps = formats.read_lammps_dump(tmp / dump_file) if (tmp / dump_file).exists() else []
        if keep is not None:
            shutil.copytree(tmp, keep, dirs_exist_ok=True)
    loops = re.findall(r"Loop time of ([0-9.eE+-]+) on (\d+) procs", log)
    return LammpsRun(log=log, thermo=parse_thermo(log), dumps=dumps, wall_seconds=wall,
                     loop_seconds=float(loops[-1][0]) if loops else float("nan"), nprocs=nprocs)


def parse_thermo(log: str) -> list[dict]:
    """Thermo tables of a LAMMPS log: one dict (column -> array) per ``run`` command."""
    runs = []
    lines = log.splitlines()
    i = 0
    while i < len(lines):
        words = lines[i].split()
        if words and words[0] == "Step":
            cols, rows = words, []
            i += 1
            while i < len(lines) and not lines[i].startswith("Loop time"):
                parts = lines[i].split()
                if len(parts) == len(cols):
                    try:
                        rows.append([float(v) for v in parts])
                    except ValueError:
                        pass  # a WARNING line between thermo rows
                i += 1
            table = np.array(rows).reshape(-1, len(cols))
            runs.append({c: table[:, k] for k, c in enumerate(cols)})
        i += 1
    return runs


# ---- reading LAMMPS's state back into our frame ---------------------------------------------------
def frame_to_plate(frame: dict, mp: LammpsMapping, slip_tolerance: float = SLIP_TOLERANCE) -> dict:
    """One dump frame as our plate-frame arrays.

    Args:
        frame: from :func:`formats.read_lammps_dump` with DUMP_COLUMNS.
        mp: the mapping the deck was written with (drive phase, radius).
        slip_tolerance: |u| [m/s] below which a sphere counts as rolling. LAMMPS's floor contact is a
            spring, so a rolling sphere's contact point creeps by ~1e-5 m/s instead of u = 0.

    Returns:
        dict: ``time`` [s], ``step``, ``position`` (N, 2) [m], ``velocity`` (N, 2) [m/s] relative
        to the plate, ``angular_velocity`` (N, 3), ``species`` (N,), ``z``, ``vz`` (N,), ``slip``
        (N, 2) [m/s] the contact-point velocity u (MODEL.md 3.1), ``rolling`` (N,) bool.
    """
    a = frame["atoms"]
    t = (frame["step"] - mp.phase_steps) * mp.dt
    pos = np.column_stack([a["x"] - mp.plate_position(t), a["y"]])
    vel = np.column_stack([a["vx"] - mp.plate_velocity(t), a["vy"]])
    omg = np.column_stack([a["omegax"], a["omegay"], a["omegaz"]])
    slip = np.column_stack([vel[:, 0] - a["radius"] * omg[:, 1], vel[:, 1] + a["radius"] * omg[:, 0]])
    return {
        "time": t, "step": int(frame["step"]), "position": pos, "velocity": vel, "angular_velocity": omg,
        "species": formats.type_to_species(a["type"]), "z": a["z"], "vz": a["vz"], "slip": slip,
        "rolling": np.hypot(slip[:, 0], slip[:, 1]) < slip_tolerance, "ids": a["id"],
    }


def run_state(params: Params, position, species, velocity=None, angular_velocity=None, *, n_steps: int,
              dump_every: int, nprocs: int = 1, timeout: float = 600.0, mp: LammpsMapping | None = None,
              slip_tolerance: float = SLIP_TOLERANCE, keep: str | Path | None = None) -> tuple[list[dict], LammpsRun]:
    """Run LAMMPS from a plate-frame state for ``n_steps``; frames every ``dump_every`` steps.

    Args are those of :func:`data_file_text` and :func:`deck`. Returns (plate-frame frames from
    :func:`frame_to_plate`, the raw :class:`LammpsRun`).
    """
    mp = mp or mapping(params)
    text = deck(params, n_steps, dump_every=dump_every, mp=mp)
    data = data_file_text(mp, position, species, velocity, angular_velocity)
    run = run_lammps(text, {"init.data": data}, nprocs=nprocs, timeout=timeout, keep=keep)
    return [frame_to_plate(f, mp, slip_tolerance) for f in run.dumps], run
