"""Diagnostics that tell the truth (issue 14): widened h, noise-dominated fits, the ends."""

import re
import warnings

import numpy as np
import pytest
from helpers import load_script

from sph3learn import Sph3learnWarning, ThirdDerivativeEstimator
from sph3learn.schemes.diagnostics import (
    END_DOUBT,
    END_VARIANCE,
    PROBES,
    end_doubt,
    end_zone,
    residual_structure,
)
from sph3learn.schemes.intervals import probes_dense_at_ends


def test_tiny_user_h_is_reported_as_used():
    """The issue's case: h = 1e-6 on 0.4 ms spacing; h_ said 1e-6 after widening."""
    rng = np.random.default_rng(0)
    t = np.arange(0, 1, 4e-4)
    y = np.sin(2 * np.pi * t) + 1e-4 * rng.standard_normal(len(t))
    with pytest.warns(Sph3learnWarning, match=r"h=1e-06 holds too few particles .* h_ reports"):
        est = ThirdDerivativeEstimator(h=1e-6, degree=6).fit(t, y)
    assert 1e-3 < est.h_ < 5e-3  # 7 particles of 0.4 ms (support 1.5 h): about 1.9e-3
    fine = ThirdDerivativeEstimator(h=0.05, degree=6).fit(t, y)
    assert fine.h_ == 0.05


def test_noise_dominated_fit_warns():
    rng = np.random.default_rng(1)
    x = np.sort(rng.uniform(0, 1, 300))
    with pytest.warns(Sph3learnWarning, match="noise-dominated everywhere"):
        ThirdDerivativeEstimator().fit(x, 1e-3 * rng.standard_normal(300))


def test_signal_is_not_noise_dominated():
    rng = np.random.default_rng(2)
    x = np.sort(rng.uniform(0, 1, 1000))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ThirdDerivativeEstimator().fit(x, np.sin(2 * np.pi * x) + 1e-3 * rng.standard_normal(1000))
    assert not [w for w in caught if "noise-dominated" in str(w.message)]


def test_end_zone_flags_high_variance_once_per_fit():
    rng = np.random.default_rng(3)
    x = np.sort(rng.uniform(0, 1, 1000))
    est = ThirdDerivativeEstimator().fit(
        x, np.sin(2 * np.pi * x) + 1e-3 * rng.standard_normal(1000)
    )
    left, right = est.end_zone_
    assert x[0] < left < 0.5 < right < x[-1]
    inner = x[(x > left + 0.05) & (x < right - 0.05)]
    with warnings.catch_warnings():
        warnings.simplefilter("error", Sph3learnWarning)
        _, std_in = est.predict(inner, return_std=True)  # inside: no warning
    with pytest.warns(Sph3learnWarning, match=r"queries lie within the ends' zone"):
        _, std_all = est.predict(x, return_std=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error", Sph3learnWarning)
        est.predict(x)  # once per fit
    out = (x < left) | (x > right)
    assert np.max(std_all[out] ** 2) > END_VARIANCE * np.median(std_in**2)


def test_ends_warn_only_where_their_band_reaches_far_from_the_estimate():
    """The end zone of a precise fit (its 95% interval reaching at most 10% of the typical
    |f'''| from predict's estimate there) is a fact end_zone_ reports, with no warning; a fit
    whose ends' interval reaches farther warns."""
    x = np.linspace(0.0, 1.0, 400)
    noise = np.random.default_rng(0).normal(size=400)
    precise = ThirdDerivativeEstimator().fit(x, x**5 + 1e-5 * noise)
    assert precise.end_zone_ is not None
    assert precise.model_.frame.diagnostics.end_doubt[0] < END_DOUBT  # measured 0.022
    with warnings.catch_warnings():
        warnings.simplefilter("error", Sph3learnWarning)
        precise.predict(x, return_std=True)
    loose = ThirdDerivativeEstimator().fit(x, np.sin(10 * x) + 1e-3 * noise)
    assert loose.model_.frame.diagnostics.end_doubt[0] > 20 * END_DOUBT  # measured 4.4
    with pytest.warns(Sph3learnWarning, match=r"the 95% interval reaches 4\.\d of the typical"):
        point = loose.predict(x)
    lo, hi = loose.predict_interval(x)
    left, right = loose.end_zone_
    ends = (x < left) | (x > right)
    reach = np.maximum(np.abs(hi - point), np.abs(point - lo))[ends]
    typical = np.mean(np.abs(point[(x > 0.25) & (x < 0.75)]))
    assert np.max(reach) > 20 * END_DOUBT * typical  # predict_interval itself says the same


def test_end_doubt_is_the_largest_reach_in_the_zone_per_the_interior_signal():
    x = np.linspace(0.0, 1.0, 9)
    values = np.array(
        [[5.0, 0.0], [2, 0], [1, 0], [-1, 0], [1, 0], [-1, 0], [1, 0], [2, 0], [3, 0]]
    )
    reach = np.full((9, 2), 0.01)
    reach[0], reach[8] = [0.5, 0.2], [0.05, 0.3]
    doubt = end_doubt(x, values, reach, (0.2, 0.85), np.array([False, False]))
    assert doubt[0] == pytest.approx(0.5) and doubt[1] == np.inf  # f''' = 0 has no size
    doubt = end_doubt(x, values, reach, (0.2, 0.85), np.array([False, True]))
    assert np.isnan(doubt[1])  # an exact or noise-dominated column is not judged
    assert end_doubt(x, values, reach, (0.0, 1.0), np.array([False, False])) is None


def test_a_fit_that_smooths_a_signal_away_leaves_structure_in_its_residuals():
    """White noise leaves |z| of order 1; an h far too wide for the signal leaves it in the
    residuals (z in the tens), and h='auto' warns where its own choice does that."""
    x = np.linspace(0.0, 1.0, 1000)
    y = np.sin(2 * np.pi * 4 * x) + 1e-3 * np.random.default_rng(1).normal(size=1000)
    good = ThirdDerivativeEstimator().fit(x, y)
    rho, z = residual_structure(good.model_.scheme)[:, 0]
    assert abs(z) < 4 and abs(rho) < 0.15
    wide = ThirdDerivativeEstimator(h=0.3, degree=4).fit(x, y)
    rho, z = residual_structure(wide.model_.scheme)[:, 0]
    assert z > 20 and rho > 0.7
    pulses = load_script("benchmarks/choice_cases.py").pulses(level=1e-3)
    with pytest.warns(Sph3learnWarning, match=r"the fit leaves structure in its residuals") as rec:
        auto = ThirdDerivativeEstimator().fit(pulses.x, pulses.f)
    message = next(str(w.message) for w in rec if "structure" in str(w.message))
    suggested = float(re.search(r"compare h=([0-9.e-]+), degree=10", message).group(1))
    inner = pulses.interior

    def error(est):
        return np.mean(np.abs(est.predict(pulses.x) - pulses.truth)[inner])

    remedy = ThirdDerivativeEstimator(h=suggested, degree=10).fit(pulses.x, pulses.f)
    assert error(remedy) < 0.5 * error(auto)  # the remedy it names helps: measured 0.34x


def test_exact_smooth_data_stay_silent():
    rng = np.random.default_rng(4)
    for x in (np.linspace(0, 1, 501), np.sort(rng.uniform(0, 1, 501))):
        with warnings.catch_warnings():
            warnings.simplefilter("error", Sph3learnWarning)
            est = ThirdDerivativeEstimator().fit(x, np.exp(x))
            est.predict(x)
            est.predict(x, return_std=True)
            est.predict_interval(x)
        assert est.end_zone_ is None


def test_probes_reach_both_ends_densely():
    idx = probes_dense_at_ends(100_000, PROBES)
    assert idx[0] == 0 and idx[-1] == 99_999
    assert np.all(np.diff(idx) > 0)
    assert {1, 99_998} <= set(idx.tolist())
    assert idx[8] < 100 and idx[-9] > 99_900  # packed towards the ends


def test_end_zone_from_variances():
    x = np.linspace(0.0, 1.0, 21)
    v = np.ones(21)
    v[:3] = [100.0, 20.0, 10.0]  # 10x is still inside
    v[-1] = 11.0
    (left, right), ratio = end_zone(x, v)
    assert (left, ratio) == (0.1, 100.0)
    assert right == pytest.approx(0.95)


@pytest.mark.parametrize(
    "case",
    ["exp grid", "sin random", "arctanh near its singular end", "fine then coarse"],
)
def test_expected_error_is_the_actual_error_or_a_bound(case):
    """Exact data: bandwidth_.expected_error against the 90% quantile of the error
    at the same 48 particles (it was up to 1e7x off).  benchmarks/expected_error.py:
    within 3x on 24 of 30 problems, the others over-estimates of at most 6.4x."""
    rng = np.random.default_rng(5)
    if case == "exp grid":
        x = np.linspace(0, 1, 1000)
        f, f3 = np.exp(x), np.exp(x)
    elif case == "sin random":
        x = np.sort(rng.uniform(0, 1, 1000))
        f, f3 = np.sin(2 * np.pi * x), -((2 * np.pi) ** 3) * np.cos(2 * np.pi * x)
    elif case == "arctanh near its singular end":
        x = np.linspace(0.1, 0.98, 5000)
        f, f3 = np.arctanh(x), (2 + 6 * x * x) / (1 - x * x) ** 3
    else:
        x = np.concatenate([np.linspace(0, 0.2, 400, endpoint=False), np.linspace(0.2, 1, 200)])
        u = x / 0.2
        f, f3 = np.exp(-u * u), (-8 * u**3 + 12 * u) * np.exp(-u * u) / 0.2**3
    est = ThirdDerivativeEstimator().fit(x, f)
    idx = np.unique(np.linspace(0, len(x) - 1, 48).round().astype(np.intp))
    error = np.abs(est.predict(x) - f3)[idx]  # predict at every particle, as users do
    actual = np.quantile(error, 0.9, method="higher")
    assert actual / 3 <= est.bandwidth_.expected_error <= 8 * actual


def test_profile_of_columns_with_a_constant_h_group():
    """A column whose h is constant beside columns with h(x): h_profile_ raised a
    TypeError ('float' object is not subscriptable)."""
    rng = np.random.default_rng(0)
    x = np.linspace(0, 1, 300)
    f = np.column_stack([np.sin(2 * np.pi * x), np.exp(x), np.sin(6 * x)])
    f = f + 1e-3 * rng.standard_normal((300, 3))
    est = ThirdDerivativeEstimator().fit(x, f)
    knots, h = est.h_profile_
    assert h.shape == (len(knots), 3)
    for c in range(3):
        alone = ThirdDerivativeEstimator().fit(x, f[:, c])
        if alone.h_profile_ is None:
            np.testing.assert_allclose(h[:, c], alone.h_)
        else:
            k1, h1 = alone.h_profile_
            np.testing.assert_allclose(h[:, c], np.interp(knots, k1, h1), rtol=1e-12)


def test_an_exact_column_beside_a_noisy_one_raises_no_doubt():
    """Its residuals are the fit's truncation, correlated by nature, and its ends have no
    noise: neither the structure test nor the ends' doubt judges it."""
    rng = np.random.default_rng(0)
    x = np.sort(rng.uniform(0.0, 1.0, 400))
    y = np.column_stack([x**3, np.full(400, 2.0), np.sin(3 * x) + 0.01 * rng.normal(size=400)])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        est = ThirdDerivativeEstimator().fit(x, y)
    assert not [w for w in caught if "structure" in str(w.message)]
    assert est.noise_std_[0] == est.noise_std_[1] == 0.0  # a constant is not rounded noise
    diag = est.model_.frame.diagnostics
    assert np.all(np.isnan(diag.structure[:, :2])) and np.isfinite(diag.structure[1, 2])
    if diag.end_doubt is not None:
        assert np.all(np.isnan(diag.end_doubt[:2]))
