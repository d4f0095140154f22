"""Fitted state lives in ``scheme_`` only (issue 18's state items)."""

import numpy as np
import pytest

from sph3learn import ThirdDerivativeEstimator


def test_no_stale_neighbours_after_a_2d_to_1d_refit():
    rng = np.random.default_rng(0)
    X = rng.uniform(size=(400, 2))
    est = ThirdDerivativeEstimator().fit(X, X[:, 0] ** 3)
    assert est.neighbours_ == 60 and est.n_features_in_ == 2
    x = np.linspace(0, 1, 100)
    est.fit(x, x**3)
    assert est.neighbours_ is None and est.n_features_in_ == 1
    np.testing.assert_allclose(est.predict([0.5]), 6.0, rtol=1e-8)


def test_predict_derivatives_default_orders_in_nd():
    rng = np.random.default_rng(1)
    X = rng.uniform(size=(600, 2))
    f = X[:, 0] ** 3 + X[:, 0] * X[:, 1] ** 2
    d = ThirdDerivativeEstimator().fit(X, f).predict_derivatives(X[:5])
    assert d.shape == (5, 10)  # every |alpha| <= 3 in 2-D: 1 + 2 + 3 + 4
    q = X[:5]
    # (0, 0): f; (3, 0): 6; (1, 2): 2
    np.testing.assert_allclose(d[:, 0], q[:, 0] ** 3 + q[:, 0] * q[:, 1] ** 2, atol=1e-9)
    np.testing.assert_allclose(d[:, 6], 6.0, atol=1e-6)
    np.testing.assert_allclose(d[:, 8], 2.0, atol=1e-6)


def test_a_fitted_model_is_read_only_from_scheme_():
    x = np.linspace(0, 1, 60)
    est = ThirdDerivativeEstimator(h=0.2, degree=4).fit(x, x**3)
    est.set_params(h=0.05, degree=8, window="uniform")
    assert (est.h_, est.degree_) == (0.2, 4)
    with pytest.raises(AttributeError):
        est.h_ = 1.0  # a report of scheme_, not a settable attribute
