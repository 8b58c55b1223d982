"""Batched parameter sweeps, the C2 calibration and the lone-sphere threshold (issue 7).

- :mod:`.grid`: ``--grid key=lo:hi:n`` axes, points, batching into compatible replicas;
- :mod:`.batch`: one batch (points x seeds as the replicas of one Simulation), a picklable task;
- :mod:`.executors`: local worker processes or a dask.distributed cluster;
- :mod:`.core`: the resumable sweep folder, ``sweep.csv``; :mod:`.summary`: rows, Gamma window
  and mu_r ratio; :mod:`.figures`, :mod:`.report`;
- :mod:`.calibrate`: coarse-to-fine search of the paper's uncertainties and the open choices;
- :mod:`.threshold`: Gamma at which one sphere of each species first crosses the crest;
- the ``sweep``, ``calibrate``, ``threshold`` and ``reproduce`` subcommands are
  :mod:`taichi_seg.cli.sweep`.

Nothing here imports Taichi at import time; batches do, in whichever process runs them.
"""

from .core import SweepSpec, run_sweep  # noqa: F401
from .grid import Axis, parse_axis  # noqa: F401

__all__ = ["Axis", "SweepSpec", "parse_axis", "run_sweep"]
