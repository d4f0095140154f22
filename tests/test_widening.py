"""A user's h too small for its fit: widened in one step, and said so (issue 18)."""

import warnings

import numpy as np
import pytest

from sph3learn import Sph3learnWarning, ThirdDerivativeEstimator
from sph3learn.local.window1d import corrected_1d, smallest_window


def test_tiny_h_is_widened_in_one_step_and_warned():
    x = np.sort(np.random.default_rng(0).uniform(0, 1, 10_000))
    est = ThirdDerivativeEstimator(h=1e-30, degree=4).fit(x, x**3)
    with pytest.warns(Sph3learnWarning, match=r"h=1e-30 was widened at 100 of 100 queries"):
        got = est.predict(x[::100])
    np.testing.assert_allclose(got, 6.0, rtol=1e-3)  # cubic: exact up to its rounding floor
    r = corrected_1d(x, (x**3)[:, None], x[::100], 1e-30, 4)
    floor = smallest_window(x, x[::100], 10)  # 2 (p + 1) particles
    np.testing.assert_array_equal(r.reach, floor)  # one step, no 1.5x ladder


def test_tiny_ball_is_widened_and_warned():
    X = np.random.default_rng(1).uniform(size=(2000, 2))
    est = ThirdDerivativeEstimator(h=1e-30, degree=4).fit(X, X[:, 0] ** 3)
    with pytest.warns(Sph3learnWarning, match="ball radius must hold"):
        np.testing.assert_allclose(est.predict(X[:20]), 6.0, atol=1e-6)


def test_no_warning_when_h_suffices_or_is_automatic():
    x = np.linspace(0, 1, 200)
    with warnings.catch_warnings():
        warnings.simplefilter("error", Sph3learnWarning)
        ThirdDerivativeEstimator(h=0.1, degree=6).fit(x, np.exp(x)).predict(x)
        ThirdDerivativeEstimator().fit(x, np.exp(x)).predict(x)
