"""scikit-learn's estimator checks on ThirdDerivativeEstimator.

The checks feed tiny random data sets (10-200 samples with up to 10 features).
A third derivative in d dimensions needs a polynomial of degree >= 3, hence at
least C(d + 3, 3) distinct points (20 in 3-D, 286 in 10-D), and the default
degree needs more (28 points in 2-D, 56 in 3-D): those checks cannot pass and
are listed below with that reason.  The score check is answered by the
``poor_score`` tag (the score is the reconstruction R^2 of f, not of f''').
"""

from sklearn.utils.estimator_checks import parametrize_with_checks

from sph3learn import ThirdDerivativeEstimator

TOO_FEW = "check data have fewer points than a third-order fit in d dimensions needs"
EXPECTED = {
    name: TOO_FEW
    for name in [
        "check_fit_score_takes_y",
        "check_estimators_overwrite_params",
        "check_dont_overwrite_parameters",
        "check_estimators_fit_returns_self",
        "check_readonly_memmap_input",
        "check_n_features_in_after_fitting",
        "check_estimators_dtypes",
        "check_dtype_object",
        "check_pipeline_consistency",
        "check_estimators_nan_inf",
        "check_estimators_pickle",
        "check_f_contiguous_array_estimator",
        "check_regressors_train",
        "check_regressor_data_not_an_array",
        "check_regressor_multioutput",
        "check_regressors_no_decision_function",
        "check_supervised_y_2d",
        "check_regressors_int",
        "check_methods_sample_order_invariance",
        "check_methods_subset_invariance",
        "check_dict_unchanged",
        "check_fit2d_predict1d",
        "check_regressors_score_interface",
        "check_sample_weight_equivalence_on_dense_data",
    ]
}
EXPECTED["check_fit1d"] = "1-D X of shape (n,) is accepted on purpose: the design card's x(n)"


@parametrize_with_checks([ThirdDerivativeEstimator()], expected_failed_checks=lambda e: EXPECTED)
def test_sklearn_compatible(estimator, check):
    check(estimator)
