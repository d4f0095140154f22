"""Operational guarantees: pickling, thread safety, determinism, no mutation, bounded memory,
and where ``h="auto"`` lands on the error curve (examples/stability_sweep.py)."""

from __future__ import annotations

import pickle
import tracemalloc
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pandas as pd
import pytest
from helpers import load_script

from sph3learn import ThirdDerivativeEstimator, ThirdDerivativeTransformer, third_derivative

PARAMS = [dict(), dict(h=0.2, degree=5), dict(scheme="cspm", h=0.15), dict(scheme="simpson")]


def data(n=201, seed=0):
    x = np.linspace(0.0, 2.0, n)
    rng = np.random.default_rng(seed)
    return x, np.column_stack([np.sin(3 * x), np.exp(x) + 1e-3 * rng.standard_normal(n)])


@pytest.mark.parametrize("params", PARAMS)
def test_pickle_round_trip_is_bit_identical(params):
    """A fitted estimator unpickles to bit-identical predictions."""
    x, y = data()
    est = ThirdDerivativeEstimator(**params).fit(x, y)
    q = x[20:-20]
    clone = pickle.loads(pickle.dumps(est))
    np.testing.assert_array_equal(clone.predict(q), est.predict(q))


@pytest.mark.parametrize("params", PARAMS[:3])
def test_concurrent_predict_is_identical(params):
    """Eight threads predicting at once give the single-threaded result, bit for bit."""
    x, y = data(2001)
    est = ThirdDerivativeEstimator(**params).fit(x, y)
    q = np.linspace(0.0, 2.0, 3001)
    reference = est.predict(q)
    with ThreadPoolExecutor(max_workers=8) as pool:
        results = list(pool.map(lambda _: est.predict(q), range(16)))
    for r in results:
        np.testing.assert_array_equal(r, reference)


@pytest.mark.parametrize("params", PARAMS)
def test_refit_is_deterministic(params):
    """Fitting twice (same or fresh estimator) gives identical h_, degree_ and predictions."""
    x, y = data()
    est = ThirdDerivativeEstimator(**params)
    a = est.fit(x, y).predict(x[20:-20]), est.h_, est.degree_
    b = est.fit(x, y).predict(x[20:-20]), est.h_, est.degree_
    fresh = ThirdDerivativeEstimator(**params).fit(x, y)
    c = fresh.predict(x[20:-20]), fresh.h_, fresh.degree_
    for other in (b, c):
        np.testing.assert_array_equal(a[0], other[0])
        for mine, theirs in zip(a[1:], other[1:]):
            np.testing.assert_array_equal(mine, theirs)


def test_inputs_are_never_modified():
    """Estimator, transformer and third_derivative leave their inputs untouched (unsorted x,
    duplicates, NaN with nan_policy='omit')."""
    rng = np.random.default_rng(1)
    x = rng.permutation(np.concatenate([np.linspace(0, 1, 60), [0.5, 0.5]]))
    y = np.sin(3 * x)
    y[7] = np.nan
    df, d2f = 3 * np.cos(3 * x), -9 * np.sin(3 * x)
    frozen = [a.copy() for a in (x, y, df, d2f)]
    est = ThirdDerivativeEstimator(nan_policy="omit").fit(x, y)
    est.predict(x), est.predict_derivatives(x)
    ThirdDerivativeEstimator(scheme="cspm", h=0.1, nan_policy="omit").fit(x, y, df, d2f).predict(x)
    X = np.vstack([y, 2 * np.sin(3 * x)])  # one complete row to choose h from
    Xc = X.copy()
    ThirdDerivativeTransformer(x=x, nan_policy="omit").fit(X).transform(X)
    frame = pd.DataFrame({"x": x, "a": y, "b": np.cos(x)})
    fc = frame.copy()
    third_derivative(frame, x="x", nan_policy="omit")
    third_derivative(frame, x="x", nan_policy="omit", h=0.2, degree=4)
    for a, b in zip((x, y, df, d2f), frozen):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(X, Xc)
    pd.testing.assert_frame_equal(frame, fc)


@pytest.mark.slow
def test_predict_memory_is_bounded_by_chunking():
    """predict on n = 1e6 with h = 20 spacings (a 61-particle window), degree 4: the peak
    traced allocation stays far below one full (n x window) float64 array (488 MB).

    Measured here: peak 92-108 MB (the core changed meanwhile), ~50 MB of it the O(n) outputs
    and per-query arrays; 5-11 s on 2 cores.
    """
    n = 10**6
    x = np.linspace(0.0, 1.0, n)
    est = ThirdDerivativeEstimator(h=20.0 / n, degree=4).fit(x, np.sin(x))
    window = 2 * int(1.5 * 20) + 1
    tracemalloc.start()
    try:
        out = est.predict(x)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert out.shape == (n,) and np.all(np.isfinite(out))
    assert peak < n * window * 8 / 3, f"peak {peak / 2**20:.0f} MiB"


def sweep_module():
    return load_script("examples/stability_sweep.py")


@pytest.mark.parametrize("name", ["exp", "sin"])
def test_auto_h_lands_near_the_error_minimum(name):
    """On exact data, h="auto" (most accurate, rtol=0) errs at most 3x the best h on the sweep.

    201 i.i.d. particles of [0, 1]; measured 1.4x (exp) and 1.7x (sin 4x), were 5.5x and 4.9x
    before the selector extrapolated the error of the top degree from the convergence in
    degree, scored the max over the probes and refined h by half ladder steps."""
    h_grid, errors, h_auto, err_auto = sweep_module().auto_vs_sweep(name, rtol=0.0)
    assert np.isfinite(err_auto) and h_grid.min() <= h_auto <= h_grid.max()
    assert err_auto <= 3.0 * np.nanmin(errors), (err_auto, np.nanmin(errors), h_auto)
