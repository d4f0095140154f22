"""Anchored evaluation of the corrected scheme: exactness, ends, batches, weights, error bars."""

import numpy as np
import pytest

from sph3learn import ThirdDerivativeEstimator
from sph3learn.local.anchored import Lattice, anchored_estimate, anchored_weights, needed_nodes
from sph3learn.local.estimate import FitSettings
from sph3learn.local.neighbourhoods import SortedWindows
from sph3learn.local.window1d import corrected_1d
from sph3learn.schemes import SparseWeights


def anchored_1d(x, f, q, h, degree, orders, need_norm=False):
    nb = SortedWindows(x, h, FitSettings(degree))
    orders = np.array(orders, dtype=np.intp)[:, None]
    return anchored_estimate(nb, f, np.asarray(q)[:, None], orders, need_norm)


def anchored_weight_matrix(x, q, h, degree, order):
    nb = SortedWindows(x, h, FitSettings(degree))
    factors = anchored_weights(nb, np.asarray(q)[:, None], np.array([order]), len(x))
    return SparseWeights(factors).matrix()


def lattice_1d(x, h):
    return Lattice.for_box(x[:1], x[-1:], SortedWindows(x, h, FitSettings(4)).scale)


@pytest.fixture
def scattered():
    rng = np.random.default_rng(0)
    x = np.sort(rng.uniform(-2.0, 3.0, 800))
    return x, rng


@pytest.mark.parametrize("degree", [4, 6, 9])
def test_reproduces_polynomials_of_the_degree_everywhere(scattered, degree):
    x, rng = scattered
    coef = rng.normal(size=degree + 1)
    f = np.polyval(coef, x)[:, None]
    out = anchored_1d(x, f, x, 0.4, degree, (0, 1, 2, 3)).values[:, :, 0]
    for t, order in enumerate((0, 1, 2, 3)):
        truth = np.polyval(np.polyder(coef, order), x) if order else np.polyval(coef, x)
        scale = np.abs(truth).max()
        assert np.abs(out[:, t] - truth).max() < 1e-9 * scale, order


def test_end_zones_are_the_centred_estimate(scattered):
    x, rng = scattered
    f = (np.sin(2 * x) + 1e-3 * rng.normal(size=len(x)))[:, None]
    h = 0.5
    ends = (x < x[0] + h) | (x > x[-1] - h)
    centred = corrected_1d(x, f, x[ends], h, 6).values[:, 0, 0]
    anchored = anchored_1d(x, f, x[ends], h, 6, (3,)).values[:, 0, 0]
    # the same window polynomial: equal to rounding, except between the last end-zone
    # anchor and the first interior one (a blend of two windows)
    same = np.abs(anchored - centred) <= 1e-9 * np.abs(centred).max()
    assert same.mean() > 0.9


def test_interior_close_to_centred_and_batch_independent(scattered):
    x, rng = scattered
    f = (np.sin(2 * x) + 1e-3 * rng.normal(size=len(x)))[:, None]
    full = anchored_1d(x, f, x, 0.5, 6, (3,), need_norm=True)
    centred = corrected_1d(x, f, x, 0.5, 6)
    # a blend of fits 0.1 h apart: a different estimate, but well inside the noise
    # (measured: median 0.015, max 0.22 standard errors)
    gap = np.abs(full.values - centred.values)[:, 0, 0] / (1e-3 * centred.weight_norm[:, 0])
    assert np.median(gap) < 0.05 and gap.max() < 0.3
    few = anchored_1d(x, f, x[::97], 0.5, 6, (3,)).values
    np.testing.assert_allclose(few, full.values[::97], rtol=1e-12, atol=0)


def test_weight_matrix_is_the_same_map_and_norm_bound_is_tight(scattered):
    x, rng = scattered
    f = np.cos(3 * x) + 1e-2 * rng.normal(size=len(x))
    q = x[::5]
    W = anchored_weight_matrix(x, q, 0.3, 6, 3)
    est = anchored_1d(x, f[:, None], q, 0.3, 6, (3,), need_norm=True)
    np.testing.assert_allclose(W @ f, est.values[:, 0, 0], rtol=1e-10, atol=1e-8)
    exact = np.sqrt((W.multiply(W)).sum(axis=1))
    bound = est.weight_norm[:, 0]
    assert np.all(bound >= exact * (1 - 1e-9))
    assert np.all(bound <= 1.02 * exact), (bound / exact).max()


def test_reflection_and_grid_symmetry():
    rng = np.random.default_rng(3)
    x = np.sort(rng.uniform(0, 1, 500))
    f = np.exp(x)[:, None]
    fwd = anchored_1d(x, f, x, 0.1, 8, (3,)).values[:, 0, 0]
    back = anchored_1d(-x[::-1], f[::-1], -x[::-1], 0.1, 8, (3,)).values[::-1, 0, 0]
    np.testing.assert_allclose(back, -fwd, rtol=1e-7)
    grid = lattice_1d(x, 0.1)
    last = int(grid.count[0])
    assert grid.step[0] <= 0.01 + 1e-15 and grid.position(np.array([last]))[0, 0] == x[-1]
    assert needed_nodes(grid, x[:1, None]).tolist() == [0]  # the first particle: one anchor
    assert needed_nodes(grid, x[-1:, None]).tolist() == [last]


def test_estimator_predicts_few_points_like_many():
    rng = np.random.default_rng(4)
    x = np.sort(rng.uniform(0, 1, 3000))
    y = np.sin(6 * x) + 1e-3 * rng.normal(size=3000)
    est = ThirdDerivativeEstimator().fit(x, y)
    all_points, std = est.predict(x, return_std=True)
    np.testing.assert_allclose(
        est.predict(x[[5, 1500, 2990]]), all_points[[5, 1500, 2990]], rtol=1e-12
    )
    assert np.all(std > 0)


def test_narrow_h_fits_at_the_queries(scattered):
    # h of ~3 mean spacings: anchors would outnumber the 800 particles, so each query
    # is fitted where it is, by the centred scheme, and the weight map agrees with it
    x, rng = scattered
    h = 3 * (x[-1] - x[0]) / len(x)
    assert not SortedWindows(x, h, FitSettings(4)).anchors_pay(lattice_1d(x, h).nodes)
    f = np.cos(3 * x) + 1e-3 * rng.normal(size=len(x))
    q = x[::7]
    est = anchored_1d(x, f[:, None], q, h, 4, (3,), need_norm=True)
    centred = corrected_1d(x, f[:, None], q, h, 4)
    np.testing.assert_array_equal(est.values, centred.values)
    np.testing.assert_array_equal(est.weight_norm, centred.weight_norm)
    W = anchored_weight_matrix(x, q, h, 4, 3)
    np.testing.assert_allclose(
        W @ f, est.values[:, 0, 0], rtol=1e-9, atol=1e-9 * np.abs(est.values).max()
    )
