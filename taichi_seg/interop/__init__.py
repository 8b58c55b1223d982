"""Interoperability with other granular tools: LAMMPS decks and runner, dump/XYZ/data files.

- :mod:`taichi_seg.interop.formats`: write snapshots as LAMMPS dump files and extended XYZ (what
  OVITO and ParaView open); read LAMMPS data files (atom_style sphere) into initial-state arrays.
- :mod:`taichi_seg.interop.lammps`: map our :class:`~taichi_seg.params.Params` onto LAMMPS's
  GRANULAR keywords, write input decks, run ``lmp`` and parse its output.
- :mod:`taichi_seg.interop.crosscheck`: the cases run in both codes (benchmarks/lammps, tests).

Nothing here imports Taichi at import time.
"""
