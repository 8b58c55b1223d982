"""Files other granular tools read and write: LAMMPS dump and data files, extended XYZ.

Our spheres live in the plane of the plate (MODEL.md section 1): positions are (x, y) in the plate
frame, every centre sits at height z = R above the substrate, velocities are relative to the plate.
These writers add z = R (and v_z = 0) so that OVITO, ParaView or LAMMPS see ordinary 3D spheres;
the readers drop z again. LAMMPS types are our species plus one: type 1 = smooth (light, species
0), type 2 = rough (dark, species 1), as in the LAMMPS reference deck ``in.c1`` (benchmarks/lammps/).
Sphere ids are slot indices plus one, stable over a run, so trajectories can be followed.

- :func:`write_lammps_dump` / :func:`read_lammps_dump`: ``ITEM: ATOMS id type x y z radius vx vy vz
  omegax omegay omegaz`` (the columns of ``dump custom``), several frames per file.
- :func:`write_extxyz` / :func:`read_extxyz`: extended XYZ with a ``Properties=`` line.
- :func:`write_lammps_data` / :func:`read_lammps_data`: ``atom_style sphere`` data files with an
  optional ``Velocities`` section; :func:`read_lammps_data` gives initial-state arrays for seeding a
  run (``taichi-seg run c1 --initial FILE.data``).

All numbers are SI (LAMMPS ``units si``) and are written with 17 significant digits, so a
write-read round trip returns the same float64 values.
"""

from __future__ import annotations

import io
import re
from pathlib import Path
from typing import IO, Iterable, Iterator

import numpy as np

from ..errors import ConfigError, TaichiSegError
from ..params import ABSENT, SPECIES_NAMES

#: Columns of our LAMMPS dumps, in order (``dump custom`` names).
DUMP_COLUMNS = ("id", "type", "x", "y", "z", "radius", "vx", "vy", "vz", "omegax", "omegay", "omegaz")

_F = "%.17g"


def species_to_type(species: np.ndarray) -> np.ndarray:
    """LAMMPS atom type of each species: 0 -> 1 (smooth), 1 -> 2 (rough)."""
    return np.asarray(species, dtype=np.int64) + 1


def type_to_species(types: np.ndarray, source: str = "") -> np.ndarray:
    """Species of LAMMPS types 1 and 2 (int8); any other type is a :class:`ConfigError`."""
    types = np.asarray(types, dtype=np.int64)
    bad = ~np.isin(types, (1, 2))
    if bad.any():
        raise ConfigError(f"{source}: LAMMPS atom type {int(types[bad][0])} has no species "
                          "(type 1 = smooth, type 2 = rough)")
    return (types - 1).astype(np.int8)


def _frame_arrays(position, velocity, angular_velocity, species, active):
    """Validate one frame of one replica; return the arrays of the spheres that are present."""
    position = np.asarray(position, dtype=np.float64)
    n = position.shape[0]
    if position.shape != (n, 2):
        raise ValueError(f"position must be (N, 2), got {position.shape}")
    velocity = np.zeros((n, 2)) if velocity is None else np.asarray(velocity, dtype=np.float64)
    angular_velocity = (np.zeros((n, 3)) if angular_velocity is None
                        else np.asarray(angular_velocity, dtype=np.float64))
    species = np.asarray(species)
    keep = species != ABSENT
    if active is not None:
        keep &= np.asarray(active, dtype=bool)
    ids = np.nonzero(keep)[0] + 1
    return ids, position[keep], velocity[keep], angular_velocity[keep], species[keep]


# ---- LAMMPS dump ----------------------------------------------------------------------------------
def write_lammps_dump(out: IO[str], position, velocity, angular_velocity, species, *, radius: float,
                      box: tuple[float, float], step: int = 0, time: float | None = None,
                      active=None) -> None:
    """Append one frame in LAMMPS ``dump custom`` text format to the open file ``out``.

    Args:
        out: text file open for writing.
        position: (N, 2) [m] plate-frame centres; written with z = radius.
        velocity: (N, 2) [m s^-1] relative to the plate (v_z = 0), or None for zeros.
        angular_velocity: (N, 3) [rad s^-1], or None for zeros.
        species: (N,) 0 smooth, 1 rough, -1 empty slot (left out); type = species + 1.
        radius: sphere radius R [m].
        box: (L, W) [m]; the box bounds are 0..L, 0..W, 0..2R.
        step: time step number written as ``ITEM: TIMESTEP``.
        time: simulated time [s], written as ``ITEM: TIME`` (as ``dump_modify time yes`` does).
        active: optional (N,) bool; inactive spheres are left out.
    """
    ids, pos, vel, omg, spc = _frame_arrays(position, velocity, angular_velocity, species, active)
    n = len(ids)
    lines = []
    if time is not None:
        lines.append("ITEM: TIME\n" + (_F % time))
    lines += ["ITEM: TIMESTEP", str(int(step)), "ITEM: NUMBER OF ATOMS", str(n),
              "ITEM: BOX BOUNDS ff ff ff",
              f"{0.0:.16e} {box[0]:.16e}", f"{0.0:.16e} {box[1]:.16e}", f"{0.0:.16e} {2 * radius:.16e}",
              "ITEM: ATOMS " + " ".join(DUMP_COLUMNS)]
    out.write("\n".join(lines) + "\n")
    table = np.column_stack([
        pos[:, 0], pos[:, 1], np.full(n, radius), np.full(n, radius),
        vel[:, 0], vel[:, 1], np.zeros(n), omg[:, 0], omg[:, 1], omg[:, 2],
    ])
    buf = io.StringIO()
    fmt = "%d %d " + " ".join([_F] * 10)
    np.savetxt(buf, np.column_stack([ids, species_to_type(spc), table]), fmt=fmt)
    out.write(buf.getvalue())


def read_lammps_dump(path: str | Path) -> list[dict]:
    """All frames of a LAMMPS text dump (any ``dump custom`` columns).

    Returns:
        list of dicts with ``step`` (int), ``time`` (float or None), ``box`` ((3, 2) [m]) and
        ``atoms``: column name -> (N,) array, rows sorted by ``id`` when there is an id column.
    """
    frames: list[dict] = []
    with open(path) as f:
        lines = iter(f.read().splitlines())
    frame: dict = {}
    for line in lines:
        if not line.startswith("ITEM:"):
            continue
        item = line[5:].strip()
        if item == "TIME":
            frame["time"] = float(next(lines))
        elif item == "TIMESTEP":
            frame["step"] = int(next(lines))
        elif item == "NUMBER OF ATOMS":
            frame["natoms"] = int(next(lines))
        elif item.startswith("BOX BOUNDS"):
            frame["box"] = np.array([[float(v) for v in next(lines).split()[:2]] for _ in range(3)])
        elif item.startswith("ATOMS"):
            cols = item.split()[1:]
            n = frame.get("natoms", 0)
            rows = [next(lines) for _ in range(n)]
            data = np.loadtxt(io.StringIO("\n".join(rows)), ndmin=2) if n else np.zeros((0, len(cols)))
            atoms = {c: data[:, i] for i, c in enumerate(cols)}
            for c in ("id", "type"):
                if c in atoms:
                    atoms[c] = atoms[c].astype(np.int64)
            if "id" in atoms:
                order = np.argsort(atoms["id"], kind="stable")
                atoms = {c: v[order] for c, v in atoms.items()}
            frame.setdefault("time", None)
            frame["atoms"] = atoms
            frames.append(frame)
            frame = {}
    return frames


# ---- extended XYZ ---------------------------------------------------------------------------------
_XYZ_PROPERTIES = "species:S:1:pos:R:3:radius:R:1:velo:R:3:omega:R:3:id:I:1"


def write_extxyz(out: IO[str], position, velocity, angular_velocity, species, *, radius: float,
                 box: tuple[float, float], step: int = 0, time: float | None = None,
                 active=None) -> None:
    """Append one extended-XYZ frame (arguments as :func:`write_lammps_dump`).

    Columns: ``species`` ("smooth" / "rough"), ``pos`` (x, y, z = R) [m], ``radius`` [m], ``velo``
    [m s^-1], ``omega`` [rad s^-1], ``id`` (slot + 1). The comment line carries the box as
    ``Lattice`` (L, W, 2R), ``Time`` [s] and ``Step``.
    """
    ids, pos, vel, omg, spc = _frame_arrays(position, velocity, angular_velocity, species, active)
    n = len(ids)
    lattice = f"{box[0]!r} 0.0 0.0 0.0 {box[1]!r} 0.0 0.0 0.0 {2 * radius!r}"
    comment = f'Lattice="{lattice}" Properties={_XYZ_PROPERTIES} Step={int(step)}'
    if time is not None:
        comment += f" Time={time!r}"
    comment += ' pbc="F F F"'
    out.write(f"{n}\n{comment}\n")
    names = np.array(SPECIES_NAMES)[np.asarray(spc, dtype=np.int64)]
    for i in range(n):
        nums = (pos[i, 0], pos[i, 1], radius, radius, vel[i, 0], vel[i, 1], 0.0, omg[i, 0], omg[i, 1], omg[i, 2])
        out.write(names[i] + " " + " ".join(_F % v for v in nums) + f" {ids[i]}\n")


_KV = re.compile(r'(\w+)=("[^"]*"|\S+)')


def read_extxyz(path: str | Path) -> list[dict]:
    """Frames of an extended-XYZ file written by :func:`write_extxyz`.

    Returns:
        list of dicts with ``info`` (comment-line key -> string) and ``atoms``: column name -> array
        (``species`` as our species numbers, ``pos`` (N, 3), ``velo`` (N, 3), ``omega`` (N, 3), ...).
    """
    frames = []
    with open(path) as f:
        lines = f.read().splitlines()
    i = 0
    while i < len(lines):
        if not lines[i].strip():
            i += 1
            continue
        n = int(lines[i])
        info = {k: v.strip('"') for k, v in _KV.findall(lines[i + 1])}
        spec = info["Properties"].split(":")
        cols = [(spec[j], spec[j + 1], int(spec[j + 2])) for j in range(0, len(spec), 3)]
        rows = [ln.split() for ln in lines[i + 2:i + 2 + n]]
        atoms, k = {}, 0
        for name, kind, width in cols:
            raw = [r[k:k + width] for r in rows]
            k += width
            if kind == "S":
                vals = np.array([r[0] for r in raw])
                if name == "species":
                    lookup = {s: j for j, s in enumerate(SPECIES_NAMES)}
                    vals = np.array([lookup[s] for s in vals], dtype=np.int8)
            else:
                vals = np.array(raw, dtype=np.int64 if kind == "I" else np.float64).reshape(n, width)
                if width == 1:
                    vals = vals[:, 0]
            atoms[name] = vals
        frames.append({"info": info, "atoms": atoms})
        i += 2 + n
    return frames


# ---- LAMMPS data files (atom_style sphere) --------------------------------------------------------
def write_lammps_data(path: str | Path, position, species, *, diameter: float, density: float,
                      bounds: Iterable[tuple[float, float]], z=None, velocity=None,
                      angular_velocity=None, title: str = "taichi-seg initial state") -> None:
    """Write an ``atom_style sphere`` data file (Atoms and, if given, Velocities sections).

    Args:
        path: output file.
        position: (N, 2) [m] sphere centres (x, y).
        species: (N,) 0 smooth / 1 rough; empty slots (-1) are left out; type = species + 1.
        diameter: d [m];  density: [kg m^-3].
        bounds: ((xlo, xhi), (ylo, yhi), (zlo, zhi)) [m], the LAMMPS box.
        z: (N,) [m] centre heights (default d/2).
        velocity: (N, 2) or (N, 3) [m s^-1];  angular_velocity: (N, 3) [rad s^-1].
    """
    position = np.asarray(position, dtype=np.float64)
    species = np.asarray(species)
    keep = species != ABSENT
    n = int(keep.sum())
    ids = np.nonzero(keep)[0] + 1
    zz = np.full(len(position), 0.5 * diameter) if z is None else np.asarray(z, dtype=np.float64)
    (xlo, xhi), (ylo, yhi), (zlo, zhi) = bounds
    with open(path, "w") as f:
        f.write(f"{title}\n\n{n} atoms\n2 atom types\n\n")
        f.write(f"{xlo!r} {xhi!r} xlo xhi\n{ylo!r} {yhi!r} ylo yhi\n{zlo!r} {zhi!r} zlo zhi\n\n")
        f.write("Atoms # sphere\n\n")
        for i, k in zip(ids, np.nonzero(keep)[0]):
            f.write(f"{i} {int(species[k]) + 1} {diameter!r} {density!r} "
                    f"{_F % position[k, 0]} {_F % position[k, 1]} {_F % zz[k]}\n")
        if velocity is not None or angular_velocity is not None:
            vel = np.zeros((len(position), 3))
            if velocity is not None:
                v = np.asarray(velocity, dtype=np.float64)
                vel[:, :v.shape[1]] = v
            omg = np.zeros((len(position), 3)) if angular_velocity is None else np.asarray(angular_velocity)
            f.write("\nVelocities\n\n")
            for i, k in zip(ids, np.nonzero(keep)[0]):
                f.write(f"{i} " + " ".join(_F % v for v in (*vel[k], *omg[k])) + "\n")


_SECTION_NAMES = ("Atoms", "Velocities", "Masses", "Bonds", "Angles", "Dihedrals", "Impropers",
                  "Pair Coeffs", "PairIJ Coeffs", "Ellipsoids", "Lines", "Triangles", "Bodies")


def read_lammps_data(path: str | Path) -> dict:
    """Read a LAMMPS data file (``atom_style sphere``) into initial-state arrays for seeding a run.

    The file's x and y are taken as plate-frame positions at t = 0 and its velocities as velocities
    relative to the plate; z and v_z are dropped (every centre sits at z = R in our model). Rows
    are ordered by atom id. Used by ``taichi-seg run c1 --initial FILE.data``.

    Returns:
        dict with ``position`` (N, 2) [m], ``species`` (N,) int8 (type 1 -> 0 smooth, 2 -> 1
        rough), ``velocity`` (N, 2) [m s^-1] (zeros without a Velocities section),
        ``angular_velocity`` (N, 3) [rad s^-1], ``diameter`` (N,) [m], ``density`` (N,)
        [kg m^-3], ``z`` (N,) [m], ``ids`` (N,) int, ``bounds`` (3, 2) [m], ``has_velocities``.

    Raises:
        ConfigError: not an atom_style sphere file, a missing or malformed Atoms section, or an
            atom type other than 1 and 2.
    """
    source = str(path)
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ConfigError(f"{source}: cannot read LAMMPS data file ({exc.strerror})") from None
    lines = [ln.split("#", 1) for ln in text.splitlines()[1:]]  # first line is the title
    natoms = None
    bounds = np.zeros((3, 2))
    sections: dict[str, list[list[str]]] = {}
    current = None
    for parts in lines:
        body = parts[0].strip()
        comment = parts[1].strip() if len(parts) > 1 else ""
        if not body:
            continue
        head = next((s for s in _SECTION_NAMES if body == s), None)
        if head is not None:
            current = head
            sections[head] = []
            if head == "Atoms" and comment and comment.split()[0] != "sphere":
                raise ConfigError(f"{source}: Atoms section is '# {comment}', need atom_style sphere")
            continue
        if current is None:
            words = body.split()
            if words[-1] == "atoms":
                natoms = int(words[0])
            for axis, key in enumerate(("xlo", "ylo", "zlo")):
                if len(words) == 4 and words[2] == key:
                    bounds[axis] = (float(words[0]), float(words[1]))
        else:
            sections[current].append(body.split())
    if "Atoms" not in sections or natoms is None:
        raise ConfigError(f"{source}: not a LAMMPS data file with an 'N atoms' header and an Atoms section")
    rows = sections["Atoms"]
    if len(rows) != natoms:
        raise ConfigError(f"{source}: header says {natoms} atoms, Atoms section has {len(rows)}")
    try:
        atoms = np.array([[float(v) for v in r[:7]] for r in rows])
    except ValueError:
        raise ConfigError(f"{source}: Atoms rows must be 'id type diameter density x y z'") from None
    if atoms.shape[1] != 7:
        raise ConfigError(f"{source}: Atoms rows must be 'id type diameter density x y z'")
    order = np.argsort(atoms[:, 0], kind="stable")
    atoms = atoms[order]
    ids = atoms[:, 0].astype(np.int64)
    velocity = np.zeros((natoms, 2))
    omega = np.zeros((natoms, 3))
    if "Velocities" in sections:
        vel = {int(r[0]): [float(v) for v in r[1:7]] for r in sections["Velocities"]}
        missing = [i for i in ids if i not in vel]
        if missing:
            raise ConfigError(f"{source}: Velocities section lacks atom {missing[0]}")
        table = np.array([vel[i] for i in ids])
        velocity, omega = table[:, :2], table[:, 3:6]
    return {
        "position": atoms[:, 4:6].copy(), "species": type_to_species(atoms[:, 1], source),
        "velocity": velocity, "angular_velocity": omega, "diameter": atoms[:, 2].copy(),
        "density": atoms[:, 3].copy(), "z": atoms[:, 6].copy(), "ids": ids, "bounds": bounds,
        "has_velocities": "Velocities" in sections,
    }


def check_initial_state(data: dict, params, source: str = "") -> None:
    """Raise :class:`ConfigError` unless ``read_lammps_data`` output fits ``params``.

    Checks: every diameter and density equals the configured one (relative 1e-6), and every
    centre lies inside the box, at least R from each wall.
    """
    d, rho = params.spheres.diameter, params.spheres.density
    if not np.allclose(data["diameter"], d, rtol=1e-6, atol=0):
        raise ConfigError(f"{source}: sphere diameters differ from spheres.diameter = {d} m")
    if not np.allclose(data["density"], rho, rtol=1e-6, atol=0):
        raise ConfigError(f"{source}: sphere densities differ from spheres.density = {rho} kg/m^3")
    r = 0.5 * d
    x, y = data["position"][:, 0], data["position"][:, 1]
    eps = 1e-12
    outside = (x < r - eps) | (x > params.box.length - r + eps) | (y < r - eps) | (y > params.box.width - r + eps)
    if outside.any():
        k = int(np.nonzero(outside)[0][0])
        raise ConfigError(f"{source}: atom {int(data['ids'][k])} at ({x[k]:.6g}, {y[k]:.6g}) m is not inside the "
                          f"{params.box.length} x {params.box.width} m box (at least R from each wall)")


# ---- exporting a run folder -----------------------------------------------------------------------
def iter_frames(npz, replica: int) -> Iterator[tuple[int, dict]]:
    """(index, arrays of replica ``replica``) for every snapshot of a run's snapshots.npz."""
    for s in range(len(npz["time"])):
        yield s, {
            "position": npz["position"][s, replica], "velocity": npz["velocity"][s, replica],
            "angular_velocity": npz["angular_velocity"][s, replica], "species": npz["species"][s, replica],
            "active": npz["active"][s, replica] if "active" in npz else None,
        }


def export_snapshots(npz, out_dir: str | Path, fmt: str, *, radius: float, box: tuple[float, float],
                     dt: float | None = None) -> list[Path]:
    """Write every snapshot of every replica: one file per replica, one frame per snapshot.

    Args:
        npz: mapping with the snapshots.npz arrays (docs/CONTRACT.md).
        out_dir: folder for ``replica<r>.lammpstrj`` (fmt "lammps-dump") or ``replica<r>.xyz``.
        fmt: "lammps-dump" or "xyz".
        radius: R [m];  box: (L, W) [m].
        dt: time step [s], to write step numbers round(t / dt) (frame index when None).

    Returns:
        the paths written.
    """
    writers = {"lammps-dump": (write_lammps_dump, "lammpstrj"), "xyz": (write_extxyz, "xyz")}
    if fmt not in writers:
        raise TaichiSegError(f"unknown export format '{fmt}' (choose from {', '.join(writers)})")
    write, ext = writers[fmt]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    times = np.asarray(npz["time"], dtype=np.float64)
    n_rep = np.asarray(npz["position"]).shape[1]
    paths = []
    for r in range(n_rep):
        path = out_dir / f"replica{r}.{ext}"
        with open(path, "w") as f:
            for s, a in iter_frames(npz, r):
                step = int(round(times[s] / dt)) if dt else s
                write(f, a["position"], a["velocity"], a["angular_velocity"], a["species"], radius=radius,
                      box=box, step=step, time=float(times[s]), active=a["active"])
        paths.append(path)
    return paths
