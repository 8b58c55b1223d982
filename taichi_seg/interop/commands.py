"""Subcommand ``export`` of the ``taichi-seg`` command: a run's snapshots for OVITO, ParaView, LAMMPS.

``taichi-seg export DIR --format lammps-dump|xyz [--out FOLDER]`` reads ``DIR/snapshots.npz`` and
``DIR/manifest.json`` (docs/CONTRACT.md) and writes one file per replica, one frame per snapshot:
``replica<r>.lammpstrj`` (LAMMPS ``dump custom``: id type x y z radius vx vy vz omegax omegay
omegaz) or ``replica<r>.xyz`` (extended XYZ). Default output folder: ``DIR/export-<format>/``.
The written paths go to stdout. Formats: :mod:`taichi_seg.interop.formats`.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import TaichiSegError

FORMATS = ("lammps-dump", "xyz")


def cmd_export(args) -> int:
    from ..params import params_from_dict
    from .formats import export_snapshots

    run = Path(args.dir)
    manifest_path, npz_path = run / "manifest.json", run / "snapshots.npz"
    if not npz_path.is_file():
        raise TaichiSegError(f"{run}: no snapshots.npz (is this a run folder?)")
    if not manifest_path.is_file():
        raise TaichiSegError(f"{run}: no manifest.json (is this a run folder?)")
    try:
        manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
        params = params_from_dict(manifest["params"], str(manifest_path))
    except (ValueError, KeyError) as exc:
        raise TaichiSegError(f"{manifest_path}: unreadable manifest ({exc})") from None
    out = Path(args.out) if args.out else run / f"export-{args.format}"
    with np.load(npz_path) as npz:
        paths = export_snapshots(npz, out, args.format, radius=params.spheres.radius,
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
