"""The grid filter is a property of the fitted model (issue 25): one set of taps per setting.

A node's estimate must not depend on which other queries are asked with it,
and :meth:`weights` must give the taps :meth:`evaluate` applies.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from sph3learn import ThirdDerivativeEstimator
from sph3learn.exceptions import Sph3learnWarning

X = np.linspace(0.0, 2.0, 4000)


def _fit(x: np.ndarray, **params) -> tuple[ThirdDerivativeEstimator, np.ndarray]:
    y = np.sin(3 * x) + 1e-3 * np.random.default_rng(7).normal(size=len(x))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Sph3learnWarning)
        return ThirdDerivativeEstimator(**params).fit(x, y), y


@pytest.mark.parametrize("params", [{"h": 0.15, "degree": 5}, {"h": 0.02, "degree": 7}])
def test_one_node_or_all_give_the_same_number(params):
    est, _ = _fit(X, **params)
    full = est.predict(X)
    scale = np.max(np.abs(full))
    for rows in ([2000], [5, 2000, 3990], list(range(1000, 1040)), list(range(0, 4000, 7))):
        assert np.max(np.abs(est.predict(X[rows]) - full[rows])) <= 1e-13 * scale


def test_weights_carry_the_filters_taps():
    est, y = _fit(X, h=0.15, degree=5)
    filt = est.model_.scheme.grid_filter()
    assert filt is not None and filt.first < 2000 < filt.last
    row = est.model_.weights(X[[2000]][:, None]).matrix().toarray()[0]
    taps = np.zeros(len(X))
    taps[2000 + filt.low : 2000 + filt.low + len(filt.taps)] = filt.taps[:, 3] / filt.h**3
    assert np.allclose(row, taps, rtol=1e-15, atol=0)  # the same taps, unscaled
    W = est.model_.weights(X[:, None])
    full = est.predict(X)
    diff, scale = np.abs(W.apply(y).ravel() - full), np.max(np.abs(full))
    rows, _ = filt.nodes(X, X)
    assert np.max(diff[rows]) <= 1e-12 * scale  # the same taps, summed in another order (3.4e-13)
    # the other rows: a solve by moments against explicit weights, both one fit per node
    # (measured 9.3e-12 of scale at the ends, 15x eps sum|w f|)
    assert np.max(diff) <= 1e-10 * scale


def test_a_node_off_the_grid_by_rounding_keeps_its_neighbours_off_the_filter():
    """A position 1e-9 spacings off its node: still a grid for the particles, but the
    nodes whose windows hold it are fitted one by one, whatever else is queried."""
    x = X.copy()
    x[2500] += 1e-9 * (X[1] - X[0])
    est, y = _fit(x, h=0.15, degree=5)
    filt = est.model_.scheme.grid_filter()
    assert filt is not None
    rows, _ = filt.nodes(x, x)
    served = np.zeros(len(x), dtype=bool)
    served[rows] = True
    reach = -filt.low
    assert not served[2500 - reach : 2500 + reach + 1].any()
    assert served[2500 - reach - 1] and served[2500 + reach + 1]
    full = est.predict(x)
    scale = np.max(np.abs(full))
    for rows in ([2500], list(range(2400, 2600)), list(range(0, 4000, 37))):
        assert np.max(np.abs(est.predict(x[rows]) - full[rows])) <= 1e-12 * scale


def test_between_nodes_the_blend_is_exact_for_the_degree():
    """Queries between served nodes: the Taylor blend of the two nodes, exact to degree p."""
    x = np.linspace(-1.0, 1.0, 2001)
    y = 1.0 + x - 2 * x**2 + 0.5 * x**3 - x**4 + 0.25 * x**5
    est = ThirdDerivativeEstimator(h=0.05, degree=5).fit(x, y)
    q = np.random.default_rng(3).uniform(-0.8, 0.8, 500)
    truth = 3.0 - 24 * q + 15 * q**2
    assert np.max(np.abs(est.predict(q) - truth)) <= 1e-8 * np.max(np.abs(truth))
    derivs = est.predict_derivatives(q)
    assert np.max(np.abs(derivs[:, 1] - (1 - 4 * q + 1.5 * q**2 - 4 * q**3 + 1.25 * q**4))) <= 1e-9


def test_between_nodes_weights_norms_and_continuity():
    est, y = _fit(X, h=0.15, degree=5)
    rng = np.random.default_rng(4)
    q = np.concatenate([rng.uniform(0.3, 1.7, 300), X[1000] + np.array([1e-9, -1e-9])])
    values, std = est.predict(q, return_std=True)
    W = est.model_.weights(q[:, None])
    scale = np.max(np.abs(values))
    assert np.max(np.abs(W.apply(y).ravel() - values)) <= 1e-12 * scale
    # the standard error is sigma ||w||: the blend's own rows
    norms = np.sqrt(np.asarray(W.matrix().multiply(W.matrix()).sum(axis=1))).ravel()
    sigma = est.model_.noise_std()[0]
    assert np.allclose(std, sigma * norms, rtol=1e-10)
    # continuous at a node: a query 1e-9 away gives the node's value
    at_node = est.predict(X[[1000]])[0]
    assert np.max(np.abs(values[-2:] - at_node)) <= 1e-6 * abs(at_node)


def test_between_nodes_as_accurate_as_a_fit_there():
    """The blend against the direct local fit at the same off-node queries (noisy data)."""
    x = np.linspace(0.0, 2.0, 20000)
    noise = 1e-6 * np.random.default_rng(5).normal(size=len(x))
    y = np.sin(3 * x) + noise
    est = ThirdDerivativeEstimator(h=100 * (x[1] - x[0]), degree=5).fit(x, y)
    q = np.sort(np.random.default_rng(6).uniform(0.2, 1.8, 2000))
    blended = est.predict(q)
    direct = est.model_.scheme.evaluate(q[:, None], np.array([[3]]), False, direct=True)
    direct = direct.values[:, 0, 0]
    truth = -27 * np.cos(3 * q)
    rms = [np.sqrt(np.mean((v - truth) ** 2)) for v in (blended, direct)]
    assert rms[0] <= 1.05 * rms[1]  # measured: 6.31 against 6.32
