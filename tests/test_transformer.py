"""ThirdDerivativeTransformer: rows are signals at shared coordinates."""

import pickle
import warnings

import numpy as np
import pandas as pd
import pytest
from scipy import sparse
from sklearn.base import clone
from sklearn.cross_decomposition import PLSRegression
from sklearn.model_selection import GridSearchCV
from sklearn.pipeline import make_pipeline
from sklearn.utils.estimator_checks import parametrize_with_checks

from sph3learn import (
    Sph3learnWarning,
    ThirdDerivativeEstimator,
    ThirdDerivativeTransformer,
    third_derivative,
)

TOO_FEW = "sklearn's check data has 2-3 features; a third derivative needs >= 4 coordinates"
EXPECTED_FAILED = {
    name: TOO_FEW
    for name in [
        "check_fit_score_takes_y",
        "check_estimators_overwrite_params",
        "check_dont_overwrite_parameters",
        "check_estimators_fit_returns_self",
        "check_readonly_memmap_input",
        "check_pipeline_consistency",
        "check_estimators_nan_inf",
        "check_estimators_pickle",
        "check_f_contiguous_array_estimator",
        "check_transformer_data_not_an_array",
        "check_transformer_general",
        "check_transformer_preserve_dtypes",
        "check_methods_sample_order_invariance",
        "check_methods_subset_invariance",
        "check_dict_unchanged",
        "check_fit_idempotent",
        "check_fit_check_is_fitted",
        "check_n_features_in",
        "check_fit2d_predict1d",
    ]
}
AUTO_TOO_FEW = "sklearn's check data has 4-5 features; h='auto' needs >= 14 coordinates"
EXPECTED_FAILED_AUTO = {
    **EXPECTED_FAILED,
}


def _expected(est):
    return EXPECTED_FAILED_AUTO if est.h == "auto" else EXPECTED_FAILED


@parametrize_with_checks(
    [ThirdDerivativeTransformer(), ThirdDerivativeTransformer(h=1.5, degree=3)],
    expected_failed_checks=_expected,
)
def test_sklearn_compatible(estimator, check):
    check(estimator)


@pytest.fixture
def signals():
    x = np.sort(np.random.default_rng(0).uniform(0, 2, 60))  # non-uniform
    coef = np.array([[1.0, 0.0, 0.0, 0.0], [-2.0, 1.0, 3.0, 5.0], [0.5, -1.0, 0.0, 2.0]])
    X = coef @ np.stack([x**3, x**2, x, np.ones_like(x)])
    return x, X, 6 * coef[:, 0]


def test_exact_on_cubics_nonuniform(signals):
    x, X, d3 = signals
    t = ThirdDerivativeTransformer(x=x).fit(X)
    out = t.transform(X)
    assert out.shape == X.shape
    np.testing.assert_allclose(out, np.repeat(d3[:, None], len(x), axis=1), atol=1e-7)
    assert sparse.issparse(t.weights_) and t.weights_.shape == (60, 60)
    local = ThirdDerivativeTransformer(x=x, h=0.3, degree=4).fit(X)
    assert local.weights_.nnz < 60 * 30  # local windows, not dense
    np.testing.assert_allclose(local.transform(X)[:, 0], d3, atol=1e-7)


def test_matches_estimator_row_by_row(signals):
    x, _, _ = signals
    X = np.stack([np.sin(3 * x), np.exp(x)])
    t = ThirdDerivativeTransformer(x=x, h=0.5, degree=6).fit(X)
    for row, out in zip(X, t.transform(X)):
        ref = ThirdDerivativeEstimator(h=0.5, degree=6).fit(x, row).predict(x)
        np.testing.assert_allclose(out, ref, rtol=1e-9, atol=1e-9)


def test_x_out_unsorted_x_and_default_x():
    x = np.linspace(0, 1, 30)
    perm = np.random.default_rng(1).permutation(30)
    X = np.stack([x**3, 2 * x**3])[:, perm]
    t = ThirdDerivativeTransformer(x=x[perm], x_out=[0.0, 0.25, 1.0]).fit(X)
    np.testing.assert_allclose(t.transform(X), [[6.0] * 3, [12.0] * 3], atol=1e-7)
    k = np.arange(20.0)
    t2 = ThirdDerivativeTransformer().fit(np.stack([k**3]))  # x = arange(n_features)
    np.testing.assert_allclose(t2.transform(np.stack([k**3])), 6.0, atol=1e-6)
    np.testing.assert_array_equal(t2.x_, k)


def test_other_scheme_via_unit_vectors():
    x = np.linspace(0, 1, 41)
    X = np.stack([x**3, np.exp(x)])
    t = ThirdDerivativeTransformer(x=x, x_out=x[5:-5], scheme="trapezoid").fit(X)
    ref = ThirdDerivativeEstimator(scheme="trapezoid").fit(x, X[1]).predict(x[5:-5])
    np.testing.assert_allclose(t.transform(X)[1], ref, rtol=1e-9)
    assert t.h_ == pytest.approx(2 * 0.025)


def test_feature_names_and_pandas_output(signals):
    x, X, d3 = signals
    cols = [f"w{i}" for i in range(len(x))]
    df = pd.DataFrame(X, columns=cols, index=["a", "b", "c"])
    t = ThirdDerivativeTransformer(x=x).set_output(transform="pandas").fit(df)
    out = t.transform(df)
    assert list(out.columns) == [f"w{i}_d3" for i in range(len(x))]
    assert list(out.index) == ["a", "b", "c"]
    np.testing.assert_allclose(out["w7_d3"], d3, atol=1e-7)
    t2 = ThirdDerivativeTransformer(x=x, x_out=[0.5, 1.25]).fit(X)
    assert t2.get_feature_names_out().tolist() == ["d3_at_0.5", "d3_at_1.25"]
    with pytest.raises(ValueError, match="input_features is not equal to feature_names_in_"):
        t.get_feature_names_out(["q"] * len(x))


def test_nan_policy(signals):
    x, X, d3 = signals
    X = X.copy()
    X[1, 30] = np.nan
    with pytest.raises(ValueError, match=r"X contains NaN \(first at row 1, column 30\)"):
        ThirdDerivativeTransformer(x=x).fit(X)
    t = ThirdDerivativeTransformer(x=x, h=0.3, degree=4, nan_policy="omit").fit(X)
    out = t.transform(X)
    touched = np.asarray(abs(t.weights_[:, [30]]).todense()).ravel() > 0
    assert 0 < touched.sum() < len(x)
    assert np.isnan(out[1, touched]).all()
    np.testing.assert_allclose(out[1, ~touched], d3[1], atol=1e-7)  # untouched outputs exact
    assert not np.isnan(out[[0, 2]]).any()
    Xinf = X.copy()
    Xinf[0, 0] = np.inf
    with pytest.raises(ValueError, match="X contains inf"):
        t.transform(Xinf)


def test_errors(signals):
    x, X, _ = signals
    with pytest.raises(ValueError, match="x has 59 coordinates but X has n_features = 60"):
        ThirdDerivativeTransformer(x=x[1:]).fit(X)
    with pytest.raises(ValueError, match="1 query point.*outside the fitted data range"):
        ThirdDerivativeTransformer(x=x, x_out=[x.max() + 1]).fit(X)
    with pytest.raises(ValueError, match="n_features = 3"):
        ThirdDerivativeTransformer().fit(np.ones((2, 3)))
    t = ThirdDerivativeTransformer(x=x).fit(X)
    with pytest.raises(ValueError, match="features"):
        t.transform(X[:, :10])
    with pytest.raises(ValueError, match="unknown scheme 'spline'"):
        ThirdDerivativeTransformer(x=x, scheme="spline").fit(X)


def test_clone_pickle_pipeline_gridsearch(signals):
    x, X, d3 = signals
    rng = np.random.default_rng(2)
    a = rng.uniform(-1, 1, 40)
    Xs = a[:, None] * x**3 + rng.normal(size=(40, 1)) * x**2  # target: the x^3 coefficient
    t = ThirdDerivativeTransformer(x=x, h=0.4, degree=4).fit(Xs)
    t2 = pickle.loads(pickle.dumps(t))
    np.testing.assert_array_equal(t.transform(Xs), t2.transform(Xs))
    assert clone(t).get_params()["h"] == 0.4
    pipe = make_pipeline(ThirdDerivativeTransformer(x=x, degree=4), PLSRegression(1))
    search = GridSearchCV(pipe, {"thirdderivativetransformer__h": [0.3, 0.6]}, cv=3)
    search.fit(Xs, a)
    assert search.score(Xs, a) > 0.999999


# ---------------------------------------------------------------- time x (issue 25)
def _rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.fixture
def timed():
    """600 samples every 200 ms of sin(0.1 t) with noise 1e-3; t crosses a DST switch in Paris."""
    s = 0.2 * np.arange(600)
    y = np.sin(0.1 * s) + 1e-3 * np.random.default_rng(3).normal(size=600)
    return s, y


@pytest.mark.parametrize("tz", [None, "Europe/Paris"])
@pytest.mark.parametrize("setting", [{"h": 3.0, "degree": 5}, {"h": "3s", "degree": 5}, {}])
def test_datetime_x_agrees_with_third_derivative(timed, tz, setting):
    s, y = timed
    t = pd.date_range("2024-03-31 01:59", periods=600, freq="200ms", tz=tz)
    tr = ThirdDerivativeTransformer(x=t, **setting).fit(y[None])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Sph3learnWarning)  # the end zone, on the pandas face
        ref = third_derivative(pd.Series(y, index=t, name="y"), **setting)
    assert _rel(tr.transform(y[None])[0], ref.to_numpy()) < 1e-8
    assert tr.unit_ == "s" and tr.h_ == pytest.approx(ref.attrs["sph3learn"]["y"]["h"])
    np.testing.assert_allclose(tr.x_, s, atol=1e-9)  # elapsed seconds in UTC: no DST jump
    assert tr.time_origin_ == (t[0] if tz is None else t.tz_convert(None)[0])
    assert tr.get_params()["unit"] is None and tr.get_params()["h"] == setting.get("h", "auto")


@pytest.mark.parametrize("kind", ["period", "timestamp"])
@pytest.mark.parametrize("setting", [{"h": 120.0, "degree": 5}, {}])
def test_monthly_dates_in_days(kind, setting):
    p = pd.period_range("2000-01", periods=120, freq="M")
    idx = p if kind == "period" else p.to_timestamp()
    days = np.asarray((p.to_timestamp() - p.to_timestamp()[0]) / pd.Timedelta(1, "D"), float)
    y = np.cos(days / 200.0)
    tr = ThirdDerivativeTransformer(x=idx, unit="D", **setting).fit(y[None])
    ref = third_derivative(pd.Series(y, index=idx), unit="D", **setting)
    assert _rel(tr.transform(y[None])[0], ref.to_numpy()) < 1e-8
    assert tr.unit_ == "D"
    np.testing.assert_array_equal(tr.x_, days)  # the months' true lengths
    error = np.abs(tr.transform(y[None])[0] - np.sin(days / 200) / 200**3) * 200**3
    assert error[6:-6].max() < 1e-3  # per day**3: 1e-3 of the scale 200**-3 inside


def test_unit_scales_f3_and_time_span_h(timed):
    s, y = timed
    t = pd.date_range("2024-01-01", periods=600, freq="200ms")
    X = np.stack([y, np.sin(0.1 * s)])
    sec = ThirdDerivativeTransformer(x=t, h=3.0, degree=5).fit(X)
    for h in ("3s", pd.Timedelta(3, "s"), np.timedelta64(3000, "ms"), 3 / 60):
        mins = ThirdDerivativeTransformer(x=t, h=h, degree=5, unit="min").fit(X)
        assert mins.unit_ == "min" and mins.h_ == pytest.approx(0.05)
        assert _rel(mins.transform(X), sec.transform(X) * 60.0**3) < 1e-10
    np.testing.assert_allclose(
        sec.transform(X)[1, 50:-50], -1e-3 * np.cos(0.1 * s[50:-50]), rtol=1e-4
    )
    # timedeltas are their length; numbers for x_out are already in the unit
    td = ThirdDerivativeTransformer(x=t - t[0], h="3s", degree=5).fit(X)
    np.testing.assert_array_equal(td.transform(X), sec.transform(X))
    assert td.time_origin_ is None and td.unit_ == "s"
    at_t = ThirdDerivativeTransformer(x=t, x_out=t[100:103], h=3.0, degree=5).fit(X)
    at_s = ThirdDerivativeTransformer(x=t, x_out=s[100:103], h=3.0, degree=5).fit(X)
    np.testing.assert_allclose(at_t.x_out_, s[100:103], rtol=1e-15)
    np.testing.assert_allclose(at_t.transform(X), at_s.transform(X), rtol=1e-12)
    np.testing.assert_allclose(at_t.transform(X), sec.transform(X)[:, 100:103], rtol=1e-12)
    assert at_t.get_feature_names_out().tolist() == ["d3_at_20", "d3_at_20.2", "d3_at_20.4"]
    numeric = ThirdDerivativeTransformer(x=s, h=3.0, degree=5).fit(X)
    assert numeric.unit_ is None and numeric.time_origin_ is None
    assert _rel(numeric.transform(X), sec.transform(X)) < 1e-10  # x_ differ by rounding


def test_time_refusals(timed):
    s, y = timed
    t = pd.date_range("2024-01-01", periods=600, freq="200ms")
    X = y[None]
    for x in (s, None):
        with pytest.raises(ValueError, match=r"unit='min' applies to time x .* x is numeric"):
            ThirdDerivativeTransformer(x=x, unit="min").fit(X)
    for h in ("300ms", pd.Timedelta(300, "ms")):
        with pytest.raises(ValueError, match=r"h is a time span \(0.3 s\), but x is not time"):
            ThirdDerivativeTransformer(x=s, h=h).fit(X)
    with pytest.raises(ValueError, match="unknown unit 'M'.*months and years have no fixed"):
        ThirdDerivativeTransformer(x=t, unit="M").fit(X)
    with pytest.raises(ValueError, match="x_out holds timedeltas but x holds datetimes"):
        ThirdDerivativeTransformer(x=t, x_out=t[:3] - t[0]).fit(X)
    with pytest.raises(ValueError, match="x_out holds datetimes but x is numeric"):
        ThirdDerivativeTransformer(x=s, x_out=t[:3]).fit(X)
    gap = t.to_numpy().copy()
    gap[7] = np.datetime64("NaT")
    with pytest.raises(ValueError, match=r"x contains NaT \(first at row 7\)"):
        ThirdDerivativeTransformer(x=gap).fit(X)
