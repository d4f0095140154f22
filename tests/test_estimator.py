"""ThirdDerivativeEstimator: defaults' accuracy targets, bad input, scikit-learn basics."""

import pickle

import numpy as np
import pandas as pd
import pytest
from sklearn.base import clone
from sklearn.exceptions import NotFittedError

from sph3learn import ThirdDerivativeEstimator

FUNCS = {"exp": (np.exp, np.exp), "sin": (np.sin, lambda x: -np.cos(x))}


@pytest.mark.parametrize("name", ["exp", "sin"])
def test_default_on_51_iid_particles_reaches_1e_8(name):
    f, f3 = FUNCS[name]
    maes = []
    for seed in range(20):
        x = np.sort(np.random.default_rng(seed).uniform(0, 1, 51))
        est = ThirdDerivativeEstimator().fit(x, f(x))
        maes.append(np.abs(est.predict(x) - f3(x)).mean())
    assert np.median(maes) <= 1e-8


@pytest.mark.parametrize("name", ["exp", "sin"])
def test_default_on_51_grid_points_beats_findiff_best(name):
    # findiff's most accurate acc on this grid gives about 9e-10 for exp (issue 3)
    f, f3 = FUNCS[name]
    x = np.linspace(0, 1, 51)
    err = np.abs(ThirdDerivativeEstimator().fit(x, f(x)).predict(x) - f3(x))
    assert err.mean() <= 9e-10 and np.all(np.isfinite(err))


def test_limited_smoothness_converges_without_oscillating():
    f = lambda x: np.abs(x - 0.5) ** 4.5  # noqa: E731
    f3 = lambda x: 4.5 * 3.5 * 2.5 * np.abs(x - 0.5) ** 1.5 * np.sign(x - 0.5)  # noqa: E731
    maxes, means = [], []
    for n in (100, 400, 1600):
        x = np.sort(np.random.default_rng(0).uniform(0, 1, n))
        err = np.abs(ThirdDerivativeEstimator().fit(x, f(x)).predict(x) - f3(x))
        maxes.append(err.max())
        means.append(err.mean())
    assert maxes[0] > maxes[1] > maxes[2] and maxes[2] < 1e-3
    assert means[0] > means[1] > means[2] and means[2] < 1e-5


def test_cubic_is_exact_for_every_scheme(rng):
    x = np.linspace(0, 1, 41)
    xr = np.sort(rng.uniform(0, 1, 60))
    f = lambda t: 2 - t + 3 * t**2 - 1.5 * t**3  # noqa: E731
    for scheme in ("trapezoid", "simpson"):
        est = ThirdDerivativeEstimator(scheme=scheme, boundary="corrected").fit(x, f(x))
        np.testing.assert_allclose(est.predict(x), -9.0, rtol=1e-9)
    for xs in (x, xr):
        for scheme in ("corrected", "cspm"):
            est = ThirdDerivativeEstimator(scheme=scheme).fit(xs, f(xs))
            np.testing.assert_allclose(est.predict(xs), -9.0, rtol=1e-8)


BAD_FIT = [
    (dict(X=[0.0, np.nan, 1.0], y=[1, 2, 3]), r"X contains NaN \(first at row 1\)"),
    (dict(X=[0.0, np.inf, 1.0], y=[1, 2, 3]), r"X contains inf"),
    (dict(X=np.arange(5.0), y=[1, 2, np.nan, 4, 5]), r"y contains NaN .*nan_policy='omit'"),
    (dict(X=np.arange(5.0), y=np.arange(4.0)), r"length mismatch: X has 5 points but y has 4"),
    (dict(X=[], y=[]), r"X is empty"),
    (dict(X=np.arange(5.0), y=list("abcde")), r"y must be numeric"),
    (
        dict(X=np.random.default_rng(0).uniform(size=(5, 2)), y=np.arange(5.0)),
        r"too few particles: a degree-3 fit in 2 dimensions needs at least 10 distinct points",
    ),
    (dict(X=np.arange(3.0), y=np.arange(3.0)), r"too few particles"),
    (dict(X=np.zeros((4, 1, 1)), y=np.arange(4.0)), r"X must have shape"),
]


@pytest.mark.parametrize("kwargs,match", BAD_FIT)
def test_bad_fit_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ThirdDerivativeEstimator().fit(kwargs["X"], kwargs["y"])


BAD_PARAMS = [
    (dict(h=0.0), r"h must be a positive finite number, got 0\.0"),
    (dict(h=-1), r"h must be a positive finite number"),
    (dict(h="wide"), r"h must be a positive number or 'auto' .*got 'wide'"),
    (dict(h=np.nan), r"h must be a positive finite number"),
    (dict(scheme="euler"), r"unknown scheme 'euler'; choose one of corrected, trapezoid"),
    (dict(degree=2), r"degree must be between 3 and 15"),
    (dict(degree=4.5), r"degree must be an integer or 'auto'"),
    (dict(window="box"), r"unknown window 'box'"),
    (dict(boundary="clip"), r"unknown boundary 'clip'"),
    (dict(derivative_kernel="x"), r"unknown derivative_kernel 'x'"),
    (dict(nan_policy="drop"), r"unknown nan_policy 'drop'"),
]


@pytest.mark.parametrize("params,match", BAD_PARAMS)
def test_bad_parameters(params, match):
    x = np.linspace(0, 1, 30)
    with pytest.raises(ValueError, match=match):
        ThirdDerivativeEstimator(**params).fit(x, x**3)


def test_bad_queries():
    x = np.linspace(0, 1, 30)
    est = ThirdDerivativeEstimator().fit(x, x**3)
    with pytest.raises(ValueError, match=r"1 query point\(s\) lie outside the fitted data range"):
        est.predict([0.5, 1.2])
    with pytest.raises(ValueError, match=r"X contains NaN"):
        est.predict([0.5, np.nan])
    with pytest.raises(ValueError, match=r"X has 2 features, but the estimator was fitted with 1"):
        est.predict(np.ones((3, 2)) * 0.5)


def test_nan_policy_omit_leaves_samples_out():
    x = np.linspace(0, 1, 40)
    y = x**3
    y[[3, 17]] = np.nan
    est = ThirdDerivativeEstimator(nan_policy="omit").fit(x, y)
    assert est.particles_.n == 38
    np.testing.assert_allclose(est.predict(x), 6.0, rtol=1e-8)


def test_duplicates_are_merged_by_averaging():
    x = np.array([0.0, 0.1, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0])
    y = x**3
    y[1], y[2] = y[1] - 0.5, y[2] + 0.5
    est = ThirdDerivativeEstimator(h=0.5, degree=4).fit(x, y)
    assert est.particles_.n == 11 and est.particles_.n_merged == 1
    np.testing.assert_allclose(est.predict([0.5]), 6.0, rtol=1e-8)


def test_input_order_and_containers_do_not_matter(rng):
    x = rng.uniform(0, 1, 80)
    y = np.sin(4 * x)
    order = rng.permutation(80)
    q = np.linspace(x.min(), x.max(), 7)
    a = ThirdDerivativeEstimator().fit(x, y).predict(q)
    b = ThirdDerivativeEstimator().fit(x[order], y[order]).predict(q)
    c = ThirdDerivativeEstimator().fit(pd.DataFrame({"t": x}), pd.Series(y)).predict(q[:, None])
    d = ThirdDerivativeEstimator().fit(list(x), list(y)).predict(list(q))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    np.testing.assert_array_equal(a, d)


def test_inputs_are_not_modified(rng):
    x = rng.uniform(0, 1, 50)
    y = np.cos(x)
    x0, y0 = x.copy(), y.copy()
    ThirdDerivativeEstimator().fit(x, y).predict(x)
    np.testing.assert_array_equal(x, x0)
    np.testing.assert_array_equal(y, y0)


def test_sklearn_basics():
    x = np.linspace(0, 1, 40)
    est = ThirdDerivativeEstimator(h=0.3, degree=6)
    with pytest.raises(NotFittedError):
        est.predict([0.5])
    assert clone(est).get_params() == est.get_params()
    est.set_params(h=0.25)
    assert est.get_params()["h"] == 0.25
    est.fit(pd.DataFrame({"x": x}), np.sin(x))
    assert list(est.feature_names_in_) == ["x"] and est.n_features_in_ == 1
    again = pickle.loads(pickle.dumps(est))
    np.testing.assert_array_equal(again.predict(x[:, None]), est.predict(x[:, None]))
    assert est.h_ == 0.25 and est.degree_ == 6
