"""The difference-based noise reading: noise plateaus over the orders, a barely resolved
signal decays, and the defaults follow an oscillation sampled 11 times per period."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from sph3learn import ThirdDerivativeEstimator
from sph3learn.selection.differences import ORDERS, difference_noise, difference_sigmas

TWO_PI = 2 * np.pi


@pytest.mark.parametrize("layout", ["grid", "iid"])
def test_white_noise_reads_the_same_at_every_order(layout):
    rng = np.random.default_rng(0)
    x = np.linspace(0, 1, 4000) if layout == "grid" else np.sort(rng.uniform(0, 1, 4000))
    f = np.sin(3 * x) + 1e-3 * rng.standard_normal(4000)
    s = difference_sigmas(x, f[:, None])[:, 0]
    # order 1 still carries the slope (3e-3 per spacing): from order 2 on, noise alone
    np.testing.assert_allclose(s[1:], 1e-3, rtol=0.08)
    d = difference_noise(x, f[:, None])
    assert d.resolved[0] and abs(d.sigma[0] / 1e-3 - 1) < 0.08


def test_merged_duplicates_read_the_noise_of_one_sample():
    # each x twice: the merged particle is a mean of 2 samples (variance sigma^2 / 2)
    rng = np.random.default_rng(1)
    x = np.linspace(0, 1, 2000)
    pairs = np.sin(3 * x)[:, None] + 1e-3 * rng.standard_normal((2000, 2))
    merged = pairs.mean(axis=1, keepdims=True)
    d = difference_noise(x, merged, counts=np.full(2000, 2.0))
    assert abs(d.sigma[0] / 1e-3 - 1) < 0.08


def test_a_barely_resolved_signal_decays_and_is_only_a_bound():
    x = np.arange(400.0)
    signal = np.sin(TWO_PI * x / 11)
    d = difference_noise(x, signal[:, None])
    s = d.by_order[:, 0]
    assert len(s) == len(ORDERS) and np.all(np.diff(s[2:]) < 0)  # falls at every order
    assert not d.resolved[0] and d.sigma[0] < 2e-4  # measured 1.0e-4 (the pilots: 2.3e-2)
    noisy = signal + 2e-3 * np.random.default_rng(0).standard_normal(400)
    d = difference_noise(x, noisy[:, None])
    assert d.resolved[0] and abs(d.sigma[0] / 2e-3 - 1) < 0.15


def test_float32_rounding_reads_its_tail_not_a_dip():
    # the float32 rounding of a smooth function is not white: order 3 dips to 6e-10 while
    # orders 4-8 read 1.9-2.6e-9 (the pilots read 2.4e-9)
    x = np.linspace(0.0, 1.0, 10_000)
    f = (x**3 + 0.01 * np.sin(20 * x)).astype(np.float32).astype(np.float64)
    d = difference_noise(x, f[:, None])
    assert d.resolved[0] and 1.5e-9 < d.sigma[0] < 3e-9


def _fit(x, f):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        est = ThirdDerivativeEstimator().fit(x, f)
        value = est.predict(x)
    return est, value, caught


def test_defaults_follow_an_oscillation_of_eleven_samples_per_period():
    x = np.arange(400.0)
    w = TWO_PI / 11
    truth = -(w**3) * np.cos(w * x)
    inner = slice(40, 360)
    scale = np.mean(np.abs(truth[inner]))
    est, value, caught = _fit(x, np.sin(w * x))
    # the pilots read 0.023 of noise and returned f''' ~ 0 (error 1)
    assert est.noise_std_ == 0.0 and not caught
    assert np.mean(np.abs(value - truth)[inner]) / scale < 1e-4  # measured 2.0e-5
    noisy = np.sin(w * x) + 1e-3 * np.random.default_rng(0).standard_normal(400)
    est, value, caught = _fit(x, noisy)
    assert abs(est.noise_std_ / 1e-3 - 1) < 0.25  # measured 1.12e-3 (the pilots: 2.1e-2)
    # the best fixed setting of a 14 x 5 scan (h 3-40 spacings, degrees 4-12) gives 3.4e-3;
    # before, the defaults smoothed the oscillation away (error 1)
    assert np.mean(np.abs(value - truth)[inner]) / scale < 0.012  # measured 6.0e-3


def test_a_reference_that_misses_the_data_gives_way():
    from sph3learn.local.estimate import FitSettings
    from sph3learn.selection.ladder import h_ladder, probe_indices
    from sph3learn.selection.local import reference_levels

    rng = np.random.default_rng(0)
    x = np.arange(400.0)
    probes = x[probe_indices(400, 48)]
    hs = h_ladder(x, 8, ratio=1.2)
    sigma = np.full((48, 1), 1e-3)
    fast = np.sin(TWO_PI * x / 11) + 1e-3 * rng.standard_normal(400)  # 11 samples per period
    slow = np.sin(TWO_PI * x / 400) + 1e-3 * rng.standard_normal(400)
    first = 6  # h = 14.9 spacings: a window of 45 particles, 5 per basis function of degree 8
    fit = FitSettings(8)
    assert np.all(reference_levels(x, fast[:, None], probes, hs, first, sigma, fit) == 0)
    assert np.all(reference_levels(x, slow[:, None], probes, hs, first, sigma, fit) == first)
