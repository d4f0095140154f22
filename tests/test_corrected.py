"""The moment-corrected scheme: moments, exactness, convergence, invariance, degeneracy."""

import numpy as np
import pytest
from helpers import slope

from sph3learn import ThirdDerivativeEstimator
from sph3learn.local.basis import (
    RCOND_MIN,
    batched_cholesky,
    legendre_table,
    local_polynomial_weights,
    multi_indices,
)
from sph3learn.local.window1d import corrected_1d, corrected_weights_1d


def test_discrete_moments_are_enforced(rng):
    # sum_j w_j (x_j - x)^k = k! delta_k3 for k = 0..p, at interior and end queries
    x = np.sort(rng.uniform(0, 1, 300))
    q = np.array([0.0, 0.03, 0.5, 0.97, 1.0]) * (x[-1] - x[0]) + x[0]
    for p in (3, 4, 6, 9):
        w = corrected_weights_1d(x, q, 0.1, p)
        d = x[w.index] - q[:, None]
        for k in range(p + 1):
            m = np.einsum("qm,qm->q", w.weights[:, :, 0], d**k)
            want = 6.0 if k == 3 else 0.0
            np.testing.assert_allclose(m, want, atol=1e-7 * 0.15 ** (k - 3) * 10)


@pytest.mark.parametrize("degree", [3, 4, 6, 8, 10])
def test_exact_on_polynomials_up_to_degree_ends_included(rng, degree):
    x = np.sort(rng.uniform(-1, 2, 400))
    coef = rng.normal(size=degree + 1)
    poly = np.polynomial.Polynomial(coef)
    est = ThirdDerivativeEstimator(h=0.5, degree=degree).fit(x, poly(x))
    truth = poly.deriv(3)(x)
    scale = np.abs(truth).max() + np.abs(coef).max()
    np.testing.assert_allclose(est.predict(x), truth, atol=1e-8 * scale)


def test_order_of_fixed_degree_on_iid_particles():
    # degree 4, h = 12/n: max error (ends included) falls like h^2
    f = lambda x: np.sin(2 * np.pi * x)  # noqa: E731
    f3 = lambda x: -((2 * np.pi) ** 3) * np.cos(2 * np.pi * x)  # noqa: E731
    ns = [200, 400, 800, 1600, 3200]
    errs = []
    for n in ns:
        e = []
        for seed in range(3):
            x = np.sort(np.random.default_rng(seed).uniform(0, 1, n))
            est = ThirdDerivativeEstimator(h=12.0 / n, degree=4).fit(x, f(x))
            e.append(np.abs(est.predict(x) - f3(x)).max())
        errs.append(np.median(e))
    assert slope(ns, errs) >= 1.7


def test_invariance_under_shift_and_scale(rng):
    x = np.sort(rng.uniform(0, 1, 200))
    f = np.exp(x)
    base = ThirdDerivativeEstimator(h=0.3, degree=8).fit(x, f).predict(x)
    # shift by 1e6: positions lose ~1e6 * eps = 1e-10 absolute, i.e. 3e-10 of h
    shifted = ThirdDerivativeEstimator(h=0.3, degree=8).fit(x + 1e6, f).predict(x + 1e6)
    np.testing.assert_allclose(shifted, base, rtol=1e-5)
    # scaling by s: f''' scales by s^-3 (fixed h scaled with x: the same weights)
    s = 1e-3
    a = ThirdDerivativeEstimator(h=0.3, degree=8).fit(x, f)
    b = ThirdDerivativeEstimator(h=0.3 * s, degree=8).fit(s * x, f)
    np.testing.assert_allclose(b.predict(s * x), a.predict(x) / s**3, rtol=1e-8)
    # auto-h may break near-ties differently at the rounding level, but both land
    # on estimates accurate to ~1e-8
    a = ThirdDerivativeEstimator().fit(x, f)
    b = ThirdDerivativeEstimator().fit(s * x, f)
    np.testing.assert_allclose(b.predict(s * x) * s**3, np.exp(x), rtol=1e-6)
    np.testing.assert_allclose(a.predict(x), np.exp(x), rtol=1e-6)
    # reflection flips the sign
    r = ThirdDerivativeEstimator(h=0.3, degree=8).fit(-x, f).predict(-x)
    np.testing.assert_allclose(r, -base, rtol=1e-8)


def test_multi_output_equals_separate_fits(rng):
    x = np.sort(rng.uniform(0, 1, 100))
    Y = np.column_stack([np.sin(3 * x), x**3, np.exp(-x)])
    both = ThirdDerivativeEstimator(h=0.3, degree=6).fit(x, Y).predict(x)
    assert both.shape == (100, 3)
    for k in range(3):
        one = ThirdDerivativeEstimator(h=0.3, degree=6).fit(x, Y[:, k]).predict(x)
        np.testing.assert_allclose(both[:, k], one, rtol=1e-9)


def test_lower_derivatives_come_from_the_same_fit(rng):
    x = np.sort(rng.uniform(0, 1, 200))
    est = ThirdDerivativeEstimator(h=0.3, degree=8).fit(x, np.sin(x))
    q = np.array([x[0], 0.5, x[-1]])
    d = est.predict_derivatives(q)
    truth = np.column_stack([np.sin(q), np.cos(q), -np.sin(q), -np.cos(q)])
    np.testing.assert_allclose(d[:, :3], truth[:, :3], atol=5e-8)
    np.testing.assert_allclose(d[:, 3], truth[:, 3], atol=1e-6)


def test_degenerate_windows_are_widened(rng):
    # a gap wider than the window: queries next to it need more particles
    x = np.concatenate([np.linspace(0, 0.3, 40), np.linspace(0.7, 1, 40)])
    r = corrected_1d(x, np.exp(x)[:, None], np.array([0.35, 0.5, 0.1]), 0.05, 4)
    assert r.reach[0] > 0.05 and r.reach[1] > 0.05 and r.reach[2] == pytest.approx(0.05)
    np.testing.assert_allclose(r.values[:, 0, 0], np.exp([0.35, 0.5, 0.1]), rtol=1e-2)


def test_singular_neighbourhoods_raise_with_the_query():
    x = np.array([0.0, 0.0 + 1e-3, 1.0, 1.0 + 1e-3, 2.0])  # 5 distinct values
    with pytest.raises(ValueError, match="too few particles: a degree-6 fit needs at least 7"):
        corrected_1d(x, x[:, None] ** 3, x, 0.5, 6)
    two = np.array([0.0, 1.0])
    with pytest.raises(ValueError, match="too few particles"):
        ThirdDerivativeEstimator(h=0.5, degree=3).fit(two, two).predict([0.5])


def test_cholesky_flags_rank_deficiency():
    A = np.eye(4)[None].repeat(3, axis=0)
    A[1, 3, 3] = 0.0  # singular
    A[2] = np.diag([1.0, 1.0, 1.0, 1e-15])  # numerically singular
    _, rcond = batched_cholesky(A)
    assert rcond[0] == 1.0 and rcond[1] == 0.0 and rcond[2] < RCOND_MIN


def test_two_cluster_neighbourhood_is_rank_deficient():
    # all neighbours at two distinct x values: a cubic fit is singular
    U = np.array([[-0.5, -0.5, -0.5, 0.5, 0.5, 0.5]])[:, :, None]
    lw = local_polynomial_weights(U, np.ones((1, 6)), np.zeros((1, 1)), 3, np.array([[3]]))
    assert lw.rcond[0] < RCOND_MIN


def test_legendre_table_derivatives():
    u = np.linspace(-1, 1, 7)
    t = legendre_table(u, 6, 3)
    for k in range(7):
        pk = np.polynomial.Legendre.basis(k)
        for r in range(4):
            np.testing.assert_allclose(t[r, :, k], pk.deriv(r)(u), atol=1e-12)


def test_multi_indices_counts():
    assert len(multi_indices(1, 5)) == 6
    assert len(multi_indices(2, 4)) == 15
    assert len(multi_indices(3, 3)) == 20
