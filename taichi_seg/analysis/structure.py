"""Structure of a dense flat-plate pack (C1): bond-orientational order, defects, displacement.

Why a C1 pack does or does not mix (MODEL.md §9, C1): monodisperse spheres at ~80 % area fraction
can stay a triangular crystal, in which a sphere swaps places only where the lattice is broken.
These numbers say how crystalline a snapshot is and how far each species has moved:

- **psi6** of sphere j: ``psi6_j = (1/n_j) sum_k exp(6 i theta_jk)`` over its n_j neighbours closer
  than ``cutoff`` (default "auto": 1.35 x the median nearest-neighbour distance, between a
  triangular lattice's first shell, a, and its second, 1.73 a; ~1.4 d in a pack at 80 % area).
  ``|psi6_j|`` is 1 in a perfect triangular lattice, ~0 in a square one or a gas.
  ``psi6_local`` is the mean of ``|psi6_j|``; ``psi6_global`` is ``|mean psi6_j|`` (one orientation
  for the whole pack: low in a polycrystal even when every grain is perfect).
- **defect fraction**: the share of spheres with a coordination other than 6.
- **msd**: mean squared displacement per species between two snapshots [d^2], spheres active in both.

Only "centre" spheres (further than ``margin`` from every side of the box) enter psi6 and the
defect fraction: the walls cut the neighbour shell.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class Structure:
    """Order of one snapshot of one replica.

    Attributes:
        psi6_local: mean |psi6_j| over centre spheres [-].
        psi6_global: |mean psi6_j| over centre spheres [-].
        defect_fraction: centre spheres whose coordination is not 6 [-].
        mean_coordination: mean number of neighbours within the cutoff, centre spheres [-].
        n_centres: spheres that entered the means.
    """

    psi6_local: float
    psi6_global: float
    defect_fraction: float
    mean_coordination: float
    n_centres: int

    def to_dict(self) -> dict:
        return asdict(self)


AUTO_CUTOFF = 1.35  #: "auto" cutoff in units of the median nearest-neighbour distance


def neighbour_cutoff(position: np.ndarray, cutoff="auto", diameter: float = 1.0, tree=None) -> float:
    """The neighbour distance [m]: ``cutoff`` x d, or "auto" (:data:`AUTO_CUTOFF` x the median
    nearest-neighbour distance of ``position``; ``tree``: its cKDTree, if built already)."""
    if cutoff == "auto":
        dist, _ = (cKDTree(position) if tree is None else tree).query(position, k=2)
        return AUTO_CUTOFF * float(np.median(dist[:, 1]))
    return float(cutoff) * diameter


def psi6(position: np.ndarray, diameter: float, cutoff="auto") -> tuple[np.ndarray, np.ndarray]:
    """Per-sphere bond-orientational order and coordination.

    Args:
        position: (N, 2) [m] centres.
        diameter: d [m].
        cutoff: neighbour distance in units of d, or "auto" (:func:`neighbour_cutoff`).

    Returns:
        (psi6 (N,) complex, coordination (N,) int); psi6 = 0 for a sphere without neighbours.
    """
    pos = np.asarray(position, float)
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise ValueError(f"expected positions (N, 2), got {pos.shape}")
    tree = cKDTree(pos)
    pairs = tree.query_pairs(neighbour_cutoff(pos, cutoff, diameter, tree), output_type="ndarray")
    n = len(pos)
    coord = np.zeros(n, int)
    acc = np.zeros(n, complex)
    if len(pairs):
        i, j = pairs[:, 0], pairs[:, 1]
        dx = pos[j] - pos[i]
        bond = np.exp(6j * np.arctan2(dx[:, 1], dx[:, 0]))  # the reverse bond has the same 6-fold phase
        np.add.at(acc, i, bond)
        np.add.at(acc, j, bond)
        np.add.at(coord, i, 1)
        np.add.at(coord, j, 1)
    out = np.where(coord > 0, acc / np.maximum(coord, 1), 0.0)
    return out, coord


def structure(position: np.ndarray, diameter: float, box=None, cutoff="auto",
              margin: float = 1.5) -> Structure:
    """:class:`Structure` of one configuration.

    Args:
        position: (N, 2) [m] centres of the spheres that take part.
        diameter: d [m].
        box: (L, W) [m] plate size (0 <= x <= L, 0 <= y <= W); None: the spheres' bounding box.
        cutoff: neighbour distance [d], or "auto" (:func:`neighbour_cutoff`).
        margin: centre spheres are further than this from every side [d].
    """
    pos = np.asarray(position, float)
    if len(pos) < 7:
        raise ValueError(f"need at least 7 spheres, got {len(pos)}")
    lo, hi = (pos.min(axis=0), pos.max(axis=0)) if box is None else (np.zeros(2), np.asarray(box, float)[:2])
    centre = np.minimum(pos - lo, hi - pos).min(axis=1) > margin * diameter
    if not centre.any():
        raise ValueError(f"no sphere is further than {margin} d from the box sides")
    p6, coord = psi6(pos, diameter, cutoff)
    return Structure(psi6_local=float(np.abs(p6[centre]).mean()), psi6_global=float(abs(p6[centre].mean())),
                     defect_fraction=float(np.mean(coord[centre] != 6)),
                     mean_coordination=float(coord[centre].mean()), n_centres=int(centre.sum()))


def msd(position0: np.ndarray, position1: np.ndarray, species: np.ndarray, diameter: float,
        active0=None, active1=None) -> tuple[float, float]:
    """Mean squared displacement [d^2] of (light, dark) spheres between two snapshots of one replica
    (plate frame; C1 has walls on every side, so no unwrapping). nan for a species with no sphere."""
    x0, x1 = np.asarray(position0, float), np.asarray(position1, float)
    spc = np.asarray(species).astype(int)
    ok = spc >= 0
    if active0 is not None:
        ok &= np.asarray(active0, bool)
    if active1 is not None:
        ok &= np.asarray(active1, bool)
    d2 = ((x1 - x0) ** 2).sum(axis=1) / diameter**2
    return tuple(float(d2[ok & (spc == s)].mean()) if np.any(ok & (spc == s)) else float("nan") for s in (0, 1))


def structure_series(snaps: dict, diameter: float, box=None, cutoff="auto") -> dict:
    """psi6, defects and per-species MSD (from the first snapshot) for every snapshot and replica
    of a run's snapshots.npz arrays. Arrays are (R, T); entries a replica cannot give are nan."""
    pos, spc = snaps["position"], snaps["species"]
    active = snaps.get("active")
    n_t, n_rep = pos.shape[:2]
    keys = ("psi6_local", "psi6_global", "defect_fraction", "mean_coordination", "msd_light", "msd_dark")
    out = {k: np.full((n_rep, n_t), np.nan) for k in keys}
    for r in range(n_rep):
        for i in range(n_t):
            a = (spc[i, r] >= 0) if active is None else (np.asarray(active[i, r], bool) & (spc[i, r] >= 0))
            try:
                st = structure(pos[i, r][a], diameter, box=box, cutoff=cutoff)
            except ValueError:
                continue
            for k in keys[:4]:
                out[k][r, i] = getattr(st, k)
            out["msd_light"][r, i], out["msd_dark"][r, i] = msd(
                pos[0, r], pos[i, r], spc[0, r], diameter,
                None if active is None else active[0, r], None if active is None else active[i, r])
    out["times"] = np.asarray(snaps["time"], float)
    out["cutoff"] = cutoff
    return out


__all__ = ["AUTO_CUTOFF", "Structure", "msd", "neighbour_cutoff", "psi6", "structure", "structure_series"]
