"""The EPL escape model and its fits (analysis/escape.py) against analytic values.

Targets: the closed form solves dN/dt = -(b - cN)N; the paper's C2 values give the N_l(t) and
half-times listed in MODEL.md section 10; fits to noisy samples of the closed form return the
b, c put in, within a few standard errors.
"""

import numpy as np
import pytest

from taichi_seg.analysis.escape import (NOT_DESCRIBED, PAPER, ensemble_mean, escape_curve, fit_ensemble,
                                        fit_escape, fit_escape_shared, fit_exponential)

B, C = PAPER["c2"]["b"], PAPER["c2"]["c"]
T = np.arange(0.0, 601.0, 5.0)


def test_closed_form_solves_the_model():
    t = np.linspace(0, 500, 5001)
    n = escape_curve(t, B, C, 50.0)
    assert n[0] == pytest.approx(50.0, rel=1e-14)
    dndt = np.gradient(n, t)
    rhs = -(B - C * n) * n
    # central differences, h = 0.1 s: error ~ h^2 N''' / 6, below 1e-5 of the peak rate
    np.testing.assert_allclose(dndt[1:-1], rhs[1:-1], atol=1e-5 * np.abs(rhs).max())
    # a0 < 0 (N0 > b/c = 55.7): the count rises, and blows up in finite time (NaN beyond)
    up = escape_curve(np.array([0.0, 50.0, 1000.0]), B, C, 60.0)
    assert up[1] > 60.0 and np.isnan(up[2])


def test_paper_values_reproduce_model_md_numbers():
    # MODEL.md section 10: N0 = 50 -> N_l = 42, 29, 15, 6.6, 2.5, 0.5 at 60..400 s, t_1/2 = 137 s
    n = escape_curve(np.array([60, 120, 180, 240, 300, 400.0]), B, C, 50.0)
    np.testing.assert_allclose(n, [42, 29, 15, 6.6, 2.5, 0.5], atol=0.5)
    fit = fit_escape(T, escape_curve(T, B, C, 50.0), n0=50.0)
    assert fit.half_time == pytest.approx(137.0, abs=1.0)
    # light only, N0 = 25/50/75/100: t_1/2 = 29/37/53/111 s
    bl, cl = PAPER["c2-light"]["b"], PAPER["c2-light"]["c"]
    for n0, th in ((25, 29), (50, 37), (75, 53), (100, 111)):
        t = np.linspace(0, 400, 40001)
        half = t[np.argmax(escape_curve(t, bl, cl, n0) <= n0 / 2)]
        assert half == pytest.approx(th, abs=1.0)


def test_exact_samples_are_fitted_exactly():
    fit = fit_escape(T, escape_curve(T, B, C, 50.0))
    assert not fit.n0_fitted and fit.n0 == 50.0
    assert fit.b == pytest.approx(B, rel=1e-6) and fit.c == pytest.approx(C, rel=1e-6)
    assert fit.residual < 1e-6 and fit.decays and fit.success


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fit_recovers_b_c_from_noisy_samples(seed):
    rng = np.random.default_rng(seed)
    n = escape_curve(T, B, C, 50.0) + rng.normal(0.0, 0.5, T.shape)   # noise: 0.5 sphere
    fit = fit_escape(T, n, n0=50.0)
    # the errors are honest for independent noise: within 4 sigma (and a few % of the value)
    assert abs(fit.b - B) < 4 * fit.b_err and abs(fit.b - B) < 0.05 * B
    assert abs(fit.c - C) < 4 * fit.c_err and abs(fit.c - C) < 0.05 * C
    assert 0 < fit.b_err < 0.02 * B and 0 < fit.c_err < 0.05 * C
    assert fit.residual == pytest.approx(0.5, rel=0.25)
    assert fit.decays and fit.a0 == pytest.approx(B - C * 50.0, rel=0.2)


def test_n0_is_fitted_without_a_sample_at_zero():
    rng = np.random.default_rng(7)
    t = T[1:]
    fit = fit_escape(t, escape_curve(t, B, C, 50.0) + rng.normal(0.0, 0.5, t.shape))
    assert fit.n0_fitted
    assert abs(fit.n0 - 50.0) < 4 * fit.n0_err
    assert fit.b == pytest.approx(B, rel=0.06) and fit.c == pytest.approx(C, rel=0.08)


def test_growing_curve_does_not_decay():
    # N0 = 60 > b/c: the closed form rises; outside the domain of an escape curve
    t = np.linspace(0, 100, 41)
    n = escape_curve(t, B, C, 60.0)
    free = fit_escape(t, n, n0=60.0, constrained=False)
    assert not free.decays and free.a0 < 0
    assert free.b == pytest.approx(B, rel=1e-4)
    assert not free.describes and "leaves the model's domain" in free.verdict
    fit = fit_escape(t, n, n0=60.0)                   # held to the domain: no decay, not described
    assert not fit.decays and fit.c >= 0 and fit.a0 >= 0
    assert not fit.describes and NOT_DESCRIBED in fit.verdict and "too few escapes" in fit.verdict


def test_exponential_data():
    rate = 0.01
    n = 50 * np.exp(-rate * T) + np.random.default_rng(3).normal(0, 0.3, T.shape)
    expo = fit_exponential(T, n)
    assert expo.rate == pytest.approx(rate, rel=0.02) and expo.half_time == pytest.approx(np.log(2) / rate, rel=0.02)
    fit = fit_escape(T, n)
    assert abs(fit.c) < 4 * fit.c_err + 1e-6        # no crowding term needed
    # and the exponential is a worse description of the paper's curve than the model
    paper = escape_curve(T, B, C, 50.0)
    assert fit_exponential(T, paper).residual > 20 * fit_escape(T, paper).residual


def test_shared_fit_of_light_only_curves():
    bl, cl = PAPER["c2-light"]["b"], PAPER["c2-light"]["c"]
    rng = np.random.default_rng(5)
    curves = [(T, escape_curve(T, bl, cl, n0) + rng.normal(0, 0.5, T.shape), float(n0))
              for n0 in (25, 50, 75, 100)]
    fit = fit_escape_shared(curves)
    assert fit.b == pytest.approx(bl, rel=0.03) and fit.c == pytest.approx(cl, rel=0.05)
    assert abs(fit.b - bl) < 4 * fit.b_err and abs(fit.c - cl) < 4 * fit.c_err
    assert fit.decays and fit.n0s == (25.0, 50.0, 75.0, 100.0)


def test_ensemble_mean_and_std():
    n = np.array([[10, 8, 6], [12, 10, np.nan], [14, 9, 4.0]])
    mean, std = ensemble_mean(n)
    np.testing.assert_allclose(mean, [12, 9, 5])
    np.testing.assert_allclose(std, [2, 1, np.sqrt(2)])   # ddof = 1, NaN skipped


def test_fit_ensemble_per_replica_and_mean():
    rng = np.random.default_rng(9)
    counts = np.array([np.round(escape_curve(T, B * f, C * f, 50.0) + rng.normal(0, 0.5, T.shape))
                       for f in (0.9, 1.0, 1.1, 1.0)])
    counts[:, 0] = 50
    ens = fit_ensemble(T, counts)
    assert len(ens.replica_fits) == 4 and all(f is not None for f in ens.replica_fits)
    b_mean, b_std = ens.b_spread
    assert b_mean == pytest.approx(B, rel=0.05) and b_std == pytest.approx(0.082 * B, rel=0.5)
    assert ens.fit.b == pytest.approx(B, rel=0.1)
    frac, _ = ens.fraction_left()
    assert frac == pytest.approx(escape_curve([600.0], B, C, 50.0)[0] / 50, abs=0.02)
    d = ens.to_dict()
    assert d["replicas"] == 4 and d["fit"]["b"] == ens.fit.b


def test_curvature_with_b_fixed_grows_with_n0():
    from taichi_seg.analysis.escape import fit_curvature

    bl, cl = PAPER["c2-light"]["b"], PAPER["c2-light"]["c"]
    rng = np.random.default_rng(6)
    got = []
    for n0 in (25, 50, 75, 100):
        n = escape_curve(T, bl, cl, n0) + rng.normal(0, 0.5, T.shape)
        curv, err = fit_curvature(T, n, float(n0), bl)
        assert curv == pytest.approx(cl * n0 / bl, abs=max(4 * err, 0.01))   # 0.24, 0.48, 0.72, 0.96
        got.append(curv)
    assert np.all(np.diff(got) > 0)


# ---- the model's domain and the verdict ---------------------------------------------------------
def _death_process(b, c, n0, t, rng, replicas):
    """Counts of ``replicas`` runs in which each of N spheres leaves at the rate b - cN (exact
    event times), sampled at ``t``: the stochastic process whose mean the model describes."""
    out = np.zeros((replicas, len(t)))
    for r in range(replicas):
        n, now, k = int(n0), 0.0, 0
        while k < len(t):
            rate = max(b - c * n, 0.0) * n
            now += rng.exponential(1.0 / rate) if rate > 0 else np.inf
            while k < len(t) and t[k] < now:
                out[r, k] = n
                k += 1
            n -= 1
    return out


@pytest.mark.parametrize("seed", [0, 1])
def test_runs_of_the_model_are_described(seed):
    counts = _death_process(B, C, 50, T, np.random.default_rng(seed), 4)
    ens = fit_ensemble(T, counts)
    fit = ens.fit
    assert fit.describes and fit.verdict.startswith("describes the curve")
    assert fit.b > 0 and fit.c >= 0 and fit.a0 > 0 and fit.decays
    # four runs of 50 spheres: b within 20 %, c within a factor 2 (the crowding term is weakly set)
    assert fit.b == pytest.approx(B, rel=0.2) and 0.5 * C < fit.c < 2.0 * C
    assert fit.chi2_counting < 2.0 and np.isfinite(fit.chi2_red)
    assert np.isfinite(fit.b_err) and np.isfinite(fit.c_err) and fit.b_err > 0
    d = ens.to_dict()["fit"]
    assert d["describes"] is True and d["rms"] == fit.residual and d["verdict"] == fit.verdict


def test_flat_curve_is_not_described():
    n = np.full(T.shape, 50.0)
    for fit in (fit_escape(T, n), fit_exponential(T, n)):
        assert not fit.describes and "too few escapes (0 of N0 = 50" in fit.verdict
        assert NOT_DESCRIBED.replace("the paper's model", "") in fit.verdict
    fit = fit_escape(T, n)
    assert fit.b >= 0 and fit.c >= 0 and fit.predict([600.0])[0] > 49.9    # the fitted curve stays flat


def test_one_or_two_noisy_escapes_are_too_few():
    rng = np.random.default_rng(4)
    n = 50.0 - (T > 200) - (T > 450) + rng.integers(-1, 2, T.shape) * (T > 0)   # +-1 recrossings
    fit = fit_escape(T, n, n0=50.0)
    assert fit.escaped < 3 and not fit.describes and fit.verdict.startswith(NOT_DESCRIBED)
    assert "too few escapes" in fit.verdict
    assert not fit_exponential(T, n, n0=50.0).describes


@pytest.mark.parametrize("curve", ["hyperbolic", "two populations"])
def test_curve_that_needs_negative_c_is_not_described(curve):
    # a per-sphere escape rate that falls as spheres leave (c < 0 in the model's terms), as the
    # quick run's "b = 1.2e-10, c = -2.8e-05" fit asked for; the mean of four runs
    if curve == "hyperbolic":                         # dN/dt = -k N^2 / N0: b = 0, c = -k / N0
        n = 50.0 / (1.0 + 0.02 * T)
    else:                                             # half leave fast, half slowly
        n = 25.0 * np.exp(-0.05 * T) + 25.0 * np.exp(-0.003 * T)
    free = fit_escape(T, n, constrained=False)
    assert free.c < 0 and not free.describes          # what an unconstrained fit reports
    fit = fit_escape(T, n, replicas=4)
    assert fit.b >= 0 and fit.c >= 0 and fit.a0 >= 0  # held to the domain ...
    assert fit.at_bound == "c = 0 (pure exponential)" and fit.free_c < 0
    assert not fit.describes and "poor fit" in fit.verdict and fit.chi2_counting > 4   # ... and judged
    expo = fit_exponential(T, n, replicas=4)
    assert not expo.describes and expo.verdict.startswith("the exponential does not describe")


def test_ensemble_of_a_curve_outside_the_model_says_so():
    rng = np.random.default_rng(2)
    counts = np.round(50.0 / (1.0 + 0.02 * T) + rng.normal(0, 1.0, (4, len(T))))
    counts[:, 0] = 50
    ens = fit_ensemble(T, counts)
    assert not ens.fit.describes and not ens.exponential.describes
    d = ens.to_dict()
    assert d["fit"]["describes"] is False and d["fit"]["verdict"].startswith(NOT_DESCRIBED)
    assert d["fit"]["c"] >= 0 and d["fit"]["free_c"] < 0
    assert d["exponential"]["describes"] is False


def test_shared_fit_verdicts():
    bl, cl = PAPER["c2-light"]["b"], PAPER["c2-light"]["c"]
    rng = np.random.default_rng(8)
    good = [(T, escape_curve(T, bl, cl, n0) + rng.normal(0, 0.5, T.shape), float(n0)) for n0 in (25, 50, 75)]
    fit = fit_escape_shared(good)
    assert fit.describes and fit.c >= 0 and all(fit.b - fit.c * x > 0 for x in fit.n0s)
    flat = [(T, np.full(T.shape, float(n0)), float(n0)) for n0 in (25, 50, 75)]
    fit = fit_escape_shared(flat)
    assert not fit.describes and "too few escapes" in fit.verdict
    assert fit.b >= 0 and fit.c >= 0


def test_legend_states_the_verdict():
    from taichi_seg.analysis import plots

    good = fit_escape(T, escape_curve(T, B, C, 50.0) + np.random.default_rng(1).normal(0, 0.5, T.shape))
    bad = fit_escape(T, 50.0 / (1.0 + 0.02 * T), replicas=4)
    assert NOT_DESCRIBED not in plots.fit_label(good) and "±" in plots.fit_label(good)
    assert "rms" in plots.fit_label(good)
    assert plots.fit_label(bad).split("\n")[1].startswith(NOT_DESCRIBED + " (poor fit")
    ax = plots.plot_escape(T, 50.0 / (1.0 + 0.02 * T), fit=[bad, fit_exponential(T, 50.0 / (1.0 + 0.02 * T))])
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any(NOT_DESCRIBED in t for t in texts)
    assert any("the exponential does not describe this curve" in t for t in texts)
