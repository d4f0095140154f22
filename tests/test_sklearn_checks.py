"""scikit-learn's estimator checks on ThirdDerivativeEstimator.

The checks feed tiny random data sets (10-200 samples with up to 10 features).
A third derivative in d dimensions needs a polynomial of degree >= 3, hence at
least C(d + 3, 3) distinct points (20 in 3-D, 286 in 10-D): the checks that
feed fewer cannot pass and are listed below with that reason.  The score check is answered by the
``poor_score`` tag (the score is the reconstruction R^2 of f, not of f''').
"""

from sklearn.utils.estimator_checks import parametrize_with_checks

from sph3learn import ThirdDerivativeEstimator

TOO_FEW = "check data have fewer points than a third-order fit in d dimensions needs"
# each of these feeds n < C(d + 3, 3) points (e.g. 200 points in 10-D, 10 in 3-D);
# every other check passes with n_features > 1 (degree="auto" lowers the
# degree to what the data hold, never below 3)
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
EXPECTED["check_fit1d"] = "1-D X of shape (n,) is accepted on purpose: the design card's x(n)"


@parametrize_with_checks([ThirdDerivativeEstimator()], expected_failed_checks=lambda e: EXPECTED)
def test_sklearn_compatible(estimator, check):
    check(estimator)
