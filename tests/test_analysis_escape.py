"""The EPL escape model and its fits (analysis/escape.py) against analytic values.

Targets: the closed form solves dN/dt = -(b - cN)N; the paper's C2 values give the N_l(t) and
half-times listed in MODEL.md section 10; fits to noisy samples of the closed form return the
b, c put in, within a few standard errors.
"""

import numpy as np
import pytest

from taichi_seg.analysis.escape import (PAPER, ensemble_mean, escape_curve, fit_ensemble, fit_escape,
                                        fit_escape_shared, fit_exponential)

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
    t = np.linspace(0, 100, 41)
    fit = fit_escape(t, escape_curve(t, B, C, 60.0), n0=60.0)
    assert not fit.decays and fit.a0 < 0
    assert fit.b == pytest.approx(B, rel=1e-4)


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
