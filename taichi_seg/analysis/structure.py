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
- **msd**: mean squared displacement per species between two snapshots [d^2], spheres active in both;
  **relative msd** the same after removing the replica's mean translation (the whole pack shifting,
  which mixes nothing; a rotation or a block moving on its own still counts).
- **bonds kept**: the share of the first snapshot's neighbour pairs (closer than its cutoff) that are
  still closer than that distance later. A crystal that only vibrates keeps ~all of them; a sphere
  changes neighbours, and colours mix, only where bonds break.
- **light fraction along x**: the share of light spheres in slabs across the plate (C1 starts with
  dark on the left, light on the right, so this is the interface's profile; 0.5 everywhere is mixed),
  and the **interface**: a Gaussian-smoothed step between two free levels fitted to that profile,
  its width sigma [d] with a state saying when there is no width to give (a step sharper than half
  a slab, or no step left), and the levels (the other colour spread deep into each half).

Only "centre" spheres (further than ``margin`` from every side of the box) enter psi6 and the
defect fraction: the walls cut the neighbour shell.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import NamedTuple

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


def _both(species, active0, active1) -> np.ndarray:
    ok = np.asarray(species).astype(int) >= 0
    for a in (active0, active1):
        if a is not None:
            ok &= np.asarray(a, bool)
    return ok


def msd(position0: np.ndarray, position1: np.ndarray, species: np.ndarray, diameter: float,
        active0=None, active1=None) -> tuple[float, float]:
    """Mean squared displacement [d^2] of (light, dark) spheres between two snapshots of one replica
    (plate frame; C1 has walls on every side, so no unwrapping). nan for a species with no sphere."""
    x0, x1 = np.asarray(position0, float), np.asarray(position1, float)
    spc = np.asarray(species).astype(int)
    ok = _both(spc, active0, active1)
    d2 = ((x1 - x0) ** 2).sum(axis=1) / diameter**2
    return tuple(float(d2[ok & (spc == s)].mean()) if np.any(ok & (spc == s)) else float("nan") for s in (0, 1))


def relative_msd(position0: np.ndarray, position1: np.ndarray, species: np.ndarray, diameter: float,
                 active0=None, active1=None) -> tuple[float, float]:
    """:func:`msd` of (light, dark) after removing the mean displacement of every sphere active in
    both snapshots (the pack's collective shift) [d^2]."""
    x0, x1 = np.asarray(position0, float), np.asarray(position1, float)
    ok = _both(species, active0, active1)
    if not ok.any():
        return float("nan"), float("nan")
    shift = (x1[ok] - x0[ok]).mean(axis=0)
    return msd(x0 + shift, x1, species, diameter, active0, active1)


def bonds_kept(position0: np.ndarray, position1: np.ndarray, diameter: float, cutoff="auto",
               species=None, active0=None, active1=None) -> float:
    """Share of the neighbour pairs of ``position0`` (closer than its cutoff, :func:`neighbour_cutoff`)
    still closer than the same distance in ``position1``; spheres active in both only. nan: no pair."""
    x0, x1 = np.asarray(position0, float), np.asarray(position1, float)
    ok = _both(np.zeros(len(x0), int) if species is None else species, active0, active1)
    x0, x1 = x0[ok], x1[ok]
    if len(x0) < 2:
        return float("nan")
    tree = cKDTree(x0)
    rc = neighbour_cutoff(x0, cutoff, diameter, tree)
    pairs = tree.query_pairs(rc, output_type="ndarray")
    if not len(pairs):
        return float("nan")
    d1 = np.linalg.norm(x1[pairs[:, 0]] - x1[pairs[:, 1]], axis=1)
    return float(np.mean(d1 < rc))


def light_fraction_x(position: np.ndarray, species: np.ndarray, length: float, n_bins: int = 16,
                     active=None) -> np.ndarray:
    """Share of light (species 0) spheres in ``n_bins`` slabs 0 <= x < ``length``; nan where a slab is
    empty."""
    x = np.asarray(position, float)[:, 0]
    spc = np.asarray(species).astype(int)
    ok = _both(spc, active, None)
    k = np.clip((x[ok] / length * n_bins).astype(int), 0, n_bins - 1)
    total = np.bincount(k, minlength=n_bins).astype(float)
    light = np.bincount(k[spc[ok] == 0], minlength=n_bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, light / total, np.nan)


#: What :func:`interface` found: a fitted width, a step sharper than half a slab, no step left
#: (a profile flat within the plate's width: mixed), or no answer (too few slabs, one colour only).
INTERFACE_STATES = ("fit", "sharp", "flat", "none")


def _slab_step(edges: np.ndarray, x0, sigma):
    """Slab averages of the unit step ``Phi((x - x0) / sigma)`` over the slabs ``edges``; x0 and
    sigma broadcast (the antiderivative of Phi(u) is u Phi(u) + phi(u))."""
    from scipy.special import ndtr

    def g(x):
        u = (x - x0) / sigma
        return sigma * (u * ndtr(u) + np.exp(-0.5 * u * u) / np.sqrt(2.0 * np.pi))

    return (g(edges[1:]) - g(edges[:-1])) / np.diff(edges)


class Interface(NamedTuple):
    """The step in a light-fraction profile (:func:`interface`)."""

    position: float   #: [m] where the step is half-way between its levels (nan when "flat" / "none")
    width: float      #: sigma [d] of the smoothed step (nan unless the state is "fit")
    state: str        #: one of :data:`INTERFACE_STATES`
    left: float       #: light fraction far left of the step (the fitted level; nan when "flat" / "none")
    right: float      #: light fraction far right of the step


def interface(profile: np.ndarray, edges: np.ndarray, diameter: float) -> Interface:
    """The step in a light-fraction profile: its position, width and the levels on either side.

    The model is a Gaussian-smoothed step between two levels, averaged over each slab:
    ``left + (right - left) * (mean over the slab of Phi((x - x0) / sigma))``, levels in [0, 1];
    least squares over a grid of (x0, sigma) with the levels solved exactly at each point, then
    refined. A level away from 0 or 1 is the other colour spread deep into that half (which the width
    does not see). The width is reported only when the state is "fit": "sharp" when sigma is under
    half a slab (not resolved by slabs with counting noise; a segregated start); "flat" when the
    levels differ by under 0.3, sigma is over half the plate, or fewer than 2 occupied slabs lie on
    a side of the step (no step left: mixed); "none" with fewer than 4 slabs holding spheres or one
    colour only."""
    prof, edges = np.asarray(profile, float), np.asarray(edges, float)
    nan = float("nan")
    ok = np.isfinite(prof)
    y = prof[ok]
    if ok.sum() < 4 or not 0.02 < y.mean() < 0.98:
        return Interface(nan, nan, "none", nan, nan)
    x = (edges - edges[0]) / diameter                   # [d] from the left side
    length, slab = x[-1], x[-1] / len(prof)
    x0_grid = np.linspace(0.0, length, 401)[:, None, None]
    s_grid = np.geomspace(0.05 * slab, length, 120)[None, :, None]
    u = _slab_step(x, x0_grid, s_grid)[..., ok]                          # (x0, sigma, slabs)
    v = 1.0 - u
    s11, s12, s22 = (v * v).sum(-1), (v * u).sum(-1), (u * u).sum(-1)
    r1, r2 = (v * y).sum(-1), (u * y).sum(-1)
    det = s11 * s22 - s12 * s12
    with np.errstate(divide="ignore", invalid="ignore"):
        lo = np.clip((r1 * s22 - r2 * s12) / det, 0.0, 1.0)
        hi = np.clip((s11 * r2 - s12 * r1) / det, 0.0, 1.0)
    sse = ((lo[..., None] * v + hi[..., None] * u - y) ** 2).sum(-1)
    sse = np.where(np.abs(det) > 1e-9 * np.maximum(s11 * s22, 1e-300), sse, np.inf)
    ia, ib = np.unravel_index(np.argmin(sse), sse.shape)
    best = np.array([x0_grid[ia, 0, 0], s_grid[0, ib, 0], lo[ia, ib], hi[ia, ib]], float)
    try:
        from scipy.optimize import least_squares

        def resid(p):
            w = _slab_step(x, p[0], p[1])[ok]
            return p[2] + (p[3] - p[2]) * w - y

        res = least_squares(resid, best, bounds=([0.0, 0.05 * slab, 0.0, 0.0], [length, length, 1.0, 1.0]),
                            max_nfev=400)
        if res.success and (res.fun ** 2).sum() <= sse[ia, ib] + 1e-15:
            best = res.x
    except (ValueError, RuntimeError):
        pass                                              # keep the grid's best
    x0, sigma, left, right = (float(b) for b in best)
    mid = 0.5 * (x[1:] + x[:-1])[ok]
    if abs(right - left) < 0.3 or sigma > 0.5 * length or min((mid < x0).sum(), (mid > x0).sum()) < 2:
        return Interface(nan, nan, "flat", nan, nan)
    position = edges[0] + x0 * diameter
    if sigma < 0.5 * slab:                                # under the slab noise's resolution
        return Interface(position, nan, "sharp", left, right)
    return Interface(position, sigma, "fit", left, right)


PROFILE_BINS = 16  #: slabs of the light-fraction profile in structure_series


def structure_series(snaps: dict, diameter: float, box=None, cutoff="auto") -> dict:
    """psi6, defects, per-species MSD (plain and relative) and the bonds kept, each from the first
    snapshot, for every snapshot and replica of a run's snapshots.npz arrays. Arrays are (R, T);
    entries a replica cannot give are nan. With ``box``, also ``light_fraction_x`` (R, T, bins) over
    ``profile_edges`` [m], and the fitted ``interface_position`` [m], ``interface_width`` [d],
    ``interface_state`` (:data:`INTERFACE_STATES`; the width is nan unless "fit") and
    ``interface_levels`` (R, T, 2): the light fraction far left and far right of the step."""
    pos, spc = snaps["position"], snaps["species"]
    active = snaps.get("active")
    n_t, n_rep = pos.shape[:2]
    keys = ("psi6_local", "psi6_global", "defect_fraction", "mean_coordination", "msd_light", "msd_dark",
            "msd_relative_light", "msd_relative_dark", "bonds_kept")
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
            a0, a1 = (None, None) if active is None else (active[0, r], active[i, r])
            out["msd_light"][r, i], out["msd_dark"][r, i] = msd(pos[0, r], pos[i, r], spc[0, r], diameter, a0, a1)
            out["msd_relative_light"][r, i], out["msd_relative_dark"][r, i] = relative_msd(
                pos[0, r], pos[i, r], spc[0, r], diameter, a0, a1)
            out["bonds_kept"][r, i] = bonds_kept(pos[0, r], pos[i, r], diameter, cutoff, spc[0, r], a0, a1)
    if box is not None:
        out["light_fraction_x"] = np.array([[light_fraction_x(pos[i, r], spc[i, r], float(box[0]), PROFILE_BINS,
                                                               None if active is None else active[i, r])
                                             for i in range(n_t)] for r in range(n_rep)])
        out["profile_edges"] = np.linspace(0.0, float(box[0]), PROFILE_BINS + 1)
        fits = [[interface(out["light_fraction_x"][r, i], out["profile_edges"], diameter) for i in range(n_t)]
                for r in range(n_rep)]
        out["interface_position"] = np.array([[f.position for f in row] for row in fits])
        out["interface_width"] = np.array([[f.width for f in row] for row in fits])
        out["interface_state"] = [[f.state for f in row] for row in fits]
        out["interface_levels"] = np.array([[(f.left, f.right) for f in row] for row in fits])
    out["times"] = np.asarray(snaps["time"], float)
    out["cutoff"] = cutoff
    return out


__all__ = ["AUTO_CUTOFF", "INTERFACE_STATES", "PROFILE_BINS", "Interface", "Structure", "bonds_kept", "interface",
           "light_fraction_x", "msd", "neighbour_cutoff", "psi6", "relative_msd", "structure", "structure_series"]
