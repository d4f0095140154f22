"""N-D: a fixed radius h, the noise level, Lepskii's K on noisy data, error bars."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from sph3learn import ThirdDerivativeEstimator
from sph3learn.local.knn import corrected_nd
from sph3learn.selection.lepskii_nd import k_ladder, select_neighbours_lepskii
from sph3learn.selection.noise import noise_std_nd


def field(X):
    """sin(2x) cos(3y) and its f_xxx."""
    return np.sin(2 * X[:, 0]) * np.cos(3 * X[:, 1]), -8 * np.cos(2 * X[:, 0]) * np.cos(3 * X[:, 1])


def interior(X, m=300):
    return X[np.all((X > 0.1) & (X < 0.9), axis=1)][:m]


def test_fixed_radius_is_exact_on_polynomials_and_uses_the_ball():
    X = np.random.default_rng(0).uniform(0, 1, (3000, 2))
    f = X[:, 0] ** 3 * X[:, 1] ** 2 + X[:, 1] ** 5 - 2 * X[:, 0] ** 4
    q = X[:200]
    est = ThirdDerivativeEstimator(h=0.1).fit(X, f)
    assert est.h_ == 0.1 and est.neighbours_ is None
    parts = est.predict_partials(q)  # f_xxx, f_xxy, f_xyy, f_yyy
    truth = np.column_stack(
        [
            6 * q[:, 1] ** 2 - 48 * q[:, 0],
            12 * q[:, 0] * q[:, 1],
            6 * q[:, 0] ** 2,
            60 * q[:, 1] ** 2,
        ]
    )
    assert np.abs(parts - truth).max() < 1e-7 * np.abs(truth).max()
    r = corrected_nd(est.particles_.tree, X, f[:, None], q, 6, np.array([[3, 0]]), radius=0.1)
    balls = est.particles_.tree.query_ball_point(q, 0.1, return_length=True)
    widened = balls < 28  # fewer particles than the 28 basis functions: widened
    assert widened.any() and np.all(r.reach[~widened] == 0.1)
    assert np.all(r.reach[widened] > 0.1)
    final = est.particles_.tree.query_ball_point(q[widened], r.reach[widened], return_length=True)
    assert np.all(final >= 28)


def test_fixed_radius_widens_then_refuses_a_line():
    X = np.random.default_rng(1).uniform(0, 1, (400, 2))
    f = X[:, 0] ** 3
    est = ThirdDerivativeEstimator(h=1e-3).fit(X, f)  # every ball is empty: widened
    assert np.allclose(est.predict(X[:20]), 6.0, atol=1e-6)
    line = np.column_stack([np.linspace(0, 1, 100)] * 2)
    with pytest.raises(ValueError, match="lie on a curve or surface"):  # refused at fit
        ThirdDerivativeEstimator(h=0.1, degree=3).fit(line, line[:, 0] ** 3)


@pytest.mark.parametrize("dim", [2, 3])
def test_noise_std_nd_zero_on_exact_data_and_close_on_noise(dim):
    rng = np.random.default_rng(dim)
    X = rng.uniform(0, 1, (4000, dim))
    f = np.sin(2 * X[:, 0]) * np.cos(3 * X[:, 1]) * np.exp(X[:, -1] if dim == 3 else 0)
    tree = cKDTree(X)
    assert noise_std_nd(tree, X, f[:, None])[0] == 0.0
    for sigma in (1e-5, 1e-3):
        noisy = f + sigma * rng.normal(size=len(f))
        assert noise_std_nd(tree, X, noisy[:, None])[0] == pytest.approx(sigma, rel=0.15)


def test_exact_data_keep_the_degree_rule():
    X = np.random.default_rng(2).uniform(0, 1, (4000, 2))
    f, f3 = field(X)
    est = ThirdDerivativeEstimator().fit(X, f)
    assert est.noise_std_ == 0.0 and est.bandwidth_ is None
    assert est.degree_ == 6 and est.neighbours_ == 60
    q = interior(X)
    assert np.abs(est.predict(q) - field(q)[1]).max() < 1e-5 * 8


def test_k_ladder_and_validation():
    assert k_ladder(100, 2, 4).tolist() == [34, 44, 57, 75, 97, 100]
    assert k_ladder(20, 2, 4).tolist() == [20]
    X = np.random.default_rng(3).uniform(0, 1, (40, 2))
    with pytest.raises(ValueError, match="too few particles for a noisy-data fit in 2 dimensions"):
        select_neighbours_lepskii(cKDTree(X), X, X[:, :1], np.array([1e-3]), degrees=(6,))


def hindsight_best(X, f, q, truth):
    """Smallest interior MAE of f_xxx over degrees 4, 6 and a K ladder."""
    tree = cKDTree(X)
    best = np.inf
    for p in (4, 6):
        for k in k_ladder(len(X), 2, p, ratio=1.7):
            r = corrected_nd(tree, X, f[:, None], q, p, np.array([[3, 0]]), int(k))
            best = min(best, np.abs(r.values[:, 0, 0] - truth).mean())
    return best


@pytest.mark.parametrize("n, sigma", [(1000, 1e-3), (4000, 1e-5), (4000, 1e-2)])
def test_lepskii_nd_near_the_best_fixed_k_with_honest_bands(n, sigma):
    rng = np.random.default_rng(4)
    X = rng.uniform(0, 1, (n, 2))
    f, _ = field(X)
    f = f + sigma * rng.normal(size=n)
    q = interior(X, 150)
    truth = field(q)[1]
    est = ThirdDerivativeEstimator().fit(X, f)
    assert est.noise_std_ == pytest.approx(sigma, rel=0.15)
    m, s = est.predict(q, return_std=True)
    err = np.abs(m - truth)
    ratio = err.mean() / hindsight_best(X, f, q, truth)
    assert ratio < 2.0, ratio
    assert 0.75 <= np.mean(err <= 2 * s) <= 1.0


def test_lepskii_nd_k_grows_at_the_asymptotic_rate():
    """K ~ n^((2p+2)/(2p+d+2)): 11.3x from n = 1000 to 16000 for p = 6, d = 2."""
    rng = np.random.default_rng(5)
    ks = []
    for n in (1000, 16000):
        X = rng.uniform(0, 1, (n, 2))
        f = field(X)[0] + 1e-5 * rng.normal(size=n)
        est = ThirdDerivativeEstimator(degree=6).fit(X, f)
        ks.append(est.neighbours_)
    growth = ks[1] / ks[0]
    assert 16 ** (14 / 16) / 2.5 < growth < 16 ** (14 / 16) * 2.5, ks


def test_lepskii_nd_never_stops_where_noise_swamps_the_estimate():
    """A draw whose nested comparisons rejected by chance at K = 469 (relative MAE 1.7):
    the level is raised to the first K whose noise is under a quarter of the estimate."""
    rng = np.random.default_rng(1)
    X = rng.uniform(0, 1, (4000, 2))
    f = field(X)[0] + 1e-2 * rng.normal(size=4000)
    est = ThirdDerivativeEstimator().fit(X, f)
    q = X[np.all((X > 0.1) & (X < 0.9), axis=1)]
    truth = field(q)[1]
    rel = np.abs(est.predict(q) - truth).mean() / np.abs(truth).mean()
    assert est.neighbours_ >= 1000 and rel < 0.4, (est.neighbours_, rel)
