"""scikit-learn's estimator checks on ThirdDerivativeEstimator.

The checks feed tiny random data sets (10-200 samples with up to 10 features); a third
derivative in d dimensions needs a polynomial of degree >= 3, hence at least C(d + 3, 3)
distinct points (20 in 3-D, 286 in 10-D).  The checks that cannot pass are listed in
``EXPECTED`` with their reason, and each must fail with the exception that reason names (any
other failure, or a pass, fails the test: a strict xfail that also checks why).  The score
check is answered by the ``poor_score`` tag (the score is the reconstruction R^2 of f, not of
f''').  All of it takes a few seconds, so it stays in the fast suite.
"""

import pytest
from sklearn.utils.estimator_checks import estimator_checks_generator, parametrize_with_checks

from sph3learn import ThirdDerivativeEstimator

TOO_FEW = "check data have fewer points than a third-order fit in d dimensions needs"
FIT_1D = "1-D X of shape (n,) is accepted on purpose: the design card's x(n)"
RAISES = {
    TOO_FEW: (ValueError, r"too few particles: a degree-3 fit in \d+ dimensions needs at least"),
    FIT_1D: (AssertionError, r"Did not raise"),
}
"""What each reason's failure looks like: the exception type and a pattern of its message."""
EXPECTED = {
    name: TOO_FEW
    for name in [
        "check_n_features_in_after_fitting",
        "check_estimators_dtypes",
        "check_dtype_object",
        "check_estimators_nan_inf",
        "check_regressors_train",
        "check_regressor_data_not_an_array",
        "check_regressor_multioutput",
        "check_regressors_no_decision_function",
        "check_regressors_int",
    ]
}
EXPECTED["check_fit1d"] = FIT_1D


@parametrize_with_checks([ThirdDerivativeEstimator()])
def test_sklearn_compatible(estimator, check):
    reason = EXPECTED.get(getattr(check, "func", check).__name__)
    if reason is None:
        check(estimator)
        return
    exc_type, pattern = RAISES[reason]
    with pytest.raises(exc_type, match=pattern):
        check(estimator)
    pytest.xfail(reason)


def test_every_expected_failure_names_a_check():
    """A misspelt or retired name in ``EXPECTED`` would expect nothing: each one is run."""
    checks = estimator_checks_generator(ThirdDerivativeEstimator(), mark=None)
    assert set(EXPECTED) <= {getattr(check, "func", check).__name__ for _, check in checks}
