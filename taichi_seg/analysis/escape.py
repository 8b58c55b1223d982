"""Escape curves of the C2 protocol: the paper's model dN/dt = -(b - cN) N and its fits.

The EPL (eq. 2) models the number N(t) of light spheres left of the crest by an escape rate that
falls with crowding, a(N) = b - cN, b, c > 0 [b, c in s^-1 with t in s]. Its solution with
N(0) = N0 is

    N(t) = b / (c + ((b - c N0) / N0) e^{bt}),

which decays to 0 (late, like e^{-bt}) when a0 = b - c N0 > 0 and rises to b/c when a0 < 0. The
paper's least-squares values: C2 b = 0.01737, c = 0.0003117; light only b = 0.0288,
c = 0.0002758 (:data:`PAPER`).

Fits are unweighted least squares ("the method of least squares", EPL) with scipy. Internally the
curve is written N = b N0 / (b - a0 + a0 e^{bt}) and fitted for (b, a0), which are both rates of
the same size and so better conditioned than (b, c); c = (b - a0) / N0 and its standard error
follow from the covariance. Standard errors are the usual sqrt(diag(s^2 (J^T J)^-1)) with
s^2 = SSR / (m - p); they treat the samples as independent, which successive counts of one run
are not, so they understate the run-to-run spread: the replica fits
(:func:`fit_ensemble`) give that.

Time origin: the model's t = 0 is t = 0 of the data. With ``n0=None`` the count at t = 0 is used
as N0 when the data have a sample there; otherwise N0 becomes a third fitted parameter.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
from scipy import optimize

#: The paper's fitted values [s^-1] (EPL figs. 3 and 4; t taken in seconds, MODEL.md 10).
PAPER = {
    "c2": {"b": 0.01737, "c": 0.0003117},
    "c2-light": {"b": 0.0288, "c": 0.0002758},
}


def escape_curve(t, b: float, c: float, n0: float) -> np.ndarray:
    """N(t) = b / (c + ((b - c n0)/n0) e^{bt}) [spheres]; t [s], b, c [s^-1].

    Evaluated as b n0 e^{-bt} / (c n0 e^{-bt} + b - c n0), which does not overflow for b t >> 1.
    Returns NaN past a blow-up (a0 < 0, denominator <= 0).
    """
    t = np.asarray(t, float)
    if n0 == 0:
        return np.zeros_like(t)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        if b > 0:
            e = np.exp(-b * t)
            den = c * n0 * e + (b - c * n0)
            out = b * n0 * e / den
        elif b == 0:  # limit b -> 0: dN/dt = c N^2
            den = 1.0 - c * n0 * t
            out = n0 / den
        else:
            den = c + (b - c * n0) / n0 * np.exp(b * t)
            out = b / den
    return np.where(den > 0, out, np.nan)


def _curve_a0(t, b, a0, n0):
    """The same curve in terms of (b, a0 = b - c n0)."""
    return escape_curve(t, b, (b - a0) / n0, n0)


@dataclass(frozen=True)
class EscapeFit:
    """Least-squares fit of N(t) = b / (c + ((b - c N0)/N0) e^{bt}).

    Attributes:
        b, c: [s^-1] fitted constants; b_err, c_err their standard errors (NaN if undetermined).
        n0: [spheres] initial number; n0_err its standard error (0 when taken from the data).
        n0_fitted: whether N0 was a fitted parameter.
        residual: [spheres] root-mean-square of data - model.
        n_points: number of samples used.
        decays: b - c N0 > 0 (the curve decays to zero instead of rising to b/c).
        success: the optimiser converged to finite parameters.
        message: the optimiser's message.
    """

    b: float
    c: float
    b_err: float
    c_err: float
    n0: float
    n0_err: float
    n0_fitted: bool
    residual: float
    n_points: int
    decays: bool
    success: bool = True
    message: str = ""

    @property
    def a0(self) -> float:
        """[s^-1] initial escape rate b - c N0."""
        return self.b - self.c * self.n0

    @property
    def curvature(self) -> float:
        """c N0 / b: 0 for a pure exponential, -> 1 for a strongly delayed start (EPL's "initial curvature")."""
        return self.c * self.n0 / self.b if self.b else float("nan")

    @property
    def half_time(self) -> float:
        """[s] time at which N = N0 / 2 (NaN if the curve does not decay)."""
        if not (self.decays and self.b > 0):
            return float("nan")
        # b/(c + a0/N0 e^{bt}) = N0/2  <=>  e^{bt} = (2b - c N0)/a0
        return float(np.log((2 * self.b - self.c * self.n0) / self.a0) / self.b)

    def predict(self, t) -> np.ndarray:
        """N(t) [spheres] of the fitted curve."""
        return escape_curve(t, self.b, self.c, self.n0)

    def to_dict(self) -> dict:
        d = asdict(self)
        d.update(a0=self.a0, curvature=self.curvature, half_time=self.half_time)
        return d


@dataclass(frozen=True)
class ExponentialFit:
    """Least-squares fit of N(t) = N0 e^{-rate t}.

    Attributes:
        rate, rate_err: [s^-1]; n0, n0_err, n0_fitted: as in :class:`EscapeFit`;
        residual: [spheres] rms of data - model; n_points; success; message.
    """

    rate: float
    rate_err: float
    n0: float
    n0_err: float
    n0_fitted: bool
    residual: float
    n_points: int
    success: bool = True
    message: str = ""

    @property
    def half_time(self) -> float:
        """[s] ln 2 / rate."""
        return float(np.log(2) / self.rate) if self.rate > 0 else float("nan")

    def predict(self, t) -> np.ndarray:
        return self.n0 * np.exp(-self.rate * np.asarray(t, float))

    def to_dict(self) -> dict:
        d = asdict(self)
        d["half_time"] = self.half_time
        return d


def _prepare(t, n, n0):
    """Finite samples sorted by time, and N0 (None: fit it)."""
    t = np.asarray(t, float).ravel()
    n = np.asarray(n, float).ravel()
    if t.shape != n.shape:
        raise ValueError(f"t and n differ in shape: {t.shape} vs {n.shape}")
    ok = np.isfinite(t) & np.isfinite(n)
    t, n = t[ok], n[ok]
    order = np.argsort(t, kind="stable")
    t, n = t[order], n[order]
    if n0 is None:
        at0 = np.flatnonzero(t == 0)
        n0 = float(n[at0[0]]) if len(at0) else None
    return t, n, (None if n0 is None else float(n0))


def _errors(res, m: int) -> np.ndarray:
    """Covariance of a least_squares result, s^2 (J^T J)^-1 (NaN where singular)."""
    p = len(res.x)
    if m <= p:
        return np.full((p, p), np.nan)
    s2 = 2 * res.cost / (m - p)
    jtj = res.jac.T @ res.jac
    try:
        cov = np.linalg.inv(jtj) * s2
    except np.linalg.LinAlgError:
        return np.full((p, p), np.nan)
    if not np.all(np.isfinite(cov)) or np.linalg.cond(jtj) > 1e14:
        return np.full((p, p), np.nan)
    return cov


def fit_exponential(t, n, n0: float | None = None) -> ExponentialFit:
    """Fit N0 e^{-rate t} to counts ``n`` at times ``t`` [s] (unweighted least squares)."""
    t, n, n0_fixed = _prepare(t, n, n0)
    if len(t) < 2:
        raise ValueError("need at least two samples")
    n_start = n0_fixed if n0_fixed is not None else max(float(n[0]), 1e-12)
    # start: log-linear slope through the positive samples
    pos = n > 0
    rate0 = 1.0 / max(t[-1], 1e-12)
    if pos.sum() >= 2 and n_start > 0:
        rate0 = max(-np.polyfit(t[pos], np.log(n[pos] / n_start), 1)[0], 1e-6 / max(t[-1], 1e-12))
    if n0_fixed is not None:
        fun = lambda x: n0_fixed * np.exp(-x[0] * t) - n  # noqa: E731
        x0 = [rate0]
    else:
        fun = lambda x: x[1] * np.exp(-x[0] * t) - n  # noqa: E731
        x0 = [rate0, n_start]
    res = optimize.least_squares(fun, x0, x_scale="jac", method="lm")
    cov = _errors(res, len(t))
    return ExponentialFit(
        rate=float(res.x[0]), rate_err=float(np.sqrt(cov[0, 0])),
        n0=float(n0_fixed if n0_fixed is not None else res.x[1]),
        n0_err=0.0 if n0_fixed is not None else float(np.sqrt(cov[1, 1])),
        n0_fitted=n0_fixed is None, residual=float(np.sqrt(np.mean(res.fun ** 2))),
        n_points=len(t), success=bool(res.success and np.all(np.isfinite(res.x))),
        message=str(res.message))


def fit_escape(t, n, n0: float | None = None) -> EscapeFit:
    """Least-squares fit of the EPL's escape curve to counts ``n`` at times ``t``.

    Args:
        t: (T,) [s] sample times (t = 0 is the model's origin).
        n: (T,) [spheres] counts left of the crest (NaN samples are skipped).
        n0: initial number N(0); None: the sample at t = 0, or fitted if there is none.
    Returns:
        :class:`EscapeFit`. Several starts (a0/b = 1, 0.5, 0.2, 0.05) are tried and the one with
        the least squared residual is kept, since the surface is flat along c for near-exponential
        data.
    """
    t, n, n0_fixed = _prepare(t, n, n0)
    if len(t) < 3:
        raise ValueError("need at least three samples")
    exp_fit = fit_exponential(t, n, n0_fixed)
    rate0 = exp_fit.rate if exp_fit.rate > 0 else 1.0 / max(t[-1], 1e-12)
    n_start = exp_fit.n0 if exp_fit.n0 > 0 else max(float(np.max(n)), 1.0)
    if n_start <= 0:
        n_start = 1.0

    def residuals(x):
        b, a0 = x[0], x[1]
        nn0 = n0_fixed if n0_fixed is not None else x[2]
        if nn0 <= 0:
            return np.full_like(n, 1e6)
        model = _curve_a0(t, b, a0, nn0)
        return np.where(np.isfinite(model), model - n, 1e6)

    best = None
    for ratio in (1.0, 0.5, 0.2, 0.05):
        # a delayed start: the early rate a0 is below the late rate b; keep the half-time similar
        b0 = rate0 * (1.0 + 2.0 * (1.0 - ratio))
        x0 = [b0, ratio * b0] + ([] if n0_fixed is not None else [n_start])
        try:
            res = optimize.least_squares(residuals, x0, x_scale="jac", method="trf")
        except (ValueError, FloatingPointError):
            continue
        if best is None or res.cost < best.cost:
            best = res
    if best is None:
        raise ValueError("escape fit failed from every start")
    x = best.x
    nn0 = float(n0_fixed if n0_fixed is not None else x[2])
    b, a0 = float(x[0]), float(x[1])
    c = (b - a0) / nn0
    cov = _errors(best, len(t))
    if n0_fixed is not None:
        grad_c = np.array([1.0, -1.0]) / nn0          # dc/d(b, a0)
        n0_err = 0.0
    else:
        grad_c = np.array([1.0 / nn0, -1.0 / nn0, -(b - a0) / nn0 ** 2])
        n0_err = float(np.sqrt(cov[2, 2]))
    c_var = float(grad_c @ cov @ grad_c)
    return EscapeFit(
        b=b, c=float(c), b_err=float(np.sqrt(cov[0, 0])), c_err=float(np.sqrt(c_var)),
        n0=nn0, n0_err=n0_err, n0_fitted=n0_fixed is None,
        residual=float(np.sqrt(np.mean(best.fun ** 2))), n_points=len(t),
        decays=bool(a0 > 0), success=bool(best.success and np.all(np.isfinite(x))),
        message=str(best.message))


@dataclass(frozen=True)
class SharedEscapeFit:
    """One (b, c) fitted to several curves with their own N0 (the EPL's Fig. 4).

    Attributes: b, c, b_err, c_err [s^-1]; n0s (per curve); residual [spheres] rms over all
    samples; n_points; decays (b - c N0 > 0 for every curve); success; message.
    """

    b: float
    c: float
    b_err: float
    c_err: float
    n0s: tuple
    residual: float
    n_points: int
    decays: bool
    success: bool = True
    message: str = ""

    def predict(self, t, n0: float) -> np.ndarray:
        return escape_curve(t, self.b, self.c, n0)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["n0s"] = list(self.n0s)
        return d


def fit_escape_shared(curves) -> SharedEscapeFit:
    """Fit one (b, c) to curves ``[(t, n, n0), ...]`` (n0 None: the sample at t = 0).

    Each curve keeps its own N0; the residuals of all samples are minimised together.
    """
    prepared = []
    for t, n, n0 in curves:
        tt, nn, nn0 = _prepare(t, n, n0)
        if nn0 is None:
            raise ValueError("fit_escape_shared needs N0 for every curve (a sample at t = 0)")
        prepared.append((tt, nn, nn0))
    if not prepared:
        raise ValueError("no curves")
    singles = [fit_escape(tt, nn, nn0) for tt, nn, nn0 in prepared if len(tt) >= 3]
    b0 = float(np.nanmedian([f.b for f in singles])) if singles else 0.01
    c0 = float(np.nanmedian([f.c for f in singles])) if singles else 0.0
    scale_c = 1.0 / max(nn0 for _, _, nn0 in prepared)

    def residuals(x):
        b, c = x[0], x[1] * scale_c
        out = []
        for tt, nn, nn0 in prepared:
            model = escape_curve(tt, b, c, nn0)
            out.append(np.where(np.isfinite(model), model - nn, 1e6))
        return np.concatenate(out)

    best = None
    for x0 in ([b0, c0 / scale_c], [b0, 0.5 * b0], [b0, 0.0]):
        res = optimize.least_squares(residuals, x0, x_scale="jac", method="trf")
        if best is None or res.cost < best.cost:
            best = res
    m = sum(len(tt) for tt, _, _ in prepared)
    cov = _errors(best, m)
    b, c = float(best.x[0]), float(best.x[1] * scale_c)
    n0s = tuple(float(nn0) for _, _, nn0 in prepared)
    return SharedEscapeFit(
        b=b, c=c, b_err=float(np.sqrt(cov[0, 0])), c_err=float(np.sqrt(cov[1, 1]) * scale_c),
        n0s=n0s, residual=float(np.sqrt(np.mean(best.fun ** 2))), n_points=m,
        decays=all(b - c * x > 0 for x in n0s), success=bool(best.success),
        message=str(best.message))


def fit_curvature(t, n, n0: float, b: float) -> tuple[float, float]:
    """Curvature c N0 / b = 1 - a0 / b of one curve with b held fixed (e.g. a shared fit's).

    Only the initial rate a0 = b - c N0 is fitted, so the estimate rests on the early decay and
    stays stable for small N0, where a free (b, c) fit is poorly conditioned. Returns
    (curvature, standard error).
    """
    t, n, n0 = _prepare(t, n, n0)
    if n0 is None or not n0 > 0 or not b > 0:
        raise ValueError("fit_curvature needs N0 > 0 and b > 0")
    res = optimize.least_squares(
        lambda x: np.nan_to_num(_curve_a0(t, b, x[0], n0) - n, nan=1e6), [0.5 * b], x_scale="jac")
    cov = _errors(res, len(t))
    return float(1.0 - res.x[0] / b), float(np.sqrt(cov[0, 0]) / b)


# ---- ensembles of replicas ----------------------------------------------------------------------
def ensemble_mean(n) -> tuple[np.ndarray, np.ndarray]:
    """Mean and sample standard deviation (ddof = 1, as for the EPL's 4 runs) over replicas.

    ``n``: (R, T) counts, NaN where a replica has no sample. Returns two (T,) arrays; the std is
    0 for a single replica.
    """
    n = np.asarray(n, float)
    if n.ndim == 1:
        n = n[None]
    cnt = np.sum(np.isfinite(n), axis=0)
    total = np.where(np.isfinite(n), n, 0.0).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(cnt > 0, total / cnt, np.nan)
        dev2 = np.where(np.isfinite(n), (n - mean) ** 2, 0.0).sum(axis=0)
        std = np.where(cnt > 1, np.sqrt(dev2 / (cnt - 1)), 0.0)
    return mean, std


@dataclass(frozen=True)
class EnsembleFit:
    """Escape curves of R replicas: mean, spread, a fit to the mean and one per replica.

    Attributes:
        time: (T,) [s]; counts: (R, T) [spheres]; mean, std: (T,) (std with ddof = 1).
        fit: :class:`EscapeFit` of the mean curve (None if it could not be fitted).
        exponential: :class:`ExponentialFit` of the mean curve (None if it could not be fitted).
        replica_fits: per replica :class:`EscapeFit` or None.
    """

    time: np.ndarray
    counts: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    fit: EscapeFit | None
    exponential: ExponentialFit | None
    replica_fits: tuple = field(default_factory=tuple)

    @property
    def n0(self) -> float:
        return float(self.mean[0]) if len(self.mean) else float("nan")

    def _replica_values(self, name: str) -> np.ndarray:
        return np.array([getattr(f, name) if f is not None else np.nan for f in self.replica_fits])

    @property
    def b_spread(self) -> tuple[float, float]:
        """Mean and std (ddof = 1) of b over the replica fits."""
        return _mean_std(self._replica_values("b"))

    @property
    def c_spread(self) -> tuple[float, float]:
        """Mean and std (ddof = 1) of c over the replica fits."""
        return _mean_std(self._replica_values("c"))

    def fraction_left(self, index: int = -1) -> tuple[float, float]:
        """Mean and std over replicas of N(t_index)/N(0) (NaN if N(0) = 0)."""
        n0 = self.counts[:, 0]
        with np.errstate(invalid="ignore", divide="ignore"):
            frac = np.where(n0 > 0, self.counts[:, index] / n0, np.nan)
        return _mean_std(frac)

    def to_dict(self) -> dict:
        fb, fc = self.b_spread, self.c_spread
        fl = self.fraction_left()
        return {
            "n0": self.n0, "replicas": int(self.counts.shape[0]), "end_time": float(self.time[-1]),
            "fraction_left_end": {"mean": fl[0], "std": fl[1]},
            "fit": None if self.fit is None else self.fit.to_dict(),
            "exponential": None if self.exponential is None else self.exponential.to_dict(),
            "replica_fits": [None if f is None else f.to_dict() for f in self.replica_fits],
            "replica_b": {"mean": fb[0], "std": fb[1]}, "replica_c": {"mean": fc[0], "std": fc[1]},
        }


def _mean_std(v) -> tuple[float, float]:
    v = np.asarray(v, float)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return float("nan"), float("nan")
    return float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else 0.0


def _try(fn, *args):
    """Fit or None: a flat or empty curve has no (b, c) to report."""
    try:
        out = fn(*args)
    except (ValueError, np.linalg.LinAlgError):
        return None
    return out


def fit_ensemble(t, counts, n0: float | None = None) -> EnsembleFit:
    """Mean/std over replicas and escape fits to the mean and to each replica.

    Args:
        t: (T,) [s] common sample times.
        counts: (R, T) [spheres] left of the crest per replica (NaN = missing).
        n0: as in :func:`fit_escape` (None: each curve's value at t = 0).
    """
    t = np.asarray(t, float)
    counts = np.atleast_2d(np.asarray(counts, float))
    mean, std = ensemble_mean(counts)
    fit = _try(fit_escape, t, mean, n0)
    expo = _try(fit_exponential, t, mean, n0)
    replica_fits = tuple(_try(fit_escape, t, row, n0) for row in counts)
    return EnsembleFit(time=t, counts=counts, mean=mean, std=std, fit=fit, exponential=expo,
                       replica_fits=replica_fits)
