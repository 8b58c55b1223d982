"""Escape anatomy: excursions out of the wall layer, how far they reach, and who crosses.

The engine counts (MODEL.md section 13, ``Simulation.anatomy()``): per replica and species, the
finished excursions out of the dense layer at the left wall binned by the largest x they reached
(the last bin: excursions that crossed the crest), and the sphere-seconds spent in play. From
those this module derives, per species:

- the excursion rate ``f`` = excursions / sphere-seconds in play [1/s];
- the crossing probability per excursion ``P`` = crossings / excursions;
- the tail length ``lambda`` of the reach distribution [m]: the maximum-likelihood length of an
  exponential tail beyond ``tail_start``, with crossings as right-censored at the crest;

and, between the species, ``kappa = ln P_dark / ln P_light``. For thermally activated escape
over a barrier that decelerates the climbers at ``a_i`` one expects ``P_i = exp(-B a_i)`` and so
``kappa = a_dark / a_light`` (the "climb ratio", :func:`climb_ratio`); a deterministic energy
ceiling (a lone sphere bouncing off the bare wall) gives kappa well above it. :func:`regime`
names the case. Uncertainty: bootstrap over replicas (seeds) when there are at least three, else
a binomial bootstrap of the crossings.

numpy only; works on run folders (``anatomy.npz``), sweep batches and synthetic data alike.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from ..runfolder import jsonable

#: MODEL.md section 13: regimes of escape.
REGIMES = ("thermal", "ceiling", "undetermined")
#: fewest light crossings for which kappa is judged at all
MIN_CROSSINGS = 3
#: kappa must exceed the climb ratio by this much (at its 16th percentile) to be "ceiling"
CEILING_MARGIN = 0.1


@dataclass
class SpeciesAnatomy:
    """One species' excursion statistics (SI units; lengths also in sphere diameters)."""

    excursions: int  #: finished excursions (crossings included)
    crossings: int  #: excursions that passed the crest
    exposure: float  #: sphere-seconds in play [s]
    rate: float  #: f, excursions per sphere-second [1/s] (nan without exposure)
    probability: float  #: P, crossings per excursion (nan without excursions)
    tail_length: float  #: lambda [m] (nan when the tail holds fewer than 5 excursions)
    tail_length_d: float  #: lambda in sphere diameters
    tail_events: int  #: excursions beyond tail_start used for lambda


@dataclass
class EscapeAnatomy:
    """Anatomy of one set of replicas (a run's replica group or a sweep point).

    Attributes:
        light, dark: :class:`SpeciesAnatomy` of each species (summed over the replicas).
        kappa: ln P_dark / ln P_light (nan when undefined: a species with P = 0 or 1).
        kappa_low, kappa_high: 16th and 84th percentiles of the bootstrap.
        kappa_method: "replicas", "binomial" or "none".
        climb_ratio: a_dark / a_light, kappa for thermal escape (nan when not given).
        regime: one of :data:`REGIMES`.
        tail_start: x beyond which lambda is fitted [m]; diameter: d [m].
        per_replica: per replica, (light, dark) :class:`SpeciesAnatomy` as dicts.
    """

    light: SpeciesAnatomy
    dark: SpeciesAnatomy
    kappa: float
    kappa_low: float
    kappa_high: float
    kappa_method: str
    climb_ratio: float
    regime: str
    tail_start: float
    diameter: float
    replicas: int
    per_replica: list = field(default_factory=list)

    def to_dict(self) -> dict:
        """Plain JSON-able dict (nan as None)."""
        return jsonable(asdict(self))

    def plot(self, hist, bin_width: float, ax=None):
        """Reach distributions of both species (survival function, log scale); returns the axes."""
        from .plots import plot_reach

        return plot_reach(hist, bin_width, self, ax=ax)


def climb_ratio(params) -> float:
    """a_dark / a_light: the ratio of the decelerations of rolling climbers on the left slope,
    ``(5/7) g sin(theta) + c mu_r g`` with c = 1 ("deceleration" convention) or 5/7 ("force")
    (MODEL.md sections 3.3 and 13). ``params`` is a :class:`taichi_seg.params.Params`."""
    tan = params.left_slope
    sin = tan / math.sqrt(1.0 + tan * tan)
    c = 1.0 if params.substrate.rolling_friction == "deceleration" else 5.0 / 7.0
    a = [5.0 / 7.0 * sin + c * sp.mu_r for sp in params.species]
    return a[1] / a[0] if a[0] > 0 else float("nan")


def _tail(hist: np.ndarray, bin_width: float, crest_x: float, tail_start: float) -> tuple[float, int]:
    """ML length of an exponential tail beyond tail_start from a reach histogram (last bin =
    censored at the crest); (lambda [m], number of excursions beyond tail_start)."""
    nb = len(hist)
    centres = (np.arange(nb - 1) + 0.5) * bin_width
    keep = centres >= tail_start
    n_unc = int(hist[:-1][keep].sum())
    n_cens = int(hist[-1])
    total = float(np.sum(hist[:-1][keep] * (centres[keep] - tail_start))) + n_cens * max(crest_x - tail_start, 0.0)
    n = n_unc + n_cens
    if n < 5 or n_unc == 0:
        return float("nan"), n
    return total / n_unc, n


def _species(hist, exposure, bin_width, crest_x, tail_start, d) -> SpeciesAnatomy:
    hist = np.asarray(hist, dtype=np.int64)
    exc = int(hist.sum())
    cross = int(hist[-1])
    lam, n_tail = _tail(hist, bin_width, crest_x, tail_start)
    return SpeciesAnatomy(
        excursions=exc, crossings=cross, exposure=float(exposure),
        rate=exc / exposure if exposure > 0 else float("nan"),
        probability=cross / exc if exc > 0 else float("nan"),
        tail_length=lam, tail_length_d=lam / d, tail_events=n_tail)


def kappa_of(p_light: float, p_dark: float) -> float:
    """ln P_dark / ln P_light, nan where undefined (P = 0, P = 1 or missing)."""
    if not (0 < p_light < 1 and 0 < p_dark < 1):
        return float("nan")
    return math.log(p_dark) / math.log(p_light)


#: the fitted tail starts at this quantile of the pooled reaches (MODEL.md section 13)
TAIL_QUANTILE = 0.9


def default_tail_start(hist, bin_width: float, edge_x0: float, diameter: float) -> float:
    """Where the fitted tail starts: the :data:`TAIL_QUANTILE` quantile of the pooled reaches of
    both species, at least one diameter beyond the layer edge of an empty layer (MODEL.md
    section 13). Near the layer the reach distribution falls faster (jiggles at the layer's
    surface); the far tail, from the last tenth of the excursions on, is the one that crosses."""
    pooled = np.asarray(hist).reshape(-1, np.shape(hist)[-1]).sum(axis=0)[:-1]
    floor = edge_x0 + diameter
    if pooled.sum() == 0:
        return floor
    cdf = np.cumsum(pooled) / pooled.sum()
    start = (int(np.searchsorted(cdf, TAIL_QUANTILE)) + 0.5) * bin_width
    return max(start, floor)


def compute(record: dict, replicas=None, climb: float = float("nan"), tail_start: float | None = None,
            n_boot: int = 400, seed: int = 0, diameter: float | None = None) -> EscapeAnatomy:
    """:class:`EscapeAnatomy` of ``record`` (the dict of ``Simulation.anatomy()`` or of
    ``anatomy.npz``), summed over ``replicas`` (indices; default all).

    Args:
        climb: the climb ratio a_d / a_l (:func:`climb_ratio`) for :func:`regime`.
        tail_start: x where the tail fit starts [m]; default :func:`default_tail_start` (the pooled 90th percentile).
        n_boot: bootstrap draws for kappa's interval; seed: their generator's seed.
        diameter: d [m] for lengths in diameters (default: 4 bin widths, the engine's bins).
    """
    hist = np.asarray(record["reach_hist"], dtype=np.int64)
    exposure = np.asarray(record["exposure"], dtype=np.float64)
    bw = float(record["bin_width"])
    crest = float(record["crest_x"])
    d = float(diameter) if diameter else 4.0 * bw
    idx = list(range(hist.shape[0])) if replicas is None else [int(r) for r in replicas]
    h, e = hist[idx], exposure[idx]
    ts = default_tail_start(h, bw, float(record["edge_x0"]), d) if tail_start is None else float(tail_start)
    light = _species(h[:, 0].sum(axis=0), e[:, 0].sum(), bw, crest, ts, d)
    dark = _species(h[:, 1].sum(axis=0), e[:, 1].sum(), bw, crest, ts, d)
    kappa = kappa_of(light.probability, dark.probability)
    lo, hi, method = _bootstrap(h, n_boot, seed)
    reg = regime(kappa, lo, light.crossings, climb)
    per = [[asdict(_species(h[k, s], e[k, s], bw, crest, ts, d)) for s in (0, 1)] for k in range(len(idx))]
    return EscapeAnatomy(light, dark, kappa, lo, hi, method, climb, reg, ts, d, len(idx), per)


def _bootstrap(h: np.ndarray, n_boot: int, seed: int) -> tuple[float, float, str]:
    """16th/84th percentiles of kappa: resampling replicas (>= 3) or binomial crossings."""
    rng = np.random.default_rng(seed)
    R = h.shape[0]
    exc = h.sum(axis=2)  # (R, 2)
    cross = h[:, :, -1]
    draws = []
    if R >= 3:
        method = "replicas"
        for _ in range(n_boot):
            pick = rng.integers(0, R, R)
            n, c = exc[pick].sum(axis=0), cross[pick].sum(axis=0)
            if n.min() > 0:
                draws.append(kappa_of(c[0] / n[0], c[1] / n[1]))
    else:
        method = "binomial"
        n, c = exc.sum(axis=0), cross.sum(axis=0)
        if n.min() > 0:
            p = c / n
            for _ in range(n_boot):
                cb = rng.binomial(n, p)
                draws.append(kappa_of(cb[0] / n[0], cb[1] / n[1]))
    draws = np.asarray([k for k in draws if math.isfinite(k)])
    if len(draws) < max(10, n_boot // 4):
        return float("nan"), float("nan"), "none"
    return float(np.percentile(draws, 16)), float(np.percentile(draws, 84)), method


def regime(kappa: float, kappa_low: float, light_crossings: int, climb: float) -> str:
    """"ceiling" when kappa (at its 16th percentile) exceeds the climb ratio by
    :data:`CEILING_MARGIN`, "thermal" when it does not, "undetermined" with fewer than
    :data:`MIN_CROSSINGS` light crossings, an undefined kappa or no climb ratio."""
    if light_crossings < MIN_CROSSINGS or not math.isfinite(kappa) or not math.isfinite(climb):
        return "undetermined"
    low = kappa_low if math.isfinite(kappa_low) else kappa
    return "ceiling" if low > climb + CEILING_MARGIN else "thermal"


def synthetic_record(n_excursions, tail_length, edge: float, crest_x: float, bin_width: float,
                     exposure, seed: int = 0) -> dict:
    """A record with exponential reaches beyond ``edge`` (for tests and demonstrations).

    ``n_excursions``, ``tail_length`` [m] and ``exposure`` [s] are (R, 2) arrays; an excursion
    crosses when its reach passes ``crest_x``, so P = exp(-(crest_x - edge) / tail_length).
    """
    rng = np.random.default_rng(seed)
    n = np.atleast_2d(np.asarray(n_excursions, dtype=np.int64))
    lam = np.broadcast_to(np.asarray(tail_length, dtype=float), n.shape)
    expo = np.broadcast_to(np.asarray(exposure, dtype=float), n.shape)
    nb = int(crest_x / bin_width) + 2
    hist = np.zeros(n.shape + (nb,), dtype=np.int64)
    for r in range(n.shape[0]):
        for s in (0, 1):
            reach = edge + rng.exponential(lam[r, s], int(n[r, s]))
            crossed = reach > crest_x
            b = np.minimum((reach[~crossed] / bin_width).astype(int), nb - 2)
            np.add.at(hist[r, s], b, 1)
            hist[r, s, -1] = int(crossed.sum())
    return {"reach_hist": hist, "exposure": np.array(expo), "bin_width": bin_width, "crest_x": crest_x,
            "edge_x0": edge, "edge_dx": 0.0}


__all__ = ["CEILING_MARGIN", "TAIL_QUANTILE", "EscapeAnatomy", "MIN_CROSSINGS", "REGIMES", "SpeciesAnatomy",
           "climb_ratio",
           "compute", "default_tail_start", "kappa_of", "regime", "synthetic_record"]
