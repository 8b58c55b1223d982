"""Per-point results of a sweep and the questions the paper left open (numpy/scipy only).

:func:`summarize_point` turns the counts of one parameter point (S seeds) into a row of
``sweep.csv``: fitted b, c of the EPL's escape model for the light species (fit to the seed mean,
with its standard errors, and the spread of per-seed fits), final fractions left of the crest, and
the segregation index S = N_d/N_d0 - N_l/N_l0 at the end with its spread over seeds.

:func:`gamma_windows` and :func:`mu_r_thresholds` answer, from a table of rows: in which Gamma
window does S exceed 0.5, and what is the smallest rough/smooth ratio of mu_r that still gives
S > 0.5. Both interpolate linearly between grid values, and their uncertainty is the shift of the
crossing when S is moved by one standard error of its seed mean (S_mean +- S_sem).
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np

from ..analysis.escape import fit_ensemble
from ..params import GRAVITY

#: Segregation is S = N_d/N_d0 - N_l/N_l0 > SEGREGATED at the end (MODEL.md section 10, Fig. 5).
SEGREGATED = 0.5

#: Keys that set Gamma (and so are not "other" parameters of a Gamma scan).
GAMMA_KEYS = ("drive.amplitude", "drive.gamma", "drive.frequency")
MU_R_KEYS = ("species.smooth.mu_r", "species.rough.mu_r")


def _mean_std_sem(v) -> tuple[float, float, float]:
    v = np.asarray(v, float)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return math.nan, math.nan, math.nan
    if len(v) == 1:
        return float(v[0]), 0.0, math.nan
    s = float(v.std(ddof=1))
    return float(v.mean()), s, s / math.sqrt(len(v))


def summarize_point(time, n_left, n0, params, anatomy: Mapping | None = None) -> dict[str, Any]:
    """One row of sweep.csv.

    Args:
        time: (T,) [s] sample times.
        n_left: (S, 2, T) spheres left of the crest per seed, species 0 (light) and 1 (dark).
        n0: (S, 2) initial counts per seed and species.
        params: the point's Params (for Gamma and mu_r).
        anatomy: the engine's escape anatomy of the point's seeds (MODEL.md section 13: a dict with
            ``reach_hist`` (S, 2, B), ``exposure`` (S, 2) and the bin scalars), or None.
    """
    t = np.asarray(time, float)
    n_left = np.asarray(n_left, float)
    n0 = np.asarray(n0, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = n_left[:, :, -1] / n0  # (S, 2)
    fl, fd = frac[:, 0], frac[:, 1]
    seg = fd - fl
    row: dict[str, Any] = {
        "gamma": params.drive.gamma,
        "mu_r_ratio": params.rough.mu_r / params.smooth.mu_r if params.smooth.mu_r > 0 else math.inf,
        "seeds": int(n_left.shape[0]), "end_time": float(t[-1]),
        "n0_light": float(n0[:, 0].mean()), "n0_dark": float(n0[:, 1].mean()),
    }
    for name, v in (("light_end", fl), ("dark_end", fd), ("S", seg)):
        m, s, e = _mean_std_sem(v)
        row[f"{name}_mean"], row[f"{name}_std"], row[f"{name}_sem"] = m, s, e
    fit = None
    # a curve along which (on average) not one light sphere left has no escape rate to fit
    escaped = float(np.mean(n_left[:, 0, 0] - n_left[:, 0, -1])) if n_left.size else 0.0
    if n0[:, 0].min() > 0 and len(t) >= 3 and escaped >= 1.0:
        ens = fit_ensemble(t, n_left[:, 0, :])
        fit = ens.fit
        row["b_seed_std"] = ens.b_spread[1]
        row["c_seed_std"] = ens.c_spread[1]
    for k in ("b", "b_err", "c", "c_err"):
        row[k] = float(getattr(fit, k)) if fit is not None else math.nan
    row.setdefault("b_seed_std", math.nan)
    row.setdefault("c_seed_std", math.nan)
    row.update(anatomy_columns(anatomy, params))
    return row


def anatomy_columns(anatomy: Mapping | None, params) -> dict[str, Any]:
    """The escape-anatomy columns of sweep.csv (MODEL.md section 13); nan / "" without data."""
    keys = ("f_light", "f_dark", "P_light", "P_dark", "lambda_light_d", "lambda_dark_d", "kappa",
            "kappa_low", "kappa_high")
    if anatomy is None:
        return {**{k: math.nan for k in keys}, "regime": ""}
    from ..analysis.anatomy import climb_ratio, compute

    res = compute(anatomy, climb=climb_ratio(params), diameter=params.spheres.diameter)
    return {"f_light": res.light.rate, "f_dark": res.dark.rate, "P_light": res.light.probability,
            "P_dark": res.dark.probability, "lambda_light_d": res.light.tail_length_d,
            "lambda_dark_d": res.dark.tail_length_d, "kappa": res.kappa, "kappa_low": res.kappa_low,
            "kappa_high": res.kappa_high, "regime": res.regime}


def crossings(x, y, y_sem, level: float = SEGREGATED) -> dict[str, Any]:
    """Where y(x) > level, x ascending, with the crossings interpolated linearly.

    Returns ``{"inside": [x...], "lo", "hi"}`` (the first and last crossing of ``level`` around
    the region where y > level; ``None`` where the region reaches the end of the grid) and the
    same for y + sem ("lo_min"/"hi_max", the widest window) and y - sem ("lo_max"/"hi_min", the
    narrowest); ``None`` throughout when y never exceeds ``level``.
    """
    order = np.argsort(x)
    x, y = np.asarray(x, float)[order], np.asarray(y, float)[order]
    sem = np.nan_to_num(np.asarray(y_sem, float)[order], nan=0.0)

    def window(yy):
        above = yy > level
        if not above.any():
            return None, None, False
        i0, i1 = int(np.flatnonzero(above)[0]), int(np.flatnonzero(above)[-1])
        lo = None if i0 == 0 else float(np.interp(level, [yy[i0 - 1], yy[i0]], [x[i0 - 1], x[i0]]))
        hi = None if i1 == len(x) - 1 else float(np.interp(level, [yy[i1 + 1], yy[i1]], [x[i1 + 1], x[i1]]))
        return lo, hi, True

    lo, hi, found = window(y)
    out = {"inside": [float(v) for v, a in zip(x, y > level) if a], "found": found, "lo": lo, "hi": hi,
           "grid": [float(v) for v in x]}
    out["lo_min"], out["hi_max"], _ = window(y + sem)
    out["lo_max"], out["hi_min"], out["found_narrow"] = window(y - sem)
    return out


def _group_rows(rows: Sequence[Mapping], axis_keys: Sequence[str], exclude: Sequence[str]):
    others = [k for k in axis_keys if k not in exclude]
    groups: dict[tuple, list] = {}
    for r in rows:
        groups.setdefault(tuple((k, r.get(k)) for k in others), []).append(r)
    return groups


def gamma_windows(rows: Sequence[Mapping], axis_keys: Sequence[str]) -> list[dict]:
    """Per combination of the other swept keys, the Gamma window with S > 0.5 (see :func:`crossings`)."""
    out = []
    for other, members in _group_rows(rows, axis_keys, GAMMA_KEYS).items():
        members = [m for m in members if math.isfinite(m.get("S_mean", math.nan))]
        if len({round(m["gamma"], 9) for m in members}) < 2:
            continue
        c = crossings([m["gamma"] for m in members], [m["S_mean"] for m in members],
                      [m["S_sem"] for m in members])
        out.append({"fixed": dict(other), **c})
    return out


def mu_r_thresholds(rows: Sequence[Mapping], axis_keys: Sequence[str]) -> list[dict]:
    """Per combination of the other swept keys (so at fixed mu_k), the smallest ratio
    mu_r(rough)/mu_r(smooth) above which S > 0.5: the first upward crossing of 0.5."""
    out = []
    for other, members in _group_rows(rows, axis_keys, MU_R_KEYS).items():
        members = [m for m in members if math.isfinite(m.get("S_mean", math.nan))]
        if len({round(m["mu_r_ratio"], 9) for m in members}) < 2:
            continue
        c = crossings([m["mu_r_ratio"] for m in members], [m["S_mean"] for m in members],
                      [m["S_sem"] for m in members])
        out.append({"fixed": dict(other), "smallest_ratio": c["lo"], "ratio_range": [c["lo_min"], c["lo_max"]],
                    "segregates_at_smallest_grid_ratio": bool(c["found"] and c["lo"] is None), **c})
    return out


def gamma_of(amplitude: float, frequency: float) -> float:
    """Gamma = A (2 pi f)^2 / g [-]."""
    return amplitude * (2 * math.pi * frequency) ** 2 / GRAVITY


__all__ = ["SEGREGATED", "crossings", "gamma_windows", "mu_r_thresholds", "summarize_point", "gamma_of"]
