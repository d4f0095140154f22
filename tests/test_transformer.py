"""ThirdDerivativeTransformer: rows are signals at shared coordinates."""

import pickle

import numpy as np
import pandas as pd
import pytest
from scipy import sparse
from sklearn.base import clone
from sklearn.cross_decomposition import PLSRegression
from sklearn.model_selection import GridSearchCV
from sklearn.pipeline import make_pipeline
from sklearn.utils.estimator_checks import parametrize_with_checks

from sph3learn import ThirdDerivativeEstimator, ThirdDerivativeTransformer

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
