"""Sphere-sphere overlaps on the host (numpy/scipy), aware of a periodic transverse box.

The one place that finds the pairs in contact from positions outside the kernels: the engine's
elastic energy (``Simulation._elastic_energy``, MODEL.md §4) and the start protocol's overlap
check (``scenarios.builders.max_overlap``, MODEL.md §9) both call :func:`pair_overlaps`, so a pair
across the seam y = 0 = W of a periodic box counts in both.
"""

from __future__ import annotations

import numpy as np


def pair_overlaps(position: np.ndarray, diameter: float, length: float, width: float,
                  periodic: bool) -> np.ndarray:
    """Overlaps ``d - |r_ij|`` [m] of every pair of spheres closer than ``d``.

    With ``periodic`` the transverse direction wraps with period ``width`` (the minimum image:
    a pair across the seam y = 0 = W is found); x never wraps (its walls are at 0 and L).

    Args:
        position: (n, 2) float64 [m] of the active spheres of one replica.
        diameter: d [m]; length, width: L, W of the box [m].
        periodic: whether y is periodic (``box.transverse == "periodic"``).

    Returns:
        (P,) float64 [m], > 0, one entry per overlapping pair (in scipy's pair order).
    """
    from scipy.spatial import cKDTree

    if len(position) < 2:
        return np.zeros(0)
    if periodic:
        pts = position.copy()
        pts[:, 1] = np.mod(pts[:, 1], width)
        tree = cKDTree(pts, boxsize=[1e6 * length, width])
    else:
        pts = position
        tree = cKDTree(pts)
    pairs = tree.query_pairs(diameter, output_type="ndarray")
    if not len(pairs):
        return np.zeros(0)
    dr = pts[pairs[:, 0]] - pts[pairs[:, 1]]
    if periodic:
        dr[:, 1] -= width * np.round(dr[:, 1] / width)
    return diameter - np.linalg.norm(dr, axis=1)


__all__ = ["pair_overlaps"]
