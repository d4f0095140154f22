"""n_jobs: query-parallel predictions equal serial ones (to rounding in 1-D, exactly in N-D)."""

import numpy as np
import pytest

from sph3learn import ThirdDerivativeEstimator
from sph3learn.local.estimate import LocalEstimate
from sph3learn.parallel import MIN_QUERIES_PER_JOB, map_queries, resolve_n_jobs


def test_resolve_n_jobs():
    assert resolve_n_jobs(None) == 1 and resolve_n_jobs(1) == 1 and resolve_n_jobs(-1) >= 1
    for bad in (0, 1.5, "2"):
        with pytest.raises(ValueError, match="n_jobs must be None or a non-zero integer"):
            resolve_n_jobs(bad)


def test_map_queries_restores_the_order_and_joins_fields():
    q = np.random.default_rng(0).uniform(0, 1, 2 * MIN_QUERIES_PER_JOB + 7)
    seen = []

    def evaluate(chunk):
        seen.append(len(chunk))
        assert np.all(np.diff(chunk) >= 0)  # 1-D chunks are sorted stretches
        return LocalEstimate(chunk * 2.0, None)

    out = map_queries(evaluate, q, 2)
    assert sorted(seen) == [MIN_QUERIES_PER_JOB + 3, MIN_QUERIES_PER_JOB + 4]
    np.testing.assert_array_equal(out.values, 2.0 * q)
    assert out.weight_norm is None
    assert map_queries(lambda c: c + 1.0, q[:100], 2).shape == (100,)  # too few: serial


def test_1d_predict_and_std_equal_to_rounding_with_two_threads():
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 1, 60_000)
    y = np.sin(2 * np.pi * x) + 1e-4 * rng.normal(size=x.size)
    q = rng.uniform(0, 1, 3 * MIN_QUERIES_PER_JOB)  # unsorted
    setting = dict(h=0.05, degree=6)  # a fixed setting: the test is about the split
    serial = ThirdDerivativeEstimator(**setting).fit(x, y).predict(q, return_std=True)
    threads = ThirdDerivativeEstimator(n_jobs=2, **setting).fit(x, y).predict(q, return_std=True)
    # each chunk pads its anchors' windows to its own width, so the batched products
    # round differently: measured 1.4e-11 absolute (5e-14 of max |f'''|) with NumPy 2.3,
    # 6.9e-10 (2.4e-12 of max |f'''|, 2.6e-12 of the value) with NumPy 2.4
    for a, b in zip(serial, threads):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-11 * np.abs(a).max())


def test_nd_partials_identical_with_two_threads():
    rng = np.random.default_rng(2)
    X = rng.uniform(0, 1, (3000, 2))
    q = rng.uniform(0.1, 0.9, (2 * MIN_QUERIES_PER_JOB + 10, 2))
    f = np.sin(2 * X[:, 0]) * np.cos(3 * X[:, 1])
    a = ThirdDerivativeEstimator(degree=4).fit(X, f).predict_partials(q)
    b = ThirdDerivativeEstimator(degree=4, n_jobs=2).fit(X, f).predict_partials(q)
    np.testing.assert_array_equal(a, b)
