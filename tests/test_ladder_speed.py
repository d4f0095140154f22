"""The shortcuts of the small-n ladder equal the general path to rounding.

* :func:`sph3learn.local.moments1d.moment_fit` forms the moments once per
  distinct window, from the window's own particles (no padding);
* :func:`sph3learn.local.convolve1d.grid_weights_1d` serves the interior rows of
  a uniform grid from one filter, and
  :func:`sph3learn.local.convolve1d.pilot_weights_1d` the noise pilots of several
  degrees from one Gram matrix;
* ``corrected_1d(..., share_grid=True)`` -- used by the noisy ladders
  (:func:`sph3learn.selection.ladder.ladder_estimates`) and the residual test --
  evaluates interior grid nodes whose windows have one shape with one filter.
"""

from __future__ import annotations

import numpy as np
import pytest

from sph3learn.local import convolve1d, moments1d
from sph3learn.local.convolve1d import grid_weights_1d
from sph3learn.local.estimate import FitSettings
from sph3learn.local.window1d import _direct_fit, _ranges, corrected_1d, corrected_weights_1d
from sph3learn.selection import ladder, noise
from sph3learn.selection.ladder import LadderSpec, ladder_estimates, noisy_ladder, probe_indices


def _series(n: int, grid: bool, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, 1.0, n) if grid else np.sort(rng.uniform(0.0, 1.0, n))
    f = np.column_stack([np.sin(2 * np.pi * x + 1.0), np.exp(x)]) + rng.normal(0, 1e-3, (n, 2))
    return x, f


@pytest.mark.parametrize("grid", [True, False])
@pytest.mark.parametrize("degree", [4, 6])
def test_moment_fit_matches_direct_per_window(grid: bool, degree: int) -> None:
    """Shared windows (both ends clipped) and ragged windows give the direct fit's numbers."""
    x, f = _series(400, grid)
    probes = x[probe_indices(len(x))]
    hs = np.array([0.05, 0.2, 0.45, 0.5])
    queries, h = np.tile(probes, len(hs)), np.repeat(hs, len(probes))
    fit = FitSettings(degree)
    rg = _ranges(x, queries, h, fit)
    assert len(moments1d.unique_windows(rg)[0]) < len(queries)  # some windows are shared
    values, norm, rounding, rcond = moments1d.moment_fit(x, f, rg, queries, fit, (3, 0))
    ref = _direct_fit(x, f, queries, h, fit, (3, 0), True)
    scale = ref[1][:, :, None] * 1e-3  # the noise's standard error
    assert np.all(np.abs(values - ref[0]) <= 1e-9 * scale + 1e-12 * np.abs(ref[0]))
    np.testing.assert_allclose(norm, ref[1], rtol=1e-9)
    np.testing.assert_allclose(rounding, ref[2], rtol=1e-9)
    assert np.all(rcond > 0)


def test_moment_fit_one_query_at_a_time() -> None:
    """The batched, deduplicated fit equals each query fitted alone (to rounding)."""
    x, f = _series(300, True)
    queries = np.concatenate([x[:40:3], x[-40::3], x[100:200:7]])
    h = np.full(len(queries), 0.3)
    fit = FitSettings(8, moment_degree=12)
    batch = corrected_1d(x, f, queries, h, fit)
    for q in range(len(queries)):
        one = corrected_1d(x, f, queries[q : q + 1], h[q : q + 1], fit)
        np.testing.assert_allclose(batch.values[q], one.values[0], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(batch.weight_norm[q], one.weight_norm[0], rtol=1e-12)


@pytest.mark.parametrize("window", ["triweight", "uniform", "epanechnikov"])
@pytest.mark.parametrize("count", [16, 22, 64])
def test_grid_weights_match_general(window: str, count: int) -> None:
    """Filter rows apply as the per-row weights do, to rounding."""
    x, f = _series(500, True)
    rows = np.unique(np.linspace(0, 499, 500).round().astype(np.intp))
    h = noise.rank_half_widths(x, rows, count)
    for degree in (2, 6, 10):
        fit = FitSettings(degree, window)
        fast = grid_weights_1d(x, rows, h, fit, (0,))
        slow = corrected_weights_1d(x, x[rows], h, fit, (0,))
        a = np.einsum("qm,qmk->qk", fast.weights[:, :, 0], f[fast.index])
        b = np.einsum("qm,qmk->qk", slow.weights[:, :, 0], f[slow.index])
        np.testing.assert_allclose(a, b, rtol=1e-11, atol=0)
        own, sq = [], []  # the self weight and the norm pilot_sigma reads
        for w in (fast, slow):
            own.append(np.where(w.index == rows[:, None], w.weights[:, :, 0], 0.0).sum(axis=1))
            sq.append(np.einsum("qm,qm->q", w.weights[:, :, 0], w.weights[:, :, 0]))
        np.testing.assert_allclose(own[0], own[1], rtol=1e-11, atol=1e-14)
        np.testing.assert_allclose(sq[0], sq[1], rtol=1e-11)
        np.testing.assert_array_equal(fast.h, slow.h)


def test_grid_weights_fall_back_off_grid() -> None:
    """Non-uniform positions take the general path, unchanged."""
    x, _ = _series(500, False)
    rows = np.arange(500)
    h = noise.rank_half_widths(x, rows, 22)
    fit = FitSettings(6)
    fast = grid_weights_1d(x, rows, h, fit, (0,))
    slow = corrected_weights_1d(x, x[rows], h, fit, (0,))
    np.testing.assert_array_equal(fast.index, slow.index)
    np.testing.assert_array_equal(fast.weights, slow.weights)


@pytest.mark.parametrize("grid", [True, False])
@pytest.mark.parametrize("n", [300, 1000])
def test_noise_std_unchanged_by_shortcuts(
    n: int, grid: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The pilots' filters and shared Gram matrices change ``noise_std`` by rounding only."""
    x, f = _series(n, grid)
    exact = np.column_stack([np.exp(x), np.sin(3 * x)])
    fast = noise.noise_std(x, f), noise.noise_std(x, exact)

    def general(x, rows, h, fit, orders=(3,)):  # type: ignore[no-untyped-def]
        return corrected_weights_1d(x, x[rows], h, fit, orders)

    def pilots(x, rows, h, window, degrees):  # type: ignore[no-untyped-def]
        out = {}
        for p in degrees:
            try:
                out[p] = corrected_weights_1d(x, x[rows], h, FitSettings(p, window), (0,))
            except ValueError:
                out[p] = None
        return out

    monkeypatch.setattr(noise, "grid_weights_1d", general)
    monkeypatch.setattr(noise, "pilot_weights_1d", pilots)
    np.testing.assert_allclose(fast[0], noise.noise_std(x, f), rtol=1e-9)
    np.testing.assert_array_equal(fast[1], noise.noise_std(x, exact))
    assert np.all(fast[1] == 0.0)


@pytest.mark.parametrize("grid", [True, False])
def test_nested_pilot_weights_match_own(grid: bool) -> None:
    x, f = _series(700, grid)
    rows = np.arange(0, 700, 2)
    for count, degrees in ((64, (10, 6, 4, 2)), (16, (6, 4, 2))):
        h = noise.rank_half_widths(x, rows, count)
        both = convolve1d.pilot_weights_1d(x, rows, h, "triweight", degrees)
        for p in degrees:
            own = grid_weights_1d(x, rows, h, FitSettings(p), (0,))
            w = both[p]
            assert w is not None
            a = np.einsum("qm,qmk->qk", w.weights[:, :, 0], f[w.index])
            b = np.einsum("qm,qmk->qk", own.weights[:, :, 0], f[own.index])
            np.testing.assert_allclose(a, b, rtol=1e-11, atol=0)
            np.testing.assert_array_equal(w.h, own.h)


@pytest.mark.parametrize("n", [300, 1000])
@pytest.mark.parametrize("degree", [4, 6, 8])
def test_ladder_filter_matches_general(
    n: int, degree: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The noisy ladder's grid filter changes its estimates and errors by rounding only."""
    x, f = _series(n, True)
    probes = x[probe_indices(n)]
    spec = LadderSpec(np.full((len(probes), 2), 1e-3))
    fast = noisy_ladder(x, f, probes, degree, spec)
    monkeypatch.setattr(ladder, "SHARE_GRID", False)
    slow = noisy_ladder(x, f, probes, degree, spec)
    assert fast is not None and slow is not None
    np.testing.assert_array_equal(fast[0], slow[0])
    finite = np.isfinite(slow[1])
    np.testing.assert_array_equal(finite, np.isfinite(fast[1]))
    se = slow[2][finite]
    assert np.all(np.abs(fast[1][finite] - slow[1][finite]) <= 1e-9 * se)
    np.testing.assert_allclose(fast[2][finite], se, rtol=1e-9)


@pytest.mark.parametrize("degree", [4, 10])
@pytest.mark.parametrize("h", [0.02, 0.1, 0.3])
def test_shared_grid_fit_matches_own_fits(degree: int, h: float) -> None:
    """``share_grid`` (moment and direct paths, orders 3 and 0) equals the per-window fits."""
    x, f = _series(600, True)
    queries = np.concatenate([x[::5], x[1::7]])
    fit = FitSettings(degree, moment_degree=12)
    own = corrected_1d(x, f, queries, h, fit, (3, 0))
    shared = corrected_1d(x, f, queries, h, fit, (3, 0), share_grid=True)
    se = own.weight_norm[:, :, None] * 1e-3
    assert np.all(np.abs(shared.values - own.values) <= 1e-9 * se + 1e-13 * np.abs(own.values))
    np.testing.assert_allclose(shared.weight_norm, own.weight_norm, rtol=1e-9)
    np.testing.assert_allclose(shared.rounding, own.rounding, rtol=1e-6)
    np.testing.assert_array_equal(shared.reach, own.reach)
    off = corrected_1d(x, f, queries, h, fit, (3, 0), need_norm=False, share_grid=True)
    np.testing.assert_allclose(off.values, shared.values, rtol=1e-12, atol=1e-9)


def test_shared_grid_off_grid_is_the_general_path() -> None:
    x, f = _series(600, False)
    fit = FitSettings(6)
    own = corrected_1d(x, f, x[::3], 0.1, fit)
    shared = corrected_1d(x, f, x[::3], 0.1, fit, share_grid=True)
    np.testing.assert_array_equal(shared.values, own.values)
    np.testing.assert_array_equal(shared.weight_norm, own.weight_norm)


def test_exact_ladder_is_not_shared(monkeypatch: pytest.MonkeyPatch) -> None:
    """Exact data (no noise) keep every probe's own fit: bit-identical ladders."""
    x = np.linspace(0.0, 1.0, 400)
    f = np.exp(x)[:, None]
    probes = x[probe_indices(400)]
    spec = LadderSpec(np.zeros(1), check_residual=True)
    fast = noisy_ladder(x, f, probes, 6, spec)
    monkeypatch.setattr(ladder, "SHARE_GRID", False)
    slow = noisy_ladder(x, f, probes, 6, spec)
    assert fast is not None and slow is not None
    for a, b in zip(fast, slow):
        np.testing.assert_array_equal(a, b)


def test_residual_correlation_unchanged() -> None:
    x, f = _series(1000, True)
    fast = noise.residual_correlation(x, f)
    n, (degree, particles) = len(x), noise.CORRELATION_PILOT
    first = np.unique(np.linspace(0, n - 2, min(n - 1, noise.CORRELATION_PAIRS)).round())
    rows = np.concatenate([first, first + 1]).astype(np.intp)
    h = 0.5 * particles / (n - 1)
    e = f[rows] - corrected_1d(x, f, x[rows], h, FitSettings(degree), (0,)).values[:, 0, :]
    a, b = e[: len(first)], e[len(first) :]
    a, b = a - a.mean(axis=0), b - b.mean(axis=0)
    slow = np.einsum("ij,ij->j", a, b) / np.sqrt(
        np.einsum("ij,ij->j", a, a) * np.einsum("ij,ij->j", b, b)
    )
    np.testing.assert_allclose(fast, slow, rtol=1e-9)


def test_ladder_estimates_iid_unchanged(monkeypatch: pytest.MonkeyPatch) -> None:
    """Off the grid the filter never applies: the ladder is the general one exactly."""
    x, f = _series(500, False)
    probes = x[probe_indices(500)]
    hs = ladder.h_ladder(x, 6, ratio=1.2)
    spec = LadderSpec(np.full(2, 1e-3))
    fast = ladder_estimates(x, f, probes, hs, 6, spec)
    monkeypatch.setattr(ladder, "SHARE_GRID", False)
    slow = ladder_estimates(x, f, probes, hs, 6, spec)
    np.testing.assert_array_equal(fast[0], slow[0])
    np.testing.assert_array_equal(fast[1], slow[1])


def test_uniform_check() -> None:
    x = np.linspace(0.0, 1.0, 101)
    assert convolve1d._uniform(x)
    x[50] += 1e-9
    assert not convolve1d._uniform(x)
