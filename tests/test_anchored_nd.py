"""Anchored N-D evaluation (wide neighbourhoods): exactness, closeness to per-query fits, bounds."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from sph3learn import ThirdDerivativeEstimator
from sph3learn.local.anchored import Lattice, anchored_estimate, taylor_indices
from sph3learn.local.estimate import FitSettings
from sph3learn.local.knn import corrected_nd, third_order_indices
from sph3learn.local.neighbourhoods import NearestNeighbours


def anchored_nd(tree, X, f, q, degree, orders, k, radius, need_norm=False):
    nb = NearestNeighbours(tree, X, k, radius, FitSettings(degree))
    return anchored_estimate(nb, f, q, orders, need_norm)


def lattice_pays(X, radius):
    nb = NearestNeighbours(None, X, 0, radius, FitSettings(4))
    return nb.anchors_pay(Lattice.for_box(X.min(axis=0), X.max(axis=0), radius).nodes)


@pytest.fixture
def cloud():
    rng = np.random.default_rng(5)
    return rng.uniform(0, 1, (6000, 2)), rng


def test_exact_for_polynomials_of_the_degree_hull_included(cloud):
    X, rng = cloud
    lo, hi = X.min(axis=0), X.max(axis=0)
    q = np.vstack([X[:300], [lo, hi, [lo[0], hi[1]], [hi[0], lo[1]]]])  # box corners too
    x, y = q[:, 0], q[:, 1]
    f = lambda x, y: x**4 - 2 * x**3 * y + 0.5 * x * y**3 + y**4 - x**2 * y  # noqa: E731
    # f_xxx, f_xxy, f_xyy, f_yyy
    truth = np.stack([24 * x - 12 * y, -12 * x - 2, 3 * y, 24 * y + 3 * x], axis=1)
    values = f(X[:, 0], X[:, 1])[:, None]
    est = anchored_nd(cKDTree(X), X, values, q, 4, third_order_indices(2), 800, 0.2, need_norm=True)
    assert np.all(est.weight_norm > 0)
    scale = np.abs(truth).max()
    np.testing.assert_allclose(est.values[:, :, 0], truth, rtol=0, atol=1e-8 * scale)


def test_close_to_per_query_fits_and_norm_is_an_upper_bound(cloud):
    X, rng = cloud
    f = np.sin(2 * X[:, 0]) * np.cos(3 * X[:, 1]) + 1e-3 * rng.normal(size=len(X))
    tree, q, orders = cKDTree(X), X[::7], np.array([[3, 0]])
    a = anchored_nd(tree, X, f[:, None], q, 4, orders, 900, 0.22, need_norm=True)
    c = corrected_nd(tree, X, f[:, None], q, 4, orders, 900)
    gap = np.abs(a.values - c.values)[:, 0, 0] / (1e-3 * c.weight_norm[:, 0])
    # a blend of fits 0.1 r apart: a different estimate, well inside the noise
    # (measured: median 0.07, max 0.7-1.0 standard errors)
    assert np.median(gap) < 0.15 and gap.max() < 1.5
    ratio = a.weight_norm[:, 0] / c.weight_norm[:, 0]
    assert np.median(ratio) < 1.05 and ratio.max() < 1.3


def test_lattice_is_used_only_for_wide_neighbourhoods(cloud):
    X, _ = cloud
    assert taylor_indices(4, np.array([[3, 0]])).tolist() == [[3, 0], [4, 0], [3, 1]]
    lattice = Lattice.for_box(X.min(axis=0), X.max(axis=0), 0.3)
    assert lattice.nodes <= 0.25 * len(X) and lattice_pays(X, 0.3)
    assert not lattice_pays(X, 0.05)  # exact-data K: one fit per query
    exact = ThirdDerivativeEstimator().fit(X, X[:, 0] ** 3)
    assert not exact.scheme_.anchored
    noisy = np.sin(2 * X[:, 0]) + 1e-2 * np.random.default_rng(1).normal(size=len(X))
    est = ThirdDerivativeEstimator().fit(X, noisy)
    assert est.scheme_.anchored
    few = est.predict(X[:5])
    np.testing.assert_allclose(few, est.predict(X[:500])[:5], rtol=0, atol=1e-9 * np.abs(few).max())
