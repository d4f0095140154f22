"""The noisy ladders' binned pseudo-particles (sph3learn.local.binning)."""

from __future__ import annotations

import numpy as np
import pytest

from sph3learn.local.binning import BIN_POINTS, BinnedLadder, bin_consecutive
from sph3learn.local.estimate import FitSettings
from sph3learn.local.window1d import corrected_1d
from sph3learn.selection.robust import (
    CLIP,
    PILOT_DEGREE,
    PILOT_PARTICLES,
    clip_residuals,
    prefit_clip,
)


def test_bin_consecutive_keeps_counts_ends_and_centroids() -> None:
    x = np.arange(11, dtype=float) * 0.5 + 1e6
    f = np.column_stack([x - 1e6, 2 * (x - 1e6)])
    counts = np.arange(1, 12, dtype=float)
    xb, fb, cb = bin_consecutive(x, f, counts, 4)
    # runs: [0], [1..4], [5..8], [9], [10]
    np.testing.assert_array_equal(cb, [1, 2 + 3 + 4 + 5, 6 + 7 + 8 + 9, 10, 11])
    assert xb[0] == x[0] and xb[-1] == x[-1]
    run = slice(1, 5)
    centroid = np.sum(counts[run] * x[run]) / np.sum(counts[run])
    assert xb[1] == pytest.approx(centroid, abs=1e-12 * 1e6)
    np.testing.assert_allclose(fb[:, 1], 2 * fb[:, 0], rtol=1e-15)
    assert cb.sum() == counts.sum()


def test_narrow_windows_are_the_particles_themselves() -> None:
    rng = np.random.default_rng(3)
    x = np.sort(rng.uniform(0, 1, 5000))
    f = (np.sin(5 * x) + rng.normal(0, 1e-3, 5000))[:, None]
    probes = x[::250]
    h = 0.5 * BIN_POINTS / 5000  # support 1.5 h: under 2 BIN_POINTS particles
    fit = FitSettings(6, moment_degree=12)
    a = BinnedLadder(x, f).fit(probes, h, fit)
    b = corrected_1d(x, f, probes, h, fit)
    np.testing.assert_array_equal(a.values, b.values)
    np.testing.assert_array_equal(a.weight_norm, b.weight_norm)


def test_wide_windows_agree_with_the_particles_within_the_noise() -> None:
    """At resolved levels the binned fit is the full fit to ~1e-2 of its standard error."""
    rng = np.random.default_rng(1)
    n, sigma = 100_000, 1e-3
    for x in (np.linspace(0, 1, n), np.sort(rng.uniform(0, 1, n))):
        f = (np.sin(2 * np.pi * x) + rng.normal(0, sigma, n))[:, None]
        probes = x[np.linspace(0, n - 1, 48).astype(int)]
        ladder = BinnedLadder(x, f)
        for h, degree in ((0.02, 6), (0.08, 8), (0.25, 8)):
            fit = FitSettings(degree, moment_degree=12)
            assert ladder.factors(probes, np.full(48, h)).max() >= 8
            full = corrected_1d(x, f, probes, h, fit)
            binned = ladder.fit(probes, h, fit)
            se = sigma * full.weight_norm[:, 0]
            gap = np.abs(binned.values[:, 0, 0] - full.values[:, 0, 0]) / se
            assert gap.max() < 0.1
            np.testing.assert_allclose(binned.weight_norm, full.weight_norm, rtol=0.01)


def test_binned_grid_fit_is_exact_on_quartics_in_the_interior() -> None:
    """Runs of equal length on a grid smooth f by a box, which leaves f''' of a quartic."""
    n = 40_000
    x = np.linspace(-1, 1, n)
    f = (0.3 * x**4 - x**3 + 2 * x)[:, None]
    probes = np.array([-0.3, 0.0, 0.2, 0.35])
    fit = FitSettings(6, moment_degree=12)
    r = BinnedLadder(x, f).fit(probes, 0.4, fit)
    np.testing.assert_allclose(r.values[:, 0, 0], 7.2 * probes - 6.0, atol=1e-11)


@pytest.mark.parametrize("layout", ["grid", "iid"])
def test_second_clip_pass_refits_only_the_windows_it_changed(layout: str) -> None:
    """prefit_clip's second pass equals a full second pass (the end windows included)."""
    rng = np.random.default_rng(5)
    n = 4000
    x = np.linspace(0, 1, n) if layout == "grid" else np.sort(rng.uniform(0, 1, n))
    f = np.sin(6 * x) + rng.standard_t(3, n) * 1e-3
    # outliers where the end rows' windows (centred h inside the ends) reach, not their own
    f[[2, 30, 1700, n - 31]] += 0.1
    F = f[:, None]
    share = layout == "grid"
    out = prefit_clip(x, F, share_grid=share)
    h = 0.5 * PILOT_PARTICLES * (x[-1] - x[0]) / (n - 1)
    fit = FitSettings(PILOT_DEGREE)
    first = corrected_1d(x, F, x, h, fit, (0,), need_norm=False, share_grid=share)
    once = clip_residuals(F, first.values[:, 0, :], CLIP)
    again = corrected_1d(x, once.f, x, h, fit, (0,), need_norm=False, share_grid=share)
    twice = clip_residuals(F, again.values[:, 0, :], CLIP)
    assert out is not None and out.moved == twice.moved >= 4
    np.testing.assert_allclose(out.f, twice.f, rtol=0, atol=1e-13)
    np.testing.assert_allclose(out.scale, twice.scale, rtol=1e-10)
    np.testing.assert_allclose(out.tails, twice.tails, rtol=1e-10)


def test_end_windows_factored_once_give_the_same_weights_alone_or_together() -> None:
    """Queries within h of an end share one window, factored once; each one's weights are
    the same bits whichever queries come with it, and as with the window repeated."""
    from sph3learn.local.basis import local_polynomial_weights
    from sph3learn.local.window1d import corrected_weights_1d

    x = np.linspace(0.0, 2.0, 4000)
    fit = FitSettings(8)
    together = corrected_weights_1d(x, x[:60], 0.15, fit, (3,))
    for i in (0, 5, 59):
        alone = corrected_weights_1d(x, x[[i]], 0.15, fit, (3,))
        width = alone.weights.shape[1]
        np.testing.assert_array_equal(alone.weights[0], together.weights[i, :width])
    rng = np.random.default_rng(2)
    U = np.sort(rng.uniform(-1, 1, 700))[:, None]
    W = (1 - U[:, 0] ** 2) ** 3
    u0 = rng.uniform(-1, -0.4, (9, 1))
    orders = np.array([[3], [0]])
    shared = local_polynomial_weights(U[None], W[None], u0, 10, orders, window=np.zeros(9, int))
    each = local_polynomial_weights(
        np.repeat(U[None], 9, 0), np.repeat(W[None], 9, 0), u0, 10, orders
    )
    np.testing.assert_array_equal(shared.weights, each.weights)
    np.testing.assert_array_equal(shared.rcond, each.rcond)
