"""Neighbour-colour statistics: is a two-species packing randomly mixed (EPL, C1 protocol)?

For every sphere ("centre") take its k nearest neighbours (k = 6 in the paper) and count n, how
many of them share the centre's species. If colours were assigned at random, regardless of place,
n would follow a binomial law, P(n) = C(k, n) p^n (1 - p)^(k - n), with p the fraction of the
centre's species (p = 1/2 gives the paper's (1/2)^k k!/(n!(k-n)!)). A segregated packing has too
many large n, an anti-segregated one too many small n.

Walls. A centre close to a wall has part of its k-neighbour disc cut off, so its neighbours lie on
one side and further away; near a wall that one species prefers this biases n. We therefore use
as centres only spheres whose distance to every side of the box exceeds ``wall_margin``, and
still count every sphere as a possible neighbour. With ``wall_margin="auto"`` the margin is the
median distance from a sphere to its k-th nearest neighbour (about 1.1 d for a dense layer), so a
centre's neighbour disc fits inside the box. Without ``box`` the bounding box of the spheres is
used.

Tests. ``statistic`` / ``p_value`` are Pearson's chi-square of the observed counts against the
binomial, summed over the two species (bins pooled from the tails until each expected count is at
least 5; degrees of freedom = pooled bins - 1 per species). That p-value treats the centres as
independent draws; neighbouring centres share neighbours, so it is approximate: on a dense random
packing of 2000 spheres its null mean is about 1.2 x dof, and at the nominal 5 % level it rejects
about 11 % of random colourings (measured, 300 colourings). The colour-shuffle
control of the paper (reassign species at random, recompute, compare) is exact for the question
"is this colouring distinguishable from a random one on the same positions?":
:meth:`NeighbourStats.shuffle_test` permutes the species labels, keeps the geometry and compares
the chi-square statistic with its permutation distribution (5 % of random colourings at the 5 %
level, measured); decisions (the report's verdicts) use it.

Positions are in metres (any unit works as long as ``box`` and ``wall_margin`` use the same one).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats as _stats
from scipy.spatial import cKDTree

#: Row labels of :attr:`NeighbourStats.histogram` and friends: species 0, species 1, all centres.
ROWS = ("light", "dark", "all")

#: Minimum expected count per bin of the chi-square test (bins are pooled until they reach it).
MIN_EXPECTED = 5.0


def binomial_reference(k: int, fraction: float) -> np.ndarray:
    """P(n), n = 0..k, of n same-species neighbours among k for a random colouring.

    ``fraction`` is the probability that a neighbour has the centre's species (the fraction of
    that species); ``fraction = 0.5`` gives (1/2)^k C(k, n). Returns (k + 1,) float.
    """
    return _stats.binom.pmf(np.arange(k + 1), k, fraction)


def pooled_chi_square(observed: np.ndarray, expected: np.ndarray,
                      min_expected: float = MIN_EXPECTED) -> tuple[float, int]:
    """Pearson chi-square of ``observed`` against ``expected`` counts, tails pooled.

    Neighbouring bins are merged until every expected count is >= ``min_expected`` (all into
    one bin if the total is below it). Returns (statistic, degrees of freedom); the
    degrees of freedom are (number of pooled bins - 1), zero when nothing can be tested.
    """
    observed = np.asarray(observed, float)
    expected = np.asarray(expected, float)
    edges = _pooled_edges(expected, min_expected)
    obs = np.add.reduceat(observed, edges)
    exp = np.add.reduceat(expected, edges)
    keep = exp > 0  # only an all-zero reference leaves an empty bin
    obs, exp = obs[keep], exp[keep]
    return float(np.sum((obs - exp) ** 2 / exp)), max(len(exp) - 1, 0)


def _pooled_edges(expected: np.ndarray, min_expected: float) -> np.ndarray:
    """Start indices (for ``np.add.reduceat``) of bins merged left to right until each holds
    ``min_expected``; a short last bin joins the one before. For a unimodal reference (the
    binomial) this pools exactly the two tails."""
    starts, acc = [0], 0.0
    for i, e in enumerate(expected):
        if acc >= min_expected:
            starts.append(i)
            acc = 0.0
        acc += e
    if acc < min_expected and len(starts) > 1:
        starts.pop()
    return np.array(starts, dtype=int)


@dataclass(frozen=True)
class ShuffleResult:
    """Colour-shuffle (permutation) test of one colouring.

    Attributes:
        statistic: chi-square statistic of the observed colouring.
        null: (n_perm,) chi-square statistics of the shuffled colourings.
        p_value: (1 + #{null >= statistic}) / (n_perm + 1): small means "not a random colouring".
        mixing_index: observed mixing index.
        null_mixing_index: (n_perm,) mixing indices of the shuffled colourings.
    """

    statistic: float
    null: np.ndarray
    p_value: float
    mixing_index: float
    null_mixing_index: np.ndarray

    def to_dict(self) -> dict:
        return {
            "statistic": self.statistic, "p_value": self.p_value, "n_perm": int(len(self.null)),
            "null_mean": float(np.mean(self.null)), "mixing_index": self.mixing_index,
            "null_mixing_index_mean": float(np.mean(self.null_mixing_index)),
            "null_mixing_index_std": float(np.std(self.null_mixing_index)),
        }


class NeighbourStats:
    """Histogram of same-species neighbours among the k nearest, against the binomial.

    Usage (freud style)::

        ns = NeighbourStats(k=6).compute(position, species, box=(L, W))
        ns.histogram, ns.binomial, ns.p_value, ns.mixing_index
        ns.shuffle_test(n_perm=200, seed=0).p_value

    Args:
        k: number of nearest neighbours per centre.
        wall_margin: [m] a centre must be further than this from every side of the box; ``"auto"`` (the
            median k-th-neighbour distance), or a number (0 uses every sphere as a centre).
    """

    def __init__(self, k: int = 6, wall_margin: float | str = "auto"):
        if int(k) < 1:
            raise ValueError(f"k must be >= 1, got {k}")
        if not (wall_margin == "auto" or float(wall_margin) >= 0):
            raise ValueError(f"wall_margin must be 'auto' or >= 0, got {wall_margin!r}")
        self.k = int(k)
        self.wall_margin = wall_margin
        self._computed = False

    # ---- computation ------------------------------------------------------------------------
    def compute(self, position, species=None, box=None, replica: int = 0) -> "NeighbourStats":
        """Find neighbours and count colours; returns ``self``.

        Args:
            position: (N, 2) float [m] sphere centres, or a :class:`~taichi_seg.snapshot.Snapshot`
                (then replica ``replica`` is used and inactive spheres are left out).
            species: (N,) int, 0 light, 1 dark; entries -1 (empty slots) are ignored.
            box: (L, W) [m], the plate spans 0 <= x <= L, 0 <= y <= W; None: bounding box of
                the spheres.
        """
        if hasattr(position, "position") and hasattr(position, "species"):
            snap = position
            species = np.where(snap.active[replica], snap.species[replica], -1)
            position = snap.position[replica]
        if species is None:
            raise ValueError("species is required with a position array")
        position = np.asarray(position, float)
        species = np.asarray(species).astype(int)
        if position.ndim != 2 or position.shape[1] != 2 or species.shape != position.shape[:1]:
            raise ValueError(f"expected position (N, 2) and species (N,), got {position.shape} "
                             f"and {species.shape}")
        valid = species >= 0
        pos, spc = position[valid], species[valid]
        if len(pos) < self.k + 1:
            raise ValueError(f"need more than k = {self.k} spheres, got {len(pos)}")
        if np.any((spc != 0) & (spc != 1)):
            raise ValueError("species must be 0, 1 or -1")

        distance, index = cKDTree(pos).query(pos, k=self.k + 1)
        # column 0 is the sphere itself (distance 0) unless two centres coincide; drop self
        # explicitly so coincident spheres do not count themselves.
        self_col = index == np.arange(len(pos))[:, None]
        has_self = self_col.any(axis=1)
        order = np.argsort(self_col, axis=1, kind="stable")  # self moves to the last column
        index = np.take_along_axis(index, order, axis=1)[:, : self.k]
        distance = np.take_along_axis(distance, order, axis=1)[:, : self.k]
        if not has_self.all():  # more than k+1 coincident spheres: cannot happen physically
            raise ValueError("degenerate positions: a sphere is not among its own neighbours")

        if box is None:
            lo, hi = pos.min(axis=0), pos.max(axis=0)
        else:
            lo, hi = np.zeros(2), np.asarray(box, float)[:2]
        margin = float(np.median(distance[:, -1])) if self.wall_margin == "auto" else float(self.wall_margin)
        to_wall = np.minimum(pos - lo, hi - pos).min(axis=1)
        centre = to_wall > margin * (1 + 1e-9)  # strictly: a disc touching the wall is cut
        if not centre.any():
            raise ValueError(f"no sphere is further than wall_margin = {margin:g} from the box sides")

        self._position, self._species = pos, spc
        self._index, self._distance = index, distance
        self._centre = centre
        self._margin = margin
        self._fraction = np.array([np.mean(spc == 0), np.mean(spc == 1)])
        self._counts, self._mean_unlike = self._count(spc)
        self._computed = True
        return self

    def _count(self, spc: np.ndarray) -> tuple[np.ndarray, float]:
        """(3, k+1) counts of same-species neighbours and the mean unlike fraction, colouring ``spc``."""
        c_spc = spc[self._centre]
        same = (spc[self._index[self._centre]] == c_spc[:, None]).sum(axis=1)
        counts = np.zeros((3, self.k + 1), dtype=np.int64)
        for s in (0, 1):
            counts[s] = np.bincount(same[c_spc == s], minlength=self.k + 1)
        counts[2] = counts[0] + counts[1]
        return counts, float(np.mean(1.0 - same / self.k))

    def _require(self) -> None:
        if not self._computed:
            raise RuntimeError("call compute() first")

    # ---- results ----------------------------------------------------------------------------
    @property
    def neighbour_index(self) -> np.ndarray:
        """(M, k) int: indices (into the valid spheres) of each valid sphere's k nearest neighbours."""
        self._require()
        return self._index

    @property
    def neighbour_distance(self) -> np.ndarray:
        """(M, k) float [m]: their distances, ascending."""
        self._require()
        return self._distance

    @property
    def centre_mask(self) -> np.ndarray:
        """(M,) bool over the valid spheres: used as a centre (further than the margin from the walls)."""
        self._require()
        return self._centre

    @property
    def margin(self) -> float:
        """[m] the wall margin actually applied."""
        self._require()
        return self._margin

    @property
    def fraction(self) -> np.ndarray:
        """(2,) fraction of light and dark among all valid spheres (the binomial's p per species)."""
        self._require()
        return self._fraction

    @property
    def counts(self) -> np.ndarray:
        """(3, k+1) int: number of centres with n same-species neighbours; rows :data:`ROWS`."""
        self._require()
        return self._counts

    @property
    def n_centres(self) -> np.ndarray:
        """(3,) int: centres of each species and in all."""
        return self.counts.sum(axis=1)

    @property
    def histogram(self) -> np.ndarray:
        """(3, k+1) float: P(n) per species (rows 0, 1) and pooled (row 2); NaN rows for no centres."""
        c = self.counts.astype(float)
        tot = c.sum(axis=1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(tot > 0, c / tot, np.nan)

    @property
    def binomial(self) -> np.ndarray:
        """(3, k+1) float: the binomial reference per species (p = its fraction) and pooled.

        The pooled row is the mixture of the two species' binomials weighted by their numbers of
        centres; for a 50/50 mix every row is (1/2)^k C(k, n).
        """
        n_c = self.n_centres
        rows = [binomial_reference(self.k, self.fraction[s]) for s in (0, 1)]
        w = n_c[:2] / max(n_c[2], 1)
        rows.append(w[0] * rows[0] + w[1] * rows[1])
        return np.array(rows)

    def _chi_square(self, counts: np.ndarray) -> tuple[float, int]:
        stat, dof = 0.0, 0
        ref = self.binomial
        for s in (0, 1):
            m = counts[s].sum()
            if m == 0:
                continue
            st, d = pooled_chi_square(counts[s], m * ref[s])
            stat, dof = stat + st, dof + d
        return stat, dof

    @property
    def statistic(self) -> float:
        """Pearson chi-square of both species' counts against their binomials (pooled tails)."""
        return self._chi_square(self.counts)[0]

    @property
    def dof(self) -> int:
        """Degrees of freedom of :attr:`statistic` (0: nothing to test, e.g. a single species)."""
        return self._chi_square(self.counts)[1]

    @property
    def p_value(self) -> float:
        """Chi-square p-value of :attr:`statistic` (NaN when ``dof`` is 0); approximate, see module doc."""
        stat, dof = self._chi_square(self.counts)
        if dof == 0:
            return float("nan")
        return float(_stats.chi2.sf(stat, dof))

    @property
    def unlike_fraction(self) -> float:
        """Mean over centres of (k - n) / k, the fraction of neighbours of the other species."""
        self._require()
        return self._mean_unlike

    @property
    def random_unlike_fraction(self) -> float:
        """Expected :attr:`unlike_fraction` for a random colouring: sum_s w_s (1 - p_s)."""
        n_c = self.n_centres
        w = n_c[:2] / max(n_c[2], 1)
        return float(w[0] * (1 - self.fraction[0]) + w[1] * (1 - self.fraction[1]))

    @property
    def mixing_index(self) -> float:
        """unlike_fraction / random_unlike_fraction: 1 random, 0 fully segregated, > 1 alternating.

        NaN for a single species.
        """
        ref = self.random_unlike_fraction
        return self.unlike_fraction / ref if ref > 0 else float("nan")

    def shuffle_test(self, n_perm: int = 200, seed: int = 0) -> ShuffleResult:
        """Permutation test: shuffle the species over all valid spheres, keep the positions.

        The p-value is the fraction of shuffled colourings whose chi-square is at least the
        observed one (with the +1 correction, so it is never 0): small p means the colouring is
        distinguishable from a random one. Deterministic for a given ``seed``.
        """
        self._require()
        rng = np.random.default_rng(seed)
        obs = self.statistic
        null = np.empty(n_perm)
        null_mix = np.empty(n_perm)
        ref = self.random_unlike_fraction
        for i in range(n_perm):
            counts, unlike = self._count(rng.permutation(self._species))
            null[i] = self._chi_square(counts)[0]
            null_mix[i] = unlike / ref if ref > 0 else np.nan
        p = (1 + np.count_nonzero(null >= obs * (1 - 1e-12))) / (n_perm + 1)
        return ShuffleResult(statistic=obs, null=null, p_value=float(p),
                             mixing_index=self.mixing_index, null_mixing_index=null_mix)

    def to_dict(self) -> dict:
        """Plain-JSON summary (lists and floats)."""
        return {
            "k": self.k, "wall_margin": self.margin, "n_centres": self.n_centres.tolist(),
            "fraction": self.fraction.tolist(), "counts": self.counts.tolist(),
            "histogram": self.histogram.tolist(), "binomial": self.binomial.tolist(),
            "statistic": self.statistic, "dof": self.dof, "p_value": self.p_value,
            "mixing_index": self.mixing_index,
        }

    def plot(self, ax=None, row: int = 2):
        """P(n) of row ``row`` (0 light, 1 dark, 2 all) against the binomial; returns the Axes."""
        from .plots import plot_neighbour_histogram

        return plot_neighbour_histogram(self, ax=ax, row=row)
