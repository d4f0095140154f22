"""Issue 13: the adaptive automatic choice on noisy 1-D data (h(x), degree per knot, per column).

The cases come from ``tests/auto_cases.py`` (the scoreboard
``benchmarks/auto_reproducers.py`` runs all of them); the bounds are the
measured levels with a margin, each against a number that could be wrong.
"""

import warnings

import numpy as np
import pytest
from auto_cases import CASES, heavy_tails

from sph3learn import ThirdDerivativeEstimator
from sph3learn.exceptions import Sph3learnWarning
from sph3learn.local.window1d import corrected_1d


def _rel(est, truth):
    return float(np.mean(np.abs(est - truth)) / np.mean(np.abs(truth)))


def _auto(case, **params):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Sph3learnWarning)
        est = ThirdDerivativeEstimator(**params).fit(case.x, case.f)
    m = case.score_mask
    return est, _rel(est.predict(case.x[m]), case.truth[m])


def _best_global(case, degrees=(4, 6, 8, 10), count=12):
    """Best single fixed (h, degree) in hindsight, on the scored points."""
    x, f, m = case.x, case.f, case.score_mask
    order = np.argsort(x)
    xs, fs = x[order], f[order]
    span = xs[-1] - xs[0]
    best = np.inf
    for h in np.geomspace(4 * span / len(xs), 0.5 * span, count):
        for p in degrees:
            v = corrected_1d(xs, fs[:, None], x[m], h, p).values[:, 0, 0]
            best = min(best, _rel(v, case.truth[m]))
    return best


def test_many_columns_get_the_choice_each_would_get_alone():
    # k = 100 columns of sin 2 pi x + noise 1e-3 (issue: the joint rule gave h_ = 0.022
    # and a median error of 19.6); now each column's choice is its own
    case = CASES["many_columns_k100"]()
    est, _ = _auto(case)
    joint = est.predict(case.x)
    singles = np.column_stack(
        [ThirdDerivativeEstimator().fit(case.x, case.f[:, c]).predict(case.x) for c in range(100)]
    )
    np.testing.assert_allclose(joint, singles, rtol=1e-9, atol=1e-9 * np.abs(singles).max())
    errors = [_rel(joint[:, c], case.truth[:, c]) for c in range(100)]
    assert np.median(errors) < 0.1  # measured 0.065 (joint rule: 19.6)
    assert np.ndim(est.h_) == 1 and len(est.h_) == 100


def test_localized_pulse_beats_the_best_global_setting():
    # one soliton on linspace(-30, 30, 512), noise 5e-4: the flat tails no longer
    # outvote the pulse (issue: the global rule got 0.92; measured now 0.11 against
    # the best global fixed setting's 0.22)
    case = CASES["soliton"]()
    est, err = _auto(case)
    assert err <= 0.6 * _best_global(case)
    knots, h = est.h_profile_
    near = np.abs(knots) < 3
    assert h[near].max() < h[~near].max()  # narrower windows at the pulse than in the tails


@pytest.mark.parametrize("name", ["heavy_tails_outliers", "student_t2_s0", "student_t2_s3"])
def test_heavy_tails_do_not_collapse_h(name):
    # 1% outliers of 50 sigma, Student-t(2) noise: the pre-fit clip keeps h wide
    # (issue: h collapsed to 0.02-0.05 and the error was 16-75x nprobust's);
    # measured 2.2x, 1.8x, 1.4x the best fixed setting in hindsight
    case = CASES[name]()
    est, err = _auto(case)
    assert est.h_ >= 0.2
    assert err <= 3 * _best_global(case)


def test_outliers_cost_little_against_the_outlier_free_fit():
    # 1% of the samples 50 sigma off, 4 draws, each against the same draw without them
    # (issue: within 1.5x); measured 1.50, 0.98, 1.00, 0.83
    ratios = []
    for seed in range(4):
        case = heavy_tails("outliers", seed)
        rng = np.random.default_rng(seed)  # the case's Gaussian draw, without outliers
        clean = np.sin(2 * np.pi * case.x) + 1e-3 * rng.standard_normal(len(case.x))
        _, with_outliers = _auto(case)
        free = _rel(ThirdDerivativeEstimator().fit(case.x, clean).predict(case.x), case.truth)
        ratios.append(with_outliers / free)
    assert np.median(ratios) <= 1.1
    assert max(ratios) <= 1.6


def test_clipping_warns_and_can_be_switched_off():
    case = CASES["heavy_tails_outliers"]()
    with pytest.warns(Sph3learnWarning, match="clipped as outliers"):
        clipped = ThirdDerivativeEstimator().fit(case.x, case.f)
    with warnings.catch_warnings():
        warnings.simplefilter("error", Sph3learnWarning)
        kept = ThirdDerivativeEstimator(outliers="keep").fit(case.x, case.f)
    # every sample as given, and sigma(x) / return_std count the outliers' spread
    np.testing.assert_array_equal(kept.particles_.f[:, 0], case.f)  # x is a sorted grid
    assert not np.array_equal(clipped.particles_.f, kept.particles_.f)
    assert kept.noise_std_ > 3 * clipped.noise_std_  # measured 6.6e-3 against 1.2e-3
    _, s_kept = kept.predict(case.x[::50], return_std=True)
    _, s_clip = clipped.predict(case.x[::50], return_std=True)
    assert np.median(s_kept) > np.median(s_clip)


def test_gaussian_noise_is_not_clipped_with_a_warning():
    x = np.linspace(0, 1, 2000)
    y = np.sin(2 * np.pi * x) + 1e-3 * np.random.default_rng(3).standard_normal(2000)
    with warnings.catch_warnings():
        warnings.simplefilter("error", Sph3learnWarning)
        ThirdDerivativeEstimator().fit(x, y)


def test_heteroscedastic_noise_stays_near_the_best_setting():
    case = CASES["heteroscedastic"]()
    _, err = _auto(case)
    assert err <= 2 * _best_global(case)  # measured 1.6x (issue: one global sigma)


def test_global_option_keeps_one_h():
    case = CASES["many_columns_k10"]()
    est, _ = _auto(case, adapt="global")
    assert np.ndim(est.h_) == 0 and est.h_profile_ is None


def test_degree_blend_weights_match_predict():
    # a local choice with several degrees: the transformer's weight map equals predict
    x = np.linspace(0, 1, 400)
    y = np.sin(2 * np.pi * x) + 1e-3 * np.random.default_rng(4).standard_normal(400)
    est = ThirdDerivativeEstimator().fit(x, y)
    scheme = est.scheme_
    assert len(getattr(scheme, "parts", [])) > 1
    q = np.linspace(0, 1, 57)
    W = scheme.weights(q[:, None], np.array([3])).matrix()
    np.testing.assert_allclose(W @ est.particles_.f[:, 0], est.predict(q), rtol=1e-9, atol=1e-6)


def test_return_std_per_column_with_column_groups():
    case = CASES["many_columns_k10"]()
    est, _ = _auto(case)
    m, s = est.predict(case.x[::20], return_std=True)
    assert m.shape == s.shape == (len(case.x[::20]), 10)
    single = ThirdDerivativeEstimator().fit(case.x, case.f[:, 3])
    _, s3 = single.predict(case.x[::20], return_std=True)
    np.testing.assert_allclose(s[:, 3], s3, rtol=1e-9)


# ---------------------------------------------------------------- exact data
@pytest.mark.parametrize(
    ("name", "ratio"),
    [("oscillation", 2.0), ("narrow_bump", 2.0)],
)
def test_exact_data_follow_fine_structure(name, ratio):
    # 20 samples per period / a bump 5 samples wide: at wide windows every degree
    # agrees on a smooth, wrong value; the window's own misfit now counts as error
    # (issue: relative MAE 1.0 on both; measured 0.04x and 1.5x the best fixed setting)
    case = CASES[name]()
    _, err = _auto(case)
    assert err <= ratio * _best_global(case, degrees=(8, 10, 12), count=16)


@pytest.mark.parametrize(("name", "bound"), [("arctanh", 1e-6), ("gaps", 1e-3)])
def test_exact_data_near_a_singular_end_or_across_a_gap(name, bound):
    # issue: 186 (arctanh at x = 0.1) and 1.0 (two blocks 100 apart, h_ = 51);
    # measured 5.5e-8 and 8.3e-5 -- far better, still above the best fixed
    # setting in hindsight (1.6e-10, 3.5e-10): one global h for both parts
    case = CASES[name]()
    _, err = _auto(case)
    assert err <= bound


def test_float32_samples_are_read_as_rounding_noise():
    # a cubic computed in float32 (issue: 195% of scale); sigma(x) follows the rounding
    case = CASES["float32"]()
    _, err = _auto(case)
    assert err <= 1e-4  # measured 2.4e-7


def test_undersampled_oscillation_reads_its_noise_and_follows_the_signal():
    # 3 sin 2 pi x with 6 samples per period, sigma = 0.3: the pilots read the signal as
    # noise (3.7) and the fit returned f''' ~ 0 (error 1) with a warning; the differences
    # of orders 6-8 read the noise (selection.differences), and the references that miss
    # the data give way (selection.local.reference_levels)
    case = CASES["undersampled_periodic"]()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        est = ThirdDerivativeEstimator().fit(case.x, case.f)
        value = est.predict(case.x)
    assert abs(est.noise_std_ / 0.3 - 1) < 0.2  # measured 0.329
    assert not [w for w in caught if "correlated" in str(w.message)]
    error = np.mean(np.abs(value - case.truth)) / np.mean(np.abs(case.truth))
    assert error < 0.3  # measured 0.22; the best fixed setting in hindsight 0.24


def test_exact_samples_no_setting_resolves_are_reported():
    # findiff's fine-then-coarse grid (spacing 0.05, then 1): exact data the choice cannot
    # resolve with one h (errors 1.1 and 5.5 on the two parts); the measured error says so
    case = CASES["fine_then_coarse_fine"]()
    with pytest.warns(Sph3learnWarning, match="found no setting that resolves"):
        est = ThirdDerivativeEstimator().fit(case.x, case.f)
    assert est.noise_std_ == 0.0
    # and a resolved exact fit stays silent: its measured error is ~1e-8 of |f'''|
    case = CASES["oscillation"]()
    with warnings.catch_warnings():
        warnings.simplefilter("error", Sph3learnWarning)
        ThirdDerivativeEstimator().fit(case.x, case.f)


def test_noisy_nd_columns_choose_their_own_neighbourhood():
    # two 2-D fields of different scales and noise 1e-3: each column's K is the one it
    # gets alone (joint, the rougher field set K for both)
    rng = np.random.default_rng(0)
    X = rng.uniform(size=(3000, 2))
    smooth = np.sin(2 * X[:, 0]) * np.cos(3 * X[:, 1])
    rough = np.sin(8 * X[:, 0]) * np.cos(6 * X[:, 1])
    Y = np.column_stack([smooth, rough]) + 1e-3 * rng.normal(size=(3000, 2))
    est = ThirdDerivativeEstimator().fit(X, Y)
    joint = est.predict_partials(X[::60])
    for c in range(2):
        alone = ThirdDerivativeEstimator().fit(X, Y[:, c])
        assert est.neighbours_[c] == alone.neighbours_
        np.testing.assert_allclose(joint[..., c], alone.predict_partials(X[::60]), rtol=1e-12)
    assert est.neighbours_[0] > 2 * est.neighbours_[1]  # measured 1817 against 489


def test_lower_derivatives_and_score_work_on_the_local_choice():
    # the default fit of noisy 1-D data is a blend of degrees (or a group per column):
    # predict_derivatives and score must serve it as they serve one setting
    x = np.linspace(0, 1, 400)
    y = np.sin(6 * x) + 1e-3 * np.random.default_rng(0).normal(size=400)
    est = ThirdDerivativeEstimator().fit(x, y)
    d = est.predict_derivatives(x[50:-50:50])
    q = x[50:-50:50]
    np.testing.assert_allclose(d[:, 0], np.sin(6 * q), atol=1e-3)
    np.testing.assert_allclose(d[:, 1], 6 * np.cos(6 * q), atol=0.1)  # h is tuned for f'''
    np.testing.assert_allclose(d[:, 3], est.predict(q), rtol=1e-12)
    assert est.score(x, y) > 0.999
    both = ThirdDerivativeEstimator().fit(x, np.column_stack([y, 2 * y]))
    assert both.predict_derivatives(q).shape == (len(q), 4, 2)
