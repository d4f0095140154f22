"""One weights path: the estimator, ``third_derivative`` and the transformer agree.

All three take their numbers from the same fitted scheme object (the
transformer and the pandas fast path as its sparse weight matrix), so they
agree to rounding, including with duplicated x, thinned exact-data windows and
the automatic choice on noisy data.
"""

import numpy as np
import pandas as pd
import pytest

from sph3learn import ThirdDerivativeEstimator, ThirdDerivativeTransformer, third_derivative


def _three_faces(x, y, **params):
    est = ThirdDerivativeEstimator(**params).fit(x, y).predict(x)
    frame = third_derivative(pd.Series(y, index=x), **params).to_numpy()
    trans = ThirdDerivativeTransformer(x=x, **params).fit(y[None, :]).transform(y[None, :])[0]
    return est, frame, trans


def _assert_agree(est, frame, trans, floor=0.0):
    scale = np.max(np.abs(est))
    assert np.max(np.abs(frame - est)) <= max(1e-10 * scale, floor)
    assert np.max(np.abs(trans - est)) <= max(1e-10 * scale, floor)


def test_duplicated_noisy_x():
    rng = np.random.default_rng(7)
    base = rng.uniform(0, 1, 60)
    x = np.concatenate([base, rng.choice(base, 20)])  # 20 repeated positions
    y = np.sin(2 * np.pi * x) + 1e-2 * rng.normal(size=len(x))
    est, frame, trans = _three_faces(x, y, h=0.2, degree=4)
    _assert_agree(est, frame, trans)
    # the estimator weights merged duplicates by their counts: the face must too
    # (the review measured a 10% difference when the faces averaged with equal weights)
    assert np.max(np.abs(est)) > 10


def test_thinned_exact_windows_n_3e4():
    rng = np.random.default_rng(3)
    x = np.sort(rng.uniform(0, 1, 30_000))
    y = np.sin(2 * np.pi * x)
    model = ThirdDerivativeEstimator().fit(x, y)
    assert model.scheme_.max_neighbours is not None  # windows are thinned here
    est, frame, trans = _three_faces(x, y)
    _assert_agree(est, frame, trans)
    truth = -((2 * np.pi) ** 3) * np.cos(2 * np.pi * x)
    assert np.max(np.abs(est - truth)) < 1e-6 * np.max(np.abs(truth))


def test_defaults_on_noisy_data():
    rng = np.random.default_rng(11)
    x = np.sort(rng.uniform(0, 1, 400))
    y = np.sin(2 * np.pi * x) + 1e-3 * rng.normal(size=len(x))
    est, frame, trans = _three_faces(x, y)
    _assert_agree(est, frame, trans)


@pytest.mark.parametrize("scheme", ["trapezoid", "simpson"])
def test_gridded_weights_equal_predict(scheme):
    x = np.linspace(0, 1, 101)
    y = np.exp(x)
    est, frame, trans = _three_faces(x, y, scheme=scheme, boundary="corrected")
    # a fixed stencil's own rounding floor, eps sum|c_s| max|f| (about 1e-9 here):
    # the slicing fast path and the sparse product sum in different orders
    h = {"trapezoid": 2, "simpson": 4}[scheme] * 0.01
    coef = {"trapezoid": 24.0, "simpson": 4.0 / 3.0 * 38.0}[scheme] / h**3
    floor = 4 * np.finfo(float).eps * coef * np.max(np.abs(y))
    assert floor < 1e-8
    _assert_agree(est, frame, trans, floor)


def test_failed_refit_keeps_the_fitted_model():
    x = np.linspace(0, 1, 50)
    est = ThirdDerivativeEstimator(scheme="simpson").fit(x, x**3)
    before = est.predict(x[10:20])
    with pytest.raises(ValueError, match="needs particles on a uniform grid"):
        est.fit(x + 0.001 * np.sin(40 * x), x**3)  # off-grid: no 4 dx to take
    np.testing.assert_array_equal(est.predict(x[10:20]), before)
    assert est.h_ == pytest.approx(4 / 49)


def test_set_params_after_fit_needs_a_refit():
    x = np.linspace(0, 1, 50)
    est = ThirdDerivativeEstimator(scheme="trapezoid").fit(x, np.exp(x))
    before = est.predict(x[5:-5])
    est.set_params(scheme="cspm")  # read from scheme_, not from the parameters
    np.testing.assert_array_equal(est.predict(x[5:-5]), before)
