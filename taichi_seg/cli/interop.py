"""Subcommand ``export`` of the ``taichi-seg`` command: a run's snapshots for OVITO, ParaView, LAMMPS.

``taichi-seg export DIR --format lammps-dump|xyz [--out FOLDER]`` reads the snapshots and the
manifest of a run folder (:func:`taichi_seg.runfolder.load_run`) and writes one file per replica, one
frame per snapshot:
``replica<r>.lammpstrj`` (LAMMPS ``dump custom``: id type x y z radius vx vy vz omegax omegay
omegaz) or ``replica<r>.xyz`` (extended XYZ). Default output folder: ``DIR/export-<format>/``.
The written paths go to stdout. Formats: :mod:`taichi_seg.interop.formats`, the LAMMPS side :mod:`taichi_seg.interop`.
"""

from __future__ import annotations

from pathlib import Path

FORMATS = ("lammps-dump", "xyz")


def cmd_export(args) -> int:
    from ..runfolder import SNAPSHOT_FIELDS, load_run
    from ..interop.formats import export_snapshots

    run = Path(args.dir)
    params, _, arrays = load_run(run, require=("time", *SNAPSHOT_FIELDS))
    out = Path(args.out) if args.out else run / f"export-{args.format}"
    paths = export_snapshots(arrays, out, args.format, radius=params.spheres.radius,
                             box=(params.box.length, params.box.width), dt=params.dt)
    for p in paths:
        print(p)
    return 0


def add_subcommands(subparsers) -> None:
    """Add ``export`` to the ``taichi-seg`` parser."""
    p = subparsers.add_parser(
        "export", help="write a run's snapshots as LAMMPS dump or extended XYZ files",
        description="Write every snapshot of a run folder as LAMMPS dump files (id type x y z radius vx vy vz "
                    "omegax omegay omegaz) or extended XYZ, one file per replica, for OVITO and ParaView.")
    p.add_argument("dir", help="run folder (recordings/<scenario>-<time>/)")
    p.add_argument("--format", choices=FORMATS, default="lammps-dump", help="output format (default lammps-dump)")
    p.add_argument("--out", default=None, help="output folder (default DIR/export-<format>/)")
    p.set_defaults(func=cmd_export)
