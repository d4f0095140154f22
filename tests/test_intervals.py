"""Bias-corrected intervals (issue 14): centred on the degree-(p + 2) fit, they cover."""

import warnings

import numpy as np
import pytest

from sph3learn import Sph3learnWarning, ThirdDerivativeEstimator
from sph3learn.local.window1d import corrected_1d
from sph3learn.schemes.intervals import RAISE, bias_corrected

Z95 = 1.959963984540054


def noisy_sin(n, sigma, seed, layout="iid"):
    rng = np.random.default_rng(seed)
    x = np.sort(rng.uniform(0, 1, n)) if layout == "iid" else np.linspace(0, 1, n)
    return x, np.sin(2 * np.pi * x) + sigma * rng.standard_normal(n)


def sin3(x):
    return -((2 * np.pi) ** 3) * np.cos(2 * np.pi * x)


def test_fixed_setting_interval_is_the_raised_fit_and_its_noise():
    x, y = noisy_sin(400, 1e-3, 0)
    est = ThirdDerivativeEstimator(h=0.2, degree=6).fit(x, y)
    q = np.array([x[0], 0.1, 0.5, 0.93])
    lo, hi = est.predict_interval(q)
    ref = corrected_1d(x, y[:, None], q, 0.2, 6 + RAISE, need_norm=True)
    # the same fit (predict's anchored evaluation blends nearby fits: 1e-4 apart)
    np.testing.assert_allclose((lo + hi) / 2, ref.values[:, 0, 0], rtol=1e-3)
    half = Z95 * est.noise_std_ * ref.weight_norm[:, 0]
    np.testing.assert_allclose((hi - lo) / 2, half, rtol=3e-2)
    lo90, hi90 = est.predict_interval(q, level=0.9)
    np.testing.assert_allclose((hi90 - lo90) / (hi - lo), 1.6448536269514722 / Z95, rtol=1e-12)


def test_a_global_fit_band_also_reaches_the_point_estimate():
    """At h = half the span (no wider window to reveal theta_q's bias) the band is widened
    by |theta_p - theta_q| wherever that gap exceeds se_q; one rung below it stays the RBC
    band."""
    x = np.linspace(0.0, 1.0, 400)
    y = np.exp(x) + 1e-3 * np.random.default_rng(0).normal(size=400)
    q = np.linspace(0.05, 0.95, 9)
    wide = ThirdDerivativeEstimator(h=0.5, degree=4).fit(x, y)
    lo, hi = wide.predict_interval(q)
    raised = corrected_1d(x, y[:, None], q, 0.5, 4 + RAISE, need_norm=True)
    ref = raised.values[:, 0, 0]
    se = wide.noise_std_ * raised.weight_norm[:, 0]
    gap = np.abs(wide.predict(q) - ref)
    assert np.any(gap > se) and np.any(gap < se)  # both cases are exercised
    expected = Z95 * se + np.where(gap > se, gap, 0.0)
    np.testing.assert_allclose((lo + hi) / 2, ref, rtol=1e-3)
    np.testing.assert_allclose((hi - lo) / 2, expected, rtol=3e-2)
    narrower = ThirdDerivativeEstimator(h=0.45, degree=4).fit(x, y)
    lo, hi = narrower.predict_interval(q)
    raised = corrected_1d(x, y[:, None], q, 0.45, 4 + RAISE, need_norm=True)
    np.testing.assert_allclose(
        (hi - lo) / 2, Z95 * narrower.noise_std_ * raised.weight_norm[:, 0], rtol=3e-2
    )


def test_auto_interval_covers_where_the_variance_only_band_does_not():
    """Pooled over 12 draws: nominal 95%; the variance-only band is far below."""
    inside, var_inside = [], []
    for seed in range(12):
        x, y = noisy_sin(1000, 1e-3, seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Sph3learnWarning)
            est = ThirdDerivativeEstimator().fit(x, y)
            q = x[::10]
            lo, hi = est.predict_interval(q)
            value, std = est.predict(q, return_std=True)
        truth = sin3(q)
        inside += list((truth >= lo) & (truth <= hi))
        var_inside += list(np.abs(value - truth) <= Z95 * std)
    assert 0.9 <= np.mean(inside) <= 0.99
    assert np.mean(var_inside) < 0.8


def test_interval_on_exact_data_is_a_tight_bound():
    x = np.linspace(0, 1, 501)
    est = ThirdDerivativeEstimator().fit(x, np.exp(x))
    with warnings.catch_warnings():
        warnings.simplefilter("error", Sph3learnWarning)
        lo, hi = est.predict_interval(x)
    value = est.predict(x)
    np.testing.assert_allclose((lo + hi) / 2, value, rtol=1e-14)  # centred on predict
    assert np.mean((np.exp(x) >= lo) & (np.exp(x) <= hi)) >= 0.85
    assert np.max(hi - lo) < 3e-8


def test_columns_get_their_own_width():
    rng = np.random.default_rng(3)
    x = np.sort(rng.uniform(0, 1, 600))
    base = np.sin(2 * np.pi * x)
    y = np.column_stack(
        [base + 1e-4 * rng.standard_normal(600), base + 1e-2 * rng.standard_normal(600)]
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Sph3learnWarning)
        est = ThirdDerivativeEstimator().fit(x, y)
        lo, hi = est.predict_interval(x[::20])
    assert lo.shape == hi.shape == (30, 2)
    assert np.all(hi >= lo)
    assert np.median((hi - lo)[:, 1]) > 10 * np.median((hi - lo)[:, 0])
    truth = sin3(x[::20])
    assert np.mean((truth >= lo[:, 1]) & (truth <= hi[:, 1])) >= 0.8


@pytest.mark.parametrize(("n", "draws"), [(200, 20), (1000, 10)])
def test_heteroscedastic_halves_cover(n, draws):
    """sd rising 10x across [0, 1]: each half near 95% (per-particle noise in the error;
    at n = 200 the short running median of sigma(x): the noisy half covered 0.82)."""
    cover = {"quiet": [], "noisy": []}
    for seed in range(draws):
        rng = np.random.default_rng(seed)
        x = np.sort(rng.uniform(0, 1, n))
        y = np.sin(2 * np.pi * x) + 1e-3 * 10 ** (x - 0.5) * rng.standard_normal(n)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Sph3learnWarning)
            est = ThirdDerivativeEstimator().fit(x, y)
            lo, hi = est.predict_interval(x[::5])
        ok = (sin3(x[::5]) >= lo) & (sin3(x[::5]) <= hi)
        cover["quiet"] += list(ok[x[::5] < 0.5])
        cover["noisy"] += list(ok[x[::5] >= 0.5])
    for half in cover.values():
        assert 0.88 <= np.mean(half) <= 0.995


def test_nd_interval_covers():
    inside = []
    for seed in range(3):
        rng = np.random.default_rng(seed)
        X = rng.uniform(0, 1, (1500, 2))
        y = np.sin(2 * X[:, 0]) * np.cos(X[:, 1]) + 1e-3 * rng.standard_normal(1500)
        est = ThirdDerivativeEstimator().fit(X, y)
        q = rng.uniform(0.15, 0.85, (30, 2))
        lo, hi = est.predict_interval(q)
        truth = -8 * np.cos(2 * q[:, 0]) * np.cos(q[:, 1])
        inside += list((truth >= lo) & (truth <= hi))
    assert np.mean(inside) >= 0.85


def test_raised_scheme_keeps_h_and_adds_two_degrees():
    x, y = noisy_sin(300, 1e-3, 1)
    est = ThirdDerivativeEstimator(h=0.15, degree=5).fit(x, y)
    raised = bias_corrected(est.scheme_)
    assert (raised.h, raised.degree, raised.user_h) == (0.15, 7, False)
    assert est.scheme_.degree == 5  # the fitted scheme is untouched


@pytest.mark.parametrize("level", [0.0, 1.0, 1.5, -0.1, "high", True])
def test_bad_level_is_named(level):
    x, y = noisy_sin(100, 1e-3, 2)
    est = ThirdDerivativeEstimator(h=0.3, degree=4).fit(x, y)
    with pytest.raises(ValueError, match="level must"):
        est.predict_interval(x[:3], level=level)


def test_queries_outside_are_refused():
    x, y = noisy_sin(100, 1e-3, 2)
    est = ThirdDerivativeEstimator(h=0.3, degree=4).fit(x, y)
    with pytest.raises(ValueError, match="outside"):
        est.predict_interval([2.0])


@pytest.mark.parametrize("scheme", ["trapezoid", "simpson", "cspm"])
def test_paper_schemes_get_the_corrected_fits_interval(scheme):
    """The paper's schemes (and CSPM, whose weights carry no norms) on exact data: the
    bound around their own estimate holds the truth (it raised for CSPM)."""
    x = (
        np.linspace(0, 1, 101)
        if scheme != "cspm"
        else np.sort(np.random.default_rng(6).uniform(0, 1, 200))
    )
    est = ThirdDerivativeEstimator(scheme=scheme, h=0.1 if scheme == "cspm" else "auto")
    est.fit(x, np.exp(x))
    q = x[30:40]
    lo, hi = est.predict_interval(q)
    np.testing.assert_allclose((lo + hi) / 2, est.predict(q), rtol=1e-12)
    assert np.all((np.exp(q) >= lo) & (np.exp(q) <= hi))


def test_a_capped_column_does_not_widen_another_columns_band():
    """Columns that chose apart: the global fit of one (h at half the span) widens only its
    own band; the other's equals its band fitted alone."""
    rng = np.random.default_rng(0)
    x = np.sort(rng.uniform(0.0, 1.0, 400))
    wide = np.sin(3 * x) + 0.1 * rng.normal(size=400)  # noisy: h reaches the cap
    sharp = np.tanh(8 * (x - 0.5)) + 1e-3 * rng.normal(size=400)
    q = np.linspace(0.05, 0.95, 20)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Sph3learnWarning)
        both = ThirdDerivativeEstimator().fit(x, np.column_stack([wide, sharp]))
        alone = ThirdDerivativeEstimator().fit(x, sharp)
    assert both.h_[0] > 0.49 and both.h_[1] < 0.2
    lo, hi = both.predict_interval(q)
    lo1, hi1 = alone.predict_interval(q)
    np.testing.assert_allclose(hi[:, 1] - lo[:, 1], hi1 - lo1, rtol=1e-9)


def test_an_exact_column_beside_a_noisy_one_gets_the_exact_bound():
    """Its noise profile's rounding-level running value (about 4e-16) made it a noisy
    column, whose band of a few ulps held the truth at 75% of the points."""
    rng = np.random.default_rng(0)
    x = np.sort(rng.uniform(0.0, 1.0, 400))
    y = np.column_stack([x**3, np.sin(3 * x) + 0.01 * rng.normal(size=400)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Sph3learnWarning)
        est = ThirdDerivativeEstimator().fit(x, y)
    assert est.noise_std_[0] == 0.0
    q = np.linspace(x[0], x[-1], 200)
    lo, hi = est.predict_interval(q)
    assert np.mean((lo[:, 0] <= 6.0) & (6.0 <= hi[:, 0])) >= 0.9  # measured 0.955
