"""Noise level of the samples, from residuals of local polynomial pilot fits.

Difference-based estimators (Rice 1984; Gasser, Sroka & Jennen-Steinmetz 1986;
Hall, Kay & Titterington 1990) take pseudo-residuals of a few neighbours.  On a
smooth function their bias is of the order of the neighbour spacing to the
power of the difference order, which for exact data of a few hundred samples is
far above the rounding level, so "exact" data would look noisy.  Here the
pseudo-residuals are those of wide local polynomial fits of the corrected
scheme, whose bias on smooth data is at the rounding level:

.. math::
    e_i = f_i - \\hat f(x_i) = f_i - \\sum_j w_{ij} f_j, \\qquad
    \\mathrm{Var}(e_i) = \\sigma^2 \\Big(1 - 2 w_{ii} + \\sum_j w_{ij}^2\\Big),

and ``sigma`` is estimated robustly by ``1.4826 * median(|e_i| / sqrt(1 - 2 w_ii +
sum_j w_ij^2))``.  Several pilot fits (degrees and widths) are tried and the
smallest estimate is kept: every pilot over-estimates ``sigma`` by its own bias,
so the least biased pilot gives the smallest value.  Noise shows as a plateau
over the pilot degree; where the two highest-degree pilots still differ by more
than :data:`PLATEAU_RATIO` the residuals are bias (few particles on exact data;
measured: docs/measurements.md) and 0 is returned, as the N-D estimator does.
Residuals are evaluated at no more than :data:`MAX_RESIDUALS` particles spread
evenly by rank.  An estimate below ``RELATIVE_FLOOR * rms(f)`` is reported as 0 (exact data).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import median_filter
from scipy.spatial import cKDTree

from ..local.basis import RCOND_MIN
from ..local.convolve1d import grid_weights_1d, pilot_weights_1d
from ..local.estimate import FitSettings
from ..local.knn import basis_size, knn_weights
from ..local.window1d import WindowWeights, corrected_1d, min_particles
from ..local.windows import chunks

FloatArray = NDArray[np.float64]

MAX_RESIDUALS = 1000
RELATIVE_FLOOR = 1e-12
PILOT_DEGREES = (2, 4, 6, 10)
PILOT_NEIGHBOURS = (16, 64)
MAD_TO_SIGMA = 1.482602218505602
ND_PILOT_DEGREES = {2: (2, 4, 6, 8), 3: (2, 4, 6)}
PILOT_FLOPS = 2e10
"""Largest cost (``rows K C(p+d, d)^2``) of one N-D pilot fit: higher-degree pilots in
high dimensions are skipped (3000 points in 10-D once asked for a 9.9 GiB array)."""

PLATEAU_RATIO = 4.0


def noise_std(
    x: FloatArray, f: FloatArray, window: str = "triweight", counts: FloatArray | None = None
) -> FloatArray:
    """Estimate the noise standard deviation of each column of ``f``.

    Parameters
    ----------
    x : ndarray (n,)
        Sorted distinct positions.
    f : ndarray (n, k)
        Samples.
    window : str
        Window of the pilot fits.

    Returns
    -------
    ndarray (k,)
        ``sigma`` per column; 0 where the data are exact to rounding.

    Examples
    --------
    >>> import numpy as np
    >>> x = np.linspace(0, 1, 500)
    >>> float(noise_std(x, np.sin(3 * x)[:, None])[0])
    0.0
    >>> noisy = np.sin(3 * x) + 0.01 * np.random.default_rng(0).normal(size=500)
    >>> round(float(noise_std(x, noisy[:, None])[0]), 3)
    0.01
    """
    n = len(x)
    rows = np.unique(np.linspace(0, n - 1, min(n, MAX_RESIDUALS)).round().astype(np.intp))
    # the pilots of one particle count share their windows: their weights come from one
    # Gram matrix at the highest degree (pilot_weights_1d), made when first needed
    plan: dict[int, list[int]] = {}
    for degree in PILOT_DEGREES[::-1]:
        for neighbours in PILOT_NEIGHBOURS:
            if n >= max(min_particles(degree) + 2, neighbours // 2):
                plan.setdefault(max(neighbours, 2 * min_particles(degree)), []).append(degree)
    made: dict[int, dict[int, WindowWeights | None]] = {}
    by_degree = []  # best estimate of each pilot degree, highest degree first
    # the least biased pilots first: on exact data the first one already reaches
    # the floor, and the minimum over the rest could only stay at 0
    for degree in PILOT_DEGREES[::-1]:
        best = np.full(f.shape[1], np.inf)
        for neighbours in PILOT_NEIGHBOURS:
            if n < max(min_particles(degree) + 2, neighbours // 2):
                continue
            count = max(neighbours, 2 * min_particles(degree))
            if count not in made:
                h = rank_half_widths(x, rows, count)
                made[count] = pilot_weights_1d(x, rows, h, window, tuple(plan[count]))
            w = made[count][degree]
            if w is None:  # singular even widened
                continue
            sigma = pilot_sigma(f, rows, w.index, w.weights[:, :, 0], counts=counts)
            if sigma is not None:
                best = np.minimum(best, sigma)
                if not np.any(exact_to_zero(best, f)):
                    return np.zeros(f.shape[1])
        if np.all(np.isfinite(best)):
            by_degree.append(best)
    if not by_degree:
        return np.zeros(f.shape[1])
    best = np.min(by_degree, axis=0)
    if len(by_degree) >= 2:  # still falling with the degree: bias, not noise
        best = np.where(by_degree[0] * PLATEAU_RATIO < by_degree[1], 0.0, best)
    return exact_to_zero(best, f)


def looks_exact(
    x: FloatArray, f: FloatArray, window: str = "triweight", counts: FloatArray | None = None
) -> NDArray[np.bool_]:
    """Whether each column is exact to rounding by the least biased pilot alone.

    The first test :func:`noise_std` makes (degree 10 over 16 neighbours),
    without the further pilots that measure a noise level: enough to decide
    whether exact data may be thinned.

    Returns
    -------
    ndarray (k,) of bool
        ``False`` where the pilot cannot run or its residuals exceed rounding.

    Examples
    --------
    >>> x = np.linspace(0, 1, 500)
    >>> noisy = np.sin(3 * x) + 1e-6 * np.random.default_rng(0).normal(size=500)
    >>> looks_exact(x, np.column_stack([np.sin(3 * x), noisy])).tolist()
    [True, False]
    """
    n, k = len(x), f.shape[1]
    degree, neighbours = PILOT_DEGREES[-1], PILOT_NEIGHBOURS[0]
    if n < max(min_particles(degree) + 2, neighbours // 2):
        return np.zeros(k, dtype=bool)
    rows = np.unique(np.linspace(0, n - 1, min(n, MAX_RESIDUALS)).round().astype(np.intp))
    h = rank_half_widths(x, rows, max(neighbours, 2 * min_particles(degree)))
    try:
        w = grid_weights_1d(x, rows, h, FitSettings(degree, window), (0,))
    except ValueError:
        return np.zeros(k, dtype=bool)
    sigma = pilot_sigma(f, rows, w.index, w.weights[:, :, 0], counts=counts)
    if sigma is None:
        return np.zeros(k, dtype=bool)
    return exact_to_zero(sigma, f) == 0


def rank_half_widths(x: FloatArray, rows: NDArray[np.intp], count: int) -> FloatArray:
    """Half-widths ``0.5 count dx_i`` with ``dx_i`` the mean spacing of the ``count`` particles
    around ``rows`` (by rank): on a uniform grid ``0.5 count`` spacings everywhere, and on
    a fine-then-coarse grid as many particles per window in both parts.

    Examples
    --------
    >>> x = np.concatenate([np.linspace(0, 1, 21), np.arange(2.0, 11.0)])
    >>> rank_half_widths(x, np.array([0, 29]), 4).round(3).tolist()
    [0.1, 2.0]
    """
    n = len(x)
    count = min(count, n)
    lo = np.clip(rows - count // 2, 0, n - count)
    hi = lo + count - 1
    h = 0.5 * count * (x[hi] - x[lo]) / max(count - 1, 1)
    # a gap inside the count particles would stretch the window across it (a pilot
    # of the whole record, and every row padded to its width): a spacing beyond
    # GAP_SPACINGS times the median spacing of the row's own count particles counts
    # as that many (a fine-then-coarse grid keeps its coarse windows: there the
    # median is the coarse spacing)
    if count > 2:
        own = np.diff(x[lo[:, None] + np.arange(count)], axis=1)  # (R, count - 1): the rows' only
        typical = np.median(own, axis=1, keepdims=True)
        gap = np.any(own > GAP_SPACINGS * typical, axis=1)
        spread = np.minimum(own, GAP_SPACINGS * typical).sum(axis=1)
        h = np.where(gap, np.minimum(h, 0.5 * count * spread / (count - 1)), h)
    return h


GAP_SPACINGS = 20.0
"""A spacing above this many median spacings (of the row's own particles) is a gap for
:func:`rank_half_widths`: i.i.d. uniform spacings exceed it with probability
``e^(-20 ln 2)``, about 1e-6."""


def pilot_sigma(
    f: FloatArray,
    rows: NDArray[np.intp],
    index: NDArray[np.intp],
    weights: FloatArray,
    usable: NDArray[np.bool_] | None = None,
    counts: FloatArray | None = None,
) -> FloatArray | None:
    """Robust ``sigma`` from the residuals of one pilot fit evaluated at ``rows``.

    ``1.4826 median(|f_i - sum_j w_ij f_j| / sqrt(v_i))`` with the residual's
    variance per unit ``sigma^2``, ``v_i = (1 - 2 w_ii) / c_i + sum_j w_ij^2 / c_j``:
    a merged particle of multiplicity ``c_j`` is a mean of ``c_j`` samples.

    Parameters
    ----------
    f : ndarray (n, k)
        Samples.
    rows : ndarray (R,) of int
        Particles where the residuals are taken.
    index : ndarray (R, m) of int
        Each row's pilot neighbours.
    weights : ndarray (R, m)
        The pilot's value weights ``w_ij``.
    usable : ndarray (R,) of bool, optional
        Rows to keep (e.g. non-singular fits).
    counts : ndarray (n,), optional
        Multiplicity of each particle (merged duplicates).

    Returns
    -------
    ndarray (k,) or None
        ``None`` when fewer than 8 rows are usable.
    """
    fitted = np.einsum("qm,qmk->qk", weights, f[index])
    self_weight = np.where(index == rows[:, None], weights, 0.0).sum(axis=1)
    if counts is None:
        factor = 1.0 - 2.0 * self_weight + np.einsum("qm,qm->q", weights, weights)
    else:
        spread = np.einsum("qm,qm->q", weights, weights / counts[index])
        factor = (1.0 - 2.0 * self_weight) / counts[rows] + spread
    ok = factor > 1e-3 if usable is None else (factor > 1e-3) & usable
    if ok.sum() < 8:
        return None
    scaled = np.abs(f[rows] - fitted)[ok] / np.sqrt(factor[ok])[:, None]
    return MAD_TO_SIGMA * np.median(scaled, axis=0)


def exact_to_zero(best: FloatArray, f: FloatArray) -> FloatArray:
    """0 where no pilot ran or ``sigma <= RELATIVE_FLOOR * rms(f)`` (exact data).

    Parameters
    ----------
    best : ndarray (k,)
        Estimated ``sigma`` (``inf`` where no pilot ran).
    f : ndarray (n, k)
        Samples.

    Returns
    -------
    ndarray (k,)
    """
    if not np.all(np.isfinite(best)):
        return np.zeros(f.shape[1])
    rms = np.sqrt(np.einsum("ij,ij->j", f, f) / len(f))  # no (n, k) temporary
    return np.where(best <= RELATIVE_FLOOR * np.maximum(rms, np.finfo(float).tiny), 0.0, best)


def noise_std_nd(
    tree: cKDTree,
    x: FloatArray,
    f: FloatArray,
    window: str = "triweight",
    counts: FloatArray | None = None,
) -> FloatArray:
    """:func:`noise_std` for d-dimensional particles, from kNN pilot fits.

    The pilots have degrees :data:`ND_PILOT_DEGREES` (up to 8 in 2-D, 6
    beyond, for cost; measured: docs/measurements.md) on ``1.3 C(p+d, d) + 2d``
    nearest neighbours.  In d dimensions even the best pilot's bias on exact
    data can stay far above rounding, so the floor test of :func:`noise_std`
    is not enough.  Noise shows as a plateau: the
    estimate stops falling with the degree.  Where the two highest-degree
    pilots still differ by more than :data:`PLATEAU_RATIO`, the residuals are
    bias, the noise is below what the pilots resolve, and 0 is returned
    (the exact-data setting is then the right one); so it is with fewer than
    two pilots (too few particles).

    Parameters
    ----------
    tree : cKDTree
        Tree over ``x``.
    x : ndarray (n, d)
        Distinct positions.
    f : ndarray (n, k)
        Samples.
    window : str
        Window of the pilot fits.

    Returns
    -------
    ndarray (k,)
        ``sigma`` per column; 0 where the noise is not resolved.
    """
    n, dim = x.shape
    rows = np.unique(np.linspace(0, n - 1, min(n, MAX_RESIDUALS)).round().astype(np.intp))
    zero = np.zeros((1, dim), dtype=np.intp)
    estimates = []
    for degree in ND_PILOT_DEGREES[min(dim, 3)]:
        k = min(n, int(np.ceil(1.3 * basis_size(dim, degree))) + 2 * dim)
        if n < k + 2:
            break
        nb = basis_size(dim, degree)
        if len(rows) * k * nb * nb > PILOT_FLOPS:
            break  # a higher-d pilot would cost more than the fit it serves
        index = np.empty((len(rows), k), dtype=np.intp)
        w = np.empty((len(rows), k))
        rcond = np.empty(len(rows))
        fit = FitSettings(degree, window)
        for part in chunks(len(rows), k * (nb + 1), fit.block):  # bounded memory
            index[part], wp, rcond[part] = knn_weights(tree, x, x[rows[part]], k, fit, zero)
            w[part] = wp[:, :, 0]
        sigma = pilot_sigma(f, rows, index, w, rcond >= RCOND_MIN, counts)
        if sigma is not None:
            estimates.append(sigma)
    if len(estimates) < 2:  # no plateau can be seen: not resolved
        return np.zeros(f.shape[1])
    falling = estimates[-1] * PLATEAU_RATIO < estimates[-2]
    return exact_to_zero(np.where(falling, 0.0, np.min(estimates, axis=0)), f)


@dataclass(frozen=True)
class NoiseProfile:
    """A noise level that varies along x, ``sigma(x)`` per column (1-D).

    Linear between the knots, constant beyond them.  Built by
    :meth:`from_residuals` from the local robust scale of pilot residuals
    (:func:`sph3learn.selection.robust.clip_residuals`).

    Parameters
    ----------
    knots : ndarray (R,)
        Sorted positions.
    sigma : ndarray (R, k)
        Noise standard deviation at the knots, per column: the selection's
        level, a running median over up to :data:`PROFILE_WINDOW` knots.
    detail : ndarray (R, k) or None
        The same over at most ``1 / PROFILE_SHARE`` of the knots (``None``:
        as ``sigma``), for the intervals (:meth:`local_at`).  On short
        records the long window is the whole record and flattens a varying
        noise; the short one follows it but scatters more, which costs the
        selection accuracy (measured: docs/measurements.md), so each serves
        its own use.

    Examples
    --------
    >>> prof = NoiseProfile(np.array([0.0, 1.0]), np.array([[1.0], [3.0]]))
    >>> prof.at(np.array([0.5, 2.0])).ravel().tolist()
    [2.0, 3.0]
    """

    knots: FloatArray
    sigma: FloatArray
    detail: FloatArray | None = None

    @classmethod
    def from_residuals(
        cls, x: FloatArray, f: FloatArray, pilot_h: float, fit: FitSettings, tails: FloatArray
    ) -> NoiseProfile:
        """``sigma(x)`` at up to :data:`MAX_RESIDUALS` knots from a pilot's residuals.

        At each knot row ``i`` the residual ``e_i = f_i - sum_j w_ij f_j`` has
        variance ``sigma_i^2 v_i``, ``v_i = (1 - 2 w_ii) / c_i + sum_j w_ij^2 / c_j``
        (:func:`pilot_sigma`; ``c`` the multiplicities), so ``|e_i| / sqrt(v_i)``
        are draws of one sample's noise scale.  Their running median over
        :data:`PROFILE_WINDOW` knots, times ``1.4826`` and the tail factor (a
        robust scale misses heavy tails), is ``sigma(x)``.

        Parameters
        ----------
        x : ndarray (n,)
            Sorted positions.
        f : ndarray (n, k)
            Samples (outliers already clipped).
        pilot_h : float
            The pilot's half-width.
        fit : FitSettings
            The pilot's settings (degree, window, counts).
        tails : ndarray (k,)
            Tail factor per column (at least 1).

        Returns
        -------
        NoiseProfile
        """
        n = len(x)
        rows = np.unique(np.linspace(0, n - 1, min(n, MAX_RESIDUALS)).round().astype(np.intp))
        w = grid_weights_1d(x, rows, pilot_h, fit, (0,))
        weights = w.weights[:, :, 0]
        fitted = np.einsum("qm,qmk->qk", weights, f[w.index])
        self_weight = np.where(w.index == rows[:, None], weights, 0.0).sum(axis=1)
        counts = fit.counts
        if counts is None:
            v = 1.0 - 2.0 * self_weight + np.einsum("qm,qm->q", weights, weights)
        else:
            spread = np.einsum("qm,qm->q", weights, weights / counts[w.index])
            v = (1.0 - 2.0 * self_weight) / counts[rows] + spread
        z = np.abs(f[rows] - fitted) / np.sqrt(np.clip(v, 1e-3, None))[:, None]
        size = min(len(rows), PROFILE_WINDOW)
        local = MAD_TO_SIGMA * median_filter(z, size=(size, 1), mode="mirror")
        short = min(size, max(PROFILE_MIN, len(rows) // PROFILE_SHARE))
        detail = None
        if short < size:
            detail = MAD_TO_SIGMA * median_filter(z, size=(short, 1), mode="mirror")
            detail = detail * tails[None, :]
        return cls(x[rows].copy(), local * tails[None, :], detail)

    def at(self, points: FloatArray) -> FloatArray:
        """``sigma`` at ``points (Q,)``: ``(Q, k)``.

        Parameters
        ----------
        points : ndarray (Q,)
            Positions.

        Returns
        -------
        ndarray (Q, k)
        """
        return self._interpolate(self.sigma, points)

    def _interpolate(self, values: FloatArray, points: FloatArray) -> FloatArray:
        """``values (R, k)`` at the knots, linear between them and constant beyond."""
        columns = [np.interp(points, self.knots, col) for col in values.T]
        return np.stack(columns, axis=1).reshape(len(points), -1)

    def local_at(self, points: FloatArray) -> FloatArray:
        """``sigma`` at ``points (Q,)`` from the short running median, ``(Q, k)``
        (:attr:`detail`; :meth:`at` where there is none).

        Parameters
        ----------
        points : ndarray (Q,)
            Positions.

        Returns
        -------
        ndarray (Q, k)
        """
        return self._interpolate(self.sigma if self.detail is None else self.detail, points)

    def with_sigma(self, sigma: FloatArray) -> NoiseProfile:
        """The profile with the selection's level ``sigma`` raised (a floor); where it
        rose, :attr:`detail` is raised to it too."""
        detail = self.detail
        if detail is not None:
            detail = np.where(sigma > self.sigma, np.maximum(detail, sigma), detail)
        return NoiseProfile(self.knots, sigma, detail)

    def columns(self, cols: NDArray[np.intp]) -> NoiseProfile:
        """The profile of the columns ``cols`` only."""
        detail = None if self.detail is None else self.detail[:, cols]
        return NoiseProfile(self.knots, self.sigma[:, cols], detail)


PROFILE_WINDOW = 201
"""Knots in the running median of :meth:`NoiseProfile.from_residuals`."""

PROFILE_SHARE = 4
"""The intervals' running median (:attr:`NoiseProfile.detail`) spans at most
``1 / PROFILE_SHARE`` of the knots: a 201-knot window on 200 points read a noise
rising 10x across them as 1.85x .. 0.58x of the truth at the two ends."""

PROFILE_MIN = 31
"""Fewest knots in the intervals' running median (relative scatter about 1.25 / sqrt(31))."""

CORRELATION_PAIRS = 5000
"""Neighbour pairs whose residuals :func:`residual_correlation` correlates."""

CORRELATION_PILOT = (10, 22)
"""Degree and particles of the pilot whose residuals :func:`residual_correlation` tests:
the least biased one at fine scales."""


def residual_correlation(
    x: FloatArray, f: FloatArray, window: str = "triweight", counts: FloatArray | None = None
) -> FloatArray:
    """Lag-1 correlation of narrow-pilot residuals per column: are the residuals noise?

    White noise leaves residuals ``e = (I - W) eps`` of a local fit that are
    negatively correlated between neighbours (about -0.3 to -0.5 for the
    :data:`CORRELATION_PILOT` fit).  Structure the pilot cannot resolve -- an
    oscillation of fewer than about 10 samples per period at the noise level,
    a rounding pattern -- leaves residuals that follow each other, a positive
    correlation: then ``noise_std`` reads signal as noise.

    Parameters
    ----------
    x, f : ndarray (n,), (n, k)
        Sorted distinct positions and samples.
    window : str
        Window of the pilot.
    counts : ndarray (n,), optional
        Multiplicities of merged duplicates.

    Returns
    -------
    ndarray (k,)
        The correlation per column (``nan`` with too few particles).

    Examples
    --------
    >>> x = np.linspace(0, 1, 300)
    >>> noise = 0.1 * np.random.default_rng(0).normal(size=300)
    >>> fast = np.sin(2 * np.pi * x / (6 * x[1])) + noise  # 6 samples per period
    >>> slow = np.sin(2 * np.pi * x) + noise
    >>> residual_correlation(x, np.column_stack([fast, slow])).round(1).tolist()
    [0.5, -0.3]
    """
    n = len(x)
    degree, particles = CORRELATION_PILOT
    while degree > 2 and n < 2 * particles:
        degree, particles = degree - 2, particles - 4
    if n < max(2 * particles, 20):
        return np.full(f.shape[1], np.nan)
    first = np.unique(np.linspace(0, n - 2, min(n - 1, CORRELATION_PAIRS)).round().astype(np.intp))
    rows = np.concatenate([first, first + 1])
    h = 0.5 * particles * float(x[-1] - x[0]) / (n - 1)
    fit = FitSettings(degree, window, counts=counts)
    # each particle once (the pairs overlap), and one filter for the interior rows of a
    # grid: the pilot's rounding is far below the noise this tests (fit calls it on
    # noisy data only)
    once, where = np.unique(rows, return_inverse=True)
    pilot = corrected_1d(x, f, x[once], h, fit, (0,), need_norm=False, share_grid=True)
    e = f[rows] - pilot.values[where, 0, :]
    a, b = e[: len(first)], e[len(first) :]
    a, b = a - a.mean(axis=0), b - b.mean(axis=0)
    denom = np.sqrt(np.einsum("ij,ij->j", a, a) * np.einsum("ij,ij->j", b, b))
    return np.where(denom > 0, np.einsum("ij,ij->j", a, b) / np.where(denom > 0, denom, 1), np.nan)
