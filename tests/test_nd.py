"""Scattered particles in 2-D and 3-D: exactness, convergence, the N-D targets."""

import numpy as np
import pytest
from helpers import slope

from sph3learn import ThirdDerivativeEstimator
from sph3learn.local.knn import third_order_indices


def poly_2d(X, rng, degree):
    """A random 2-D polynomial and its exact third partials (f_xxx, f_xxy, f_xyy, f_yyy)."""
    exps = [(i, j) for i in range(degree + 1) for j in range(degree + 1 - i)]
    c = rng.normal(size=len(exps))
    x, y = X[:, 0], X[:, 1]

    def d(k, n):  # falling factorial n (n-1) .. (n-k+1)
        return np.prod([n - m for m in range(k)]) if n >= k else 0.0

    f = sum(ci * x**i * y**j for ci, (i, j) in zip(c, exps))
    parts = []
    for a, b in third_order_indices(2):
        parts.append(
            sum(
                ci * d(a, i) * d(b, j) * x ** max(i - a, 0) * y ** max(j - b, 0)
                for ci, (i, j) in zip(c, exps)
            )
        )
    return f, np.column_stack(parts)


@pytest.mark.parametrize("degree", [3, 4, 6])
def test_exact_on_2d_polynomials_up_to_degree_hull_included(rng, degree):
    X = rng.uniform(-1, 1, (600, 2))
    f, parts = poly_2d(X, rng, degree)
    est = ThirdDerivativeEstimator(degree=degree).fit(X, f)
    got = est.predict_partials(X)
    np.testing.assert_allclose(got, parts, atol=1e-7 * (np.abs(parts).max() + 1))


def test_exact_on_3d_cubics_n_2e4(rng):
    X = rng.uniform(0, 1, (20000, 3))
    x, y, z = X.T
    f = 1 + x - 2 * y * z + x**2 * y + 3 * x * y * z - 0.5 * z**3 + 2 * x**3
    est = ThirdDerivativeEstimator().fit(X, f)
    q = X[:500]
    got = est.predict_partials(q)
    want = np.zeros((10,))  # order (3,0,0),(2,1,0),(2,0,1),(1,2,0),(1,1,1),(1,0,2),(0,3,0),...
    idx = {tuple(a): i for i, a in enumerate(third_order_indices(3))}
    want[idx[(3, 0, 0)]] = 12.0
    want[idx[(2, 1, 0)]] = 2.0
    want[idx[(1, 1, 1)]] = 3.0
    want[idx[(0, 0, 3)]] = -3.0
    assert np.abs(got - want).max() <= 1e-8 * 12.0


def test_2d_target_sin_cos_4000_points():
    rng = np.random.default_rng(0)
    X = rng.uniform(0, 1, (4000, 2))
    est = ThirdDerivativeEstimator().fit(X, np.sin(2 * X[:, 0]) * np.cos(3 * X[:, 1]))
    q = X[np.all((X >= 0.1) & (X <= 0.9), axis=1)]
    a, b = q.T
    truth = np.column_stack(
        [
            -8 * np.cos(2 * a) * np.cos(3 * b),
            12 * np.sin(2 * a) * np.sin(3 * b),
            -18 * np.cos(2 * a) * np.cos(3 * b),
            27 * np.sin(2 * a) * np.sin(3 * b),
        ]
    )
    err = np.abs(est.predict_partials(q) - truth).max() / np.abs(truth).max()
    assert err <= 1e-4
    # the default derivative is d3/dx0^3, a plain (n,) regressor output
    assert est.predict(q).shape == (len(q),)
    np.testing.assert_allclose(est.predict(q), est.predict_partials(q)[:, 0])
    lap = est.predict_gradient_laplacian(q)
    np.testing.assert_allclose(lap[:, 0], truth[:, 0] + truth[:, 2], atol=1e-3)
    np.testing.assert_allclose(lap[:, 1], truth[:, 1] + truth[:, 3], atol=1e-3)
    d = est.predict_directional(q, [1.0, 0.0])
    np.testing.assert_allclose(d, est.predict(q), rtol=0, atol=1e-9 * np.abs(truth).max())


def test_2d_convergence_fixed_degree_4():
    f = lambda X: np.sin(2 * X[:, 0]) * np.cos(3 * X[:, 1])  # noqa: E731
    ns, errs = [1000, 4000, 16000], []
    for n in ns:
        X = np.random.default_rng(1).uniform(0, 1, (n, 2))
        est = ThirdDerivativeEstimator(degree=4).fit(X, f(X))
        q = X[np.all((X >= 0.2) & (X <= 0.8), axis=1)][:400]
        truth = -8 * np.cos(2 * q[:, 0]) * np.cos(3 * q[:, 1])
        errs.append(np.abs(est.predict(q) - truth).max())
    # with a fixed neighbour count, h ~ n^(-1/2): order >= 1.5 in h is >= 0.75 in n
    assert 2 * slope(ns, errs) >= 1.5


def test_nd_bad_input():
    X = np.random.default_rng(2).uniform(0, 1, (300, 2))
    f = X[:, 0] ** 3
    with pytest.raises(ValueError, match="non-negative integers summing to 3"):
        ThirdDerivativeEstimator(derivative=(2, 2)).fit(X, f)
    with pytest.raises(ValueError, match="1-D only"):
        ThirdDerivativeEstimator(scheme="trapezoid").fit(X, f)
    with pytest.raises(ValueError, match="too few particles: a degree-6 fit in 2 dimensions"):
        ThirdDerivativeEstimator(degree=6).fit(X[:20], f[:20])
    assert ThirdDerivativeEstimator().fit(X[:20], f[:20]).degree_ == 4  # lowered to fit 20
    with pytest.raises(ValueError, match="a degree-3 fit in 2 dimensions needs at least 10"):
        ThirdDerivativeEstimator().fit(X[:9], f[:9])
    with pytest.raises(ValueError, match="X is 1-D .* fitted with 2 features. Reshape your data"):
        ThirdDerivativeEstimator().fit(X, f).predict(X[0])
    est = ThirdDerivativeEstimator().fit(X, f)
    with pytest.raises(ValueError, match="outside the fitted data range"):
        est.predict([[0.5, 1.5]])
    with pytest.raises(ValueError, match="X has 3 features, but the estimator was fitted with 2"):
        est.predict(np.ones((2, 3)) * 0.5)
    line = np.column_stack([np.linspace(0, 1, 100), np.linspace(0, 1, 100)])
    with pytest.raises(ValueError, match="lie on a curve or surface"):  # refused at fit
        ThirdDerivativeEstimator(degree=3).fit(line, line[:, 0] ** 3)


def test_nd_std_and_noise(rng):
    X = rng.uniform(0, 1, (4000, 2))
    y = np.sin(2 * X[:, 0]) * np.cos(3 * X[:, 1]) + 1e-4 * rng.normal(size=4000)
    est = ThirdDerivativeEstimator().fit(X, y)
    assert est.noise_std_ == pytest.approx(1e-4, rel=0.2)
    m, s = est.predict(X[:50], return_std=True)
    assert m.shape == s.shape == (50,) and np.all(s > 0)


def test_vortex_example_quick():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "vortex_2d.py"
    spec = importlib.util.spec_from_file_location("vortex_2d", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = module.main(quick=True)
    assert out["err_f3"] < 1e-3 and out["err_gl"] < 1e-3
