"""Analysis of taichi-seg runs: neighbour-colour statistics (C1), escape fits (C2), figures, report.

numpy/scipy/matplotlib only; nothing here imports Taichi, so it runs on any machine and in tests.

- :mod:`.neighbours`: :class:`NeighbourStats` (k nearest neighbours, P(n) against the binomial,
  chi-square, colour-shuffle test, mixing index).
- :mod:`.escape`: the EPL's escape model dN/dt = -(b - cN) N, :func:`fit_escape`,
  :func:`fit_exponential`, :func:`fit_escape_shared`, ensembles (:func:`fit_ensemble`).
- :mod:`.plots`: figure helpers (``ax=None`` -> Axes, no pyplot state).
- :mod:`.run`: :func:`analyze_run` for one run folder (figures + analysis.json).
- :mod:`.report`: ``report.md`` setting our numbers beside the paper's (the runs themselves are
  :mod:`taichi_seg.sweep.reproduce`'s; this package only reads folders).
- :mod:`.structure`: psi6, defects and displacement of a flat pack; :mod:`.gallery`: the paper's
  figures as a folder a reader can check.
- :mod:`.synthetic`: packings and run folders with known answers.
"""

from .escape import (PAPER, EnsembleFit, EscapeFit, ExponentialFit, SharedEscapeFit, ensemble_mean,
                     escape_curve, fit_curvature, fit_ensemble, fit_escape, fit_escape_shared,
                     fit_exponential)
from .neighbours import NeighbourStats, ShuffleResult, binomial_reference


def __getattr__(name):
    # the run-folder and report layers pull in matplotlib; load them on first use
    if name in ("analyze_run", "read_run"):
        from . import run

        return getattr(run, name)
    if name == "write_report":
        from . import report

        return getattr(report, name)
    raise AttributeError(f"module 'taichi_seg.analysis' has no attribute {name!r}")


__all__ = [
    "PAPER", "EnsembleFit", "EscapeFit", "ExponentialFit", "NeighbourStats", "SharedEscapeFit",
    "ShuffleResult", "analyze_run", "binomial_reference", "ensemble_mean", "escape_curve",
    "fit_curvature", "fit_ensemble", "fit_escape", "fit_escape_shared", "fit_exponential", "read_run",
    "write_report",
]
