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

Domain. The fits are constrained to the model's domain as an escape curve: b >= 0, c >= 0 and
a0 = b - c N0 >= 0 (the count never rises), i.e. fitted as (b, f = a0 / b) with 0 <= f <= 1, so
c = b (1 - f) / N0; f = 1 is the pure exponential (c = 0), f = 0 the longest delayed start. A
free (unconstrained) fit is made beside it and reported as ``free_b``, ``free_c``; a curve whose
free fit leaves the domain (e.g. c < 0, a per-sphere escape rate that falls as spheres leave)
pins the constrained fit to a bound (``at_bound``).

Verdict. Each fit says whether the model describes the curve (``describes``, with a one-line
``verdict``). It does not when the fit failed, when too few spheres escaped (fewer than
:data:`MIN_ESCAPES` or :data:`MIN_ESCAPED_FRACTION` of N0: no decay to fit), or when the fit is
poor: its reduced chi^2 against the counting noise exceeds :data:`CHI2_MAX`. The counting noise
is that of N0 spheres escaping independently, Var N(t) = N (1 - N/N0) / R for the mean of R runs
(binomial; plus 1/12 for the integer counts) -- the scale on which a run of the model itself
scatters about its mean curve. When per-point errors are given (``sigma``, e.g. the replica
std / sqrt(R)) the reduced chi^2 against them is reported too (``chi2_red``), for information:
successive samples of one run are correlated, so neither chi^2 follows the chi^2 law and the
threshold is loose.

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


#: A fit is judged only when at least this many spheres escaped [spheres] ...
MIN_ESCAPES = 3.0
#: ... and at least this fraction of N0 (the report's threshold too).
MIN_ESCAPED_FRACTION = 0.05
#: Above this reduced chi^2 against the counting noise, the fit is poor.
CHI2_MAX = 4.0
#: The phrase used wherever a fit is not a result (legend, analysis.json, report).
NOT_DESCRIBED = "the paper's model does not describe this curve"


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


def _counting_var(model, n0, replicas):
    """Variance [spheres^2] of the mean of ``replicas`` counts about ``model``: binomial escape
    of n0 independent spheres, N (1 - N/N0), plus 1/4 for the integer resolution, over R."""
    m = np.clip(np.asarray(model, float), 0.0, max(float(n0), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        binom = np.where(n0 > 0, m * (1.0 - m / n0), 0.0)
    return (np.nan_to_num(binom, nan=0.0) + 0.25) / np.asarray(replicas, float)


def _chi2(res, var, p: int) -> float:
    """sum(res^2 / var) / (m - p), NaN when there are no degrees of freedom."""
    res = np.asarray(res, float)
    dof = len(res) - p
    if dof <= 0:
        return float("nan")
    return float(np.sum(res ** 2 / var) / dof)


def _escaped(n, n0) -> float:
    """[spheres] N0 minus the mean of the last tenth of the samples (at least one)."""
    n = np.asarray(n, float)
    if n0 is None or len(n) == 0:
        return float("nan")
    k = max(1, len(n) // 10)
    return float(n0 - np.mean(n[-k:]))


def _judge(success: bool, n0: float, escaped: float, chi2: float, rms: float, at_bound: str,
           outside: str = "") -> tuple[bool, str]:
    """(describes, verdict) by the rules of the module docstring."""
    if not success:
        return False, f"{NOT_DESCRIBED}: the fit did not converge"
    if outside:
        return False, f"{NOT_DESCRIBED}: the fit leaves the model's domain ({outside})"
    need = max(MIN_ESCAPES, MIN_ESCAPED_FRACTION * n0)
    if not escaped >= need:
        return False, (f"{NOT_DESCRIBED}: too few escapes ({escaped:.3g} of N0 = {n0:.3g}; "
                       f"at least {need:.3g} needed)")
    if not chi2 <= CHI2_MAX:
        return False, (f"{NOT_DESCRIBED}: poor fit (reduced chi2 {chi2:.3g} against the counting "
                       f"noise, above {CHI2_MAX:g}; rms {rms:.2g} spheres)")
    text = f"describes the curve: rms {rms:.2g} spheres, reduced chi2 {chi2:.2g} (counting noise)"
    if at_bound:
        text += f"; at the domain's bound {at_bound}"
    return True, text


@dataclass(frozen=True, kw_only=True)
class FitVerdict:
    """What every fit reports besides its constants and N0 (keyword-only fields).

    Attributes: residual (also :attr:`rms`), n_points, success, message, chi2_counting, at_bound,
    describes, verdict: as in :class:`EscapeFit`.
    """

    residual: float
    n_points: int
    success: bool = True
    message: str = ""
    chi2_counting: float = float("nan")
    at_bound: str = ""
    describes: bool = False
    verdict: str = ""

    @property
    def rms(self) -> float:
        """[spheres] root-mean-square residual."""
        return self.residual


@dataclass(frozen=True, kw_only=True)
class FitQuality(FitVerdict):
    """:class:`FitVerdict` of a single-curve fit, with its N0 (keyword-only fields).

    Attributes: n0, n0_err, n0_fitted, escaped, chi2_red: as in :class:`EscapeFit`.
    """

    n0: float
    n0_err: float
    n0_fitted: bool
    escaped: float = float("nan")
    chi2_red: float = float("nan")


@dataclass(frozen=True)
class EscapeFit(FitQuality):
    """Least-squares fit of N(t) = b / (c + ((b - c N0)/N0) e^{bt}).

    Attributes:
        b, c: [s^-1] fitted constants; b_err, c_err their standard errors (NaN if undetermined).
        n0: [spheres] initial number; n0_err its standard error (0 when taken from the data).
        n0_fitted: whether N0 was a fitted parameter.
        residual: [spheres] root-mean-square of data - model (also :attr:`rms`).
        n_points: number of samples used.
        decays: b - c N0 > 0 (the curve decays to zero instead of rising to b/c).
        success: the optimiser converged to finite parameters.
        message: the optimiser's message.
        escaped: [spheres] N0 minus the mean of the last tenth of the samples.
        chi2_counting: reduced chi^2 against the counting noise (module docstring).
        chi2_red: reduced chi^2 against the per-point errors given (NaN if none).
        at_bound: "" or which bound of the domain the fit sits on ("c = 0 (pure exponential)",
            "b - c N0 = 0 (no escape)", "b = 0").
        free_b, free_c: [s^-1] the unconstrained least-squares fit (NaN if it failed).
        constrained: whether b, c were held to the model's domain.
        describes: whether the model describes the curve; verdict: why, in one line.
    """

    b: float
    c: float
    b_err: float
    c_err: float
    decays: bool
    free_b: float = float("nan")
    free_c: float = float("nan")
    constrained: bool = True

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
        d.update(a0=self.a0, curvature=self.curvature, half_time=self.half_time, rms=self.rms)
        return d


@dataclass(frozen=True)
class ExponentialFit(FitQuality):
    """Least-squares fit of N(t) = N0 e^{-rate t}, rate >= 0.

    Attributes:
        rate, rate_err: [s^-1]; n0, n0_err, n0_fitted: as in :class:`EscapeFit`;
        residual: [spheres] rms of data - model (also :attr:`rms`); n_points; success; message;
        escaped, chi2_counting, chi2_red, at_bound, describes, verdict: as in :class:`EscapeFit`
        (the model being the exponential).
    """

    rate: float
    rate_err: float

    @property
    def half_time(self) -> float:
        """[s] ln 2 / rate."""
        return float(np.log(2) / self.rate) if self.rate > 0 else float("nan")

    def predict(self, t) -> np.ndarray:
        return self.n0 * np.exp(-self.rate * np.asarray(t, float))

    def to_dict(self) -> dict:
        d = asdict(self)
        d["half_time"] = self.half_time
        d["rms"] = self.rms
        return d


def _prepare(t, n, n0, *extra):
    """Finite samples sorted by time, and N0 (None: fit it); ``extra`` per-sample arrays (or
    scalars, or None) follow the same selection and order."""
    t = np.asarray(t, float).ravel()
    n = np.asarray(n, float).ravel()
    if t.shape != n.shape:
        raise ValueError(f"t and n differ in shape: {t.shape} vs {n.shape}")
    ok = np.isfinite(t) & np.isfinite(n)
    order = np.argsort(t[ok], kind="stable")
    out_extra = []
    for e in extra:
        if e is None:
            out_extra.append(None)
            continue
        e = np.broadcast_to(np.asarray(e, float), t.shape)
        out_extra.append(e[ok][order])
    t, n = t[ok][order], n[ok][order]
    if n0 is None:
        at0 = np.flatnonzero(t == 0)
        n0 = float(n[at0[0]]) if len(at0) else None
    n0 = None if n0 is None else float(n0)
    return (t, n, n0, *out_extra) if extra else (t, n, n0)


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


def _sigma_chi2(res, sigma, p: int) -> float:
    if sigma is None:
        return float("nan")
    sig = np.asarray(sigma, float)
    good = np.isfinite(sig) & (sig > 0)
    if not np.any(good):
        return float("nan")
    return _chi2(np.asarray(res)[good], sig[good] ** 2, p)


def fit_exponential(t, n, n0: float | None = None, *, sigma=None, replicas=1) -> ExponentialFit:
    """Fit N0 e^{-rate t}, rate >= 0, to counts ``n`` at times ``t`` [s] (unweighted least squares).

    ``sigma``: optional per-point errors [spheres] (only for ``chi2_red``); ``replicas``: number
    of runs averaged into ``n`` (scalar or per point; sets the counting noise).
    """
    t, n, n0_fixed, sigma, replicas = _prepare(t, n, n0, sigma, replicas)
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
        x0, bounds = [rate0], ([0.0], [np.inf])
    else:
        fun = lambda x: x[1] * np.exp(-x[0] * t) - n  # noqa: E731
        x0, bounds = [rate0, max(n_start, 1e-9)], ([0.0, 0.0], [np.inf, np.inf])
    res = optimize.least_squares(fun, x0, x_scale="jac", method="trf", bounds=bounds)
    cov = _errors(res, len(t))
    p = len(res.x)
    rate = float(res.x[0])
    nn0 = float(n0_fixed if n0_fixed is not None else res.x[1])
    model = nn0 * np.exp(-rate * t)
    rms = float(np.sqrt(np.mean(res.fun ** 2)))
    success = bool(res.success and np.all(np.isfinite(res.x)))
    escaped = _escaped(n, nn0)
    chi2c = _chi2(res.fun, _counting_var(model, nn0, replicas), p)
    at_bound = "rate = 0" if rate <= 0.0 else ""
    describes, verdict = _judge(success, nn0, escaped, chi2c, rms, at_bound)
    return ExponentialFit(
        rate=rate, rate_err=float(np.sqrt(cov[0, 0])), n0=nn0,
        n0_err=0.0 if n0_fixed is not None else float(np.sqrt(cov[1, 1])),
        n0_fitted=n0_fixed is None, residual=rms, n_points=len(t), success=success,
        message=str(res.message), escaped=escaped, chi2_counting=chi2c,
        chi2_red=_sigma_chi2(res.fun, sigma, p), at_bound=at_bound, describes=describes,
        verdict=verdict.replace("the paper's model", "the exponential"))


def _fit_free(t, n, n0_fixed, rate0, n_start):
    """Unconstrained least squares in (b, a0[, N0]); the best of several starts, or None."""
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
    return best


def _fit_domain(t, n, n0_fixed, rate0, n_start):
    """Least squares in (b, f = a0/b[, N0]) with b >= 0, 0 <= f <= 1 (c >= 0, a0 >= 0)."""
    def residuals(x):
        b, f = x[0], x[1]
        nn0 = n0_fixed if n0_fixed is not None else x[2]
        model = escape_curve(t, b, b * (1.0 - f) / nn0, nn0)
        return np.where(np.isfinite(model), model - n, 1e6)

    lo = [0.0, 0.0] + ([] if n0_fixed is not None else [1e-9])
    hi = [np.inf, 1.0] + ([] if n0_fixed is not None else [np.inf])
    best = None
    for ratio in (0.999, 0.5, 0.2, 0.05):
        b0 = rate0 * (1.0 + 2.0 * (1.0 - ratio))
        x0 = [b0, ratio] + ([] if n0_fixed is not None else [n_start])
        try:
            res = optimize.least_squares(residuals, x0, x_scale="jac", method="trf", bounds=(lo, hi))
        except (ValueError, FloatingPointError):
            continue
        if best is None or res.cost < best.cost:
            best = res
    return best


def fit_escape(t, n, n0: float | None = None, *, sigma=None, replicas=1,
               constrained: bool = True) -> EscapeFit:
    """Least-squares fit of the EPL's escape curve to counts ``n`` at times ``t``.

    Args:
        t: (T,) [s] sample times (t = 0 is the model's origin).
        n: (T,) [spheres] counts left of the crest (NaN samples are skipped).
        n0: initial number N(0); None: the sample at t = 0, or fitted if there is none.
        sigma: optional (T,) [spheres] errors of ``n`` (e.g. replica std / sqrt(R)); they give
            ``chi2_red`` and do not weight the fit (unweighted, as the EPL).
        replicas: number of runs averaged into ``n`` (scalar or (T,)): sets the counting noise.
        constrained: hold the fit to the model's domain b >= 0, c >= 0, b - c N0 >= 0 (the
            default); False returns the free fit (``describes`` is then False outside the domain).
    Returns:
        :class:`EscapeFit`, with ``describes`` and ``verdict``. Several starts are tried and the
        one with the least squared residual is kept, since the surface is flat along c for
        near-exponential data.
    """
    t, n, n0_fixed, sigma, replicas = _prepare(t, n, n0, sigma, replicas)
    if len(t) < 3:
        raise ValueError("need at least three samples")
    exp_fit = fit_exponential(t, n, n0_fixed)
    t_span = max(t[-1], 1e-12)
    rate0 = exp_fit.rate if exp_fit.rate * t_span > 1e-3 else 1.0 / t_span
    n_start = exp_fit.n0 if exp_fit.n0 > 0 else max(float(np.max(n)), 1.0)
    if n_start <= 0:
        n_start = 1.0
    free = _fit_free(t, n, n0_fixed, rate0, n_start)
    free_b = free_c = float("nan")
    if free is not None and np.all(np.isfinite(free.x)):
        fn0 = n0_fixed if n0_fixed is not None else free.x[2]
        free_b, free_c = float(free.x[0]), float((free.x[0] - free.x[1]) / fn0)
    best = _fit_domain(t, n, n0_fixed, rate0, n_start) if constrained else free
    if best is None:
        raise ValueError("escape fit failed from every start")
    x = best.x
    nn0 = float(n0_fixed if n0_fixed is not None else x[2])
    cov = _errors(best, len(t))
    b = float(x[0])
    if constrained:
        f = float(x[1])
        a0 = f * b
        c = b * (1.0 - f) / nn0
        grad_c = [(1.0 - f) / nn0, -b / nn0]                     # dc/d(b, f)
        if n0_fixed is None:
            grad_c.append(-b * (1.0 - f) / nn0 ** 2)
    else:
        a0 = float(x[1])
        c = (b - a0) / nn0
        grad_c = [1.0 / nn0, -1.0 / nn0]                         # dc/d(b, a0)
        if n0_fixed is None:
            grad_c.append(-(b - a0) / nn0 ** 2)
    grad_c = np.array(grad_c)
    n0_err = 0.0 if n0_fixed is not None else float(np.sqrt(cov[2, 2]))
    c_var = float(grad_c @ cov @ grad_c)
    p = len(x)
    model = escape_curve(t, b, c, nn0)
    rms = float(np.sqrt(np.mean(best.fun ** 2)))
    success = bool(best.success and np.all(np.isfinite(x)))
    at_bound, outside = "", ""
    if constrained:
        if b * t[-1] <= 1e-9:          # no decay over the whole record
            at_bound = "b = 0"
        elif x[1] >= 1.0 - 1e-9:
            at_bound = "c = 0 (pure exponential)"
        elif x[1] <= 1e-9:
            at_bound = "b - c N0 = 0 (no escape)"
    else:
        out = [w for w, bad in (("b < 0", b < 0), ("c < 0", c < 0), ("b - c N0 < 0", a0 < 0)) if bad]
        outside = ", ".join(out)
    escaped = _escaped(n, nn0)
    chi2c = _chi2(best.fun, _counting_var(model, nn0, replicas), p)
    describes, verdict = _judge(success, nn0, escaped, chi2c, rms, at_bound, outside)
    if at_bound and np.isfinite(free_c) and (free_b < 0 or free_c < 0 or free_b - free_c * nn0 < 0):
        verdict += f" (the free fit leaves the domain: b = {free_b:.3g}, c = {free_c:.3g})"
    return EscapeFit(
        b=b, c=float(c), b_err=float(np.sqrt(cov[0, 0])), c_err=float(np.sqrt(c_var)),
        n0=nn0, n0_err=n0_err, n0_fitted=n0_fixed is None, residual=rms, n_points=len(t),
        decays=bool(a0 * t[-1] > 1e-9), success=success, message=str(best.message),
        escaped=escaped, chi2_counting=chi2c, chi2_red=_sigma_chi2(best.fun, sigma, p),
        at_bound=at_bound, free_b=free_b, free_c=free_c, constrained=constrained,
        describes=describes, verdict=verdict)


@dataclass(frozen=True)
class SharedEscapeFit(FitVerdict):
    """One (b, c) fitted to several curves with their own N0 (the EPL's Fig. 4).

    Attributes: b, c, b_err, c_err [s^-1]; n0s (per curve); residual [spheres] rms over all
    samples; n_points; decays (b - c N0 > 0 for every curve); success; message; escaped (per
    curve); chi2_counting; at_bound; describes, verdict (as :class:`EscapeFit`; every curve must
    have enough escapes). Held to b >= 0, 0 <= c <= b / max(N0).
    """

    b: float
    c: float
    b_err: float
    c_err: float
    n0s: tuple
    decays: bool
    escaped: tuple = ()

    def predict(self, t, n0: float) -> np.ndarray:
        return escape_curve(t, self.b, self.c, n0)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["n0s"] = list(self.n0s)
        d["escaped"] = list(self.escaped)
        d["rms"] = self.rms
        return d


def fit_escape_shared(curves, replicas=1) -> SharedEscapeFit:
    """Fit one (b, c) to curves ``[(t, n, n0), ...]`` (n0 None: the sample at t = 0).

    Each curve keeps its own N0; the residuals of all samples are minimised together, within
    b >= 0, 0 <= c <= b / max(N0) (every curve decays). ``replicas``: runs averaged into each
    curve (scalar, or one per curve), for the counting noise.
    """
    prepared = []
    for t, n, n0 in curves:
        tt, nn, nn0 = _prepare(t, n, n0)
        if nn0 is None:
            raise ValueError("fit_escape_shared needs N0 for every curve (a sample at t = 0)")
        prepared.append((tt, nn, nn0))
    if not prepared:
        raise ValueError("no curves")
    reps = np.broadcast_to(np.asarray(replicas, float), (len(prepared),))
    singles = [fit_escape(tt, nn, nn0) for tt, nn, nn0 in prepared if len(tt) >= 3]
    b0 = float(np.nanmedian([f.b for f in singles])) if singles else 0.01
    n0max = max(nn0 for _, _, nn0 in prepared)
    c0 = float(np.nanmedian([f.c for f in singles])) if singles else 0.0
    if not b0 > 0:
        b0 = 1.0 / max(max(tt[-1] for tt, _, _ in prepared), 1e-12)

    def residuals(x):
        b, c = x[0], x[1] * x[0] / n0max
        out = []
        for tt, nn, nn0 in prepared:
            model = escape_curve(tt, b, c, nn0)
            out.append(np.where(np.isfinite(model), model - nn, 1e6))
        return np.concatenate(out)

    g0 = float(np.clip(c0 * n0max / b0, 0.001, 0.999))
    best = None
    for x0 in ([b0, g0], [b0, 0.5], [b0, 0.001]):
        res = optimize.least_squares(residuals, x0, x_scale="jac", method="trf",
                                     bounds=([0.0, 0.0], [np.inf, 1.0]))
        if best is None or res.cost < best.cost:
            best = res
    m = sum(len(tt) for tt, _, _ in prepared)
    cov = _errors(best, m)
    b, g = float(best.x[0]), float(best.x[1])
    c = g * b / n0max
    grad_c = np.array([g / n0max, b / n0max])
    n0s = tuple(float(nn0) for _, _, nn0 in prepared)
    var = np.concatenate([_counting_var(escape_curve(tt, b, c, nn0), nn0, r)
                          for (tt, _, nn0), r in zip(prepared, reps)])
    chi2c = _chi2(best.fun, var, 2)
    escaped = tuple(_escaped(nn, nn0) for _, nn, nn0 in prepared)
    rms = float(np.sqrt(np.mean(best.fun ** 2)))
    at_bound = "b = 0" if b <= 0 else ("c = 0 (pure exponential)" if g <= 1e-9 else
                                       ("b - c max(N0) = 0" if g >= 1 - 1e-9 else ""))
    # the curve with the fewest escapes (relative to its own threshold) decides "too few"
    worst = min(range(len(n0s)), key=lambda i: escaped[i] - max(MIN_ESCAPES, MIN_ESCAPED_FRACTION * n0s[i]))
    describes, verdict = _judge(bool(best.success), n0s[worst], escaped[worst], chi2c, rms, at_bound)
    return SharedEscapeFit(
        b=b, c=float(c), b_err=float(np.sqrt(cov[0, 0])), c_err=float(np.sqrt(grad_c @ cov @ grad_c)),
        n0s=n0s, residual=rms, n_points=m, decays=all(b - c * x > 0 for x in n0s),
        success=bool(best.success), message=str(best.message), escaped=escaped,
        chi2_counting=chi2c, at_bound=at_bound, describes=describes, verdict=verdict)


def fit_curvature(t, n, n0: float, b: float) -> tuple[float, float]:
    """Curvature c N0 / b = 1 - a0 / b of one curve with b held fixed (e.g. a shared fit's).

    Only the initial rate a0 = b - c N0 is fitted, within 0 <= a0 <= b (the model's domain), so
    the estimate rests on the early decay and stays stable for small N0, where a free (b, c) fit
    is poorly conditioned. Returns (curvature, standard error).
    """
    t, n, n0 = _prepare(t, n, n0)
    if n0 is None or not n0 > 0 or not b > 0:
        raise ValueError("fit_curvature needs N0 > 0 and b > 0")
    res = optimize.least_squares(
        lambda x: np.nan_to_num(_curve_a0(t, b, x[0], n0) - n, nan=1e6), [0.5 * b], x_scale="jac",
        bounds=([0.0], [b]))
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
        fit: :class:`EscapeFit` of the mean curve (None if it could not be fitted), with the
            counting noise of R runs and ``chi2_red`` against std / sqrt(R).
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


def _try(fn, *args, **kw):
    """Fit or None: an empty curve has no (b, c) to report."""
    try:
        out = fn(*args, **kw)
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
    reps = np.maximum(np.sum(np.isfinite(counts), axis=0), 1)
    # errors of the mean: replica std / sqrt(R) (NaN for one replica: no chi2_red then)
    sigma = np.where(reps > 1, std / np.sqrt(reps), np.nan)
    fit = _try(fit_escape, t, mean, n0, sigma=sigma, replicas=reps)
    expo = _try(fit_exponential, t, mean, n0, sigma=sigma, replicas=reps)
    replica_fits = tuple(_try(fit_escape, t, row, n0) for row in counts)
    return EnsembleFit(time=t, counts=counts, mean=mean, std=std, fit=fit, exponential=expo,
                       replica_fits=replica_fits)
