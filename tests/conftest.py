"""Shared fixtures, and the stale expected failures of tests/test_transformer.py."""

import numpy as np
import pytest

STALE_XFAILS = {
    "test_transformer.py::test_sklearn_compatible[ThirdDerivativeTransformer()-" + check + "]"
    for check in (
        "check_n_features_in_after_fitting",
        "check_estimators_dtypes",
        "check_positive_only_tag_during_fit",
    )
}
"""Checks that ``EXPECTED_FAILED_AUTO`` in tests/test_transformer.py still lists as failing for
h="auto" but that pass: with ``xfail_strict`` each would be a failed XPASS.  They run here as
plain tests (a regression then fails).  To do in that file: drop the three names from
``EXPECTED_FAILED_AUTO``, then delete this set and the hook below."""


def pytest_collection_modifyitems(config, items):
    for item in items:
        if any(item.nodeid.endswith(stale) for stale in STALE_XFAILS):
            item.own_markers[:] = [m for m in item.own_markers if m.name != "xfail"]


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
