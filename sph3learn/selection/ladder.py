"""The skeleton every selector shares: probes, ladders, ladder estimates, the stochastic error.

A selector (:mod:`.exact`, :mod:`.lepskii`, :mod:`.lepskii_nd`) evaluates the
corrected fit at a few probe points on a ladder of neighbourhood sizes (1-D
half-widths ``h``, N-D neighbour counts ``K``) and chooses one rung.  This
module holds what they share:

* :func:`probe_indices` -- evenly spaced probe ranks, both ends included;
* :func:`h_ladder` and :func:`k_ladder` -- geometric ladders;
* :func:`stochastic_error` -- ``s = sqrt((sigma ||w||)^2 + r^2)``, the one
  formula for the noise and rounding error of an estimate;
* :func:`ladder_estimates` -- one degree's estimates and stochastic errors on a
  1-D ladder, under a :class:`LadderSpec`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial

import numpy as np
from numpy.typing import NDArray

from ..local.binning import BinnedLadder
from ..local.estimate import FitSettings, LocalEstimate
from ..local.knn import default_neighbours
from ..local.profile import HProfile
from ..local.window1d import corrected_1d, exact_data_neighbours, min_particles, window_bounds
from ..local.windows import TAPER

FloatArray = NDArray[np.float64]

LADDER_RATIO = 1.3
K_LADDER_RATIO = 1.3
N_PROBES = 48
ROUNDING_RMS = 0.6
"""Max rounding error over the particles per ``eps ||w||_2 ||f||_2 / sqrt(m)``
(:func:`window_counts`), as :func:`~sph3learn.selection.exact.select_bandwidth`
scores it: between the standard deviation ``1/sqrt(12)``, which lets ``h="auto"``
overshoot on some functions, and larger factors, which make it too cautious on
others (measured: docs/measurements.md)."""

RESIDUAL_ROUNDING = 8.0
"""Misfit at a probe below this many order-0 rounding bounds counts as rounding
(:func:`residual_error`)."""

NOISY_MOMENT_DEGREE = 12
NOISY_MOMENT_RTOL = 1e-7
"""Noisy ladders fit wide windows up to degree ``NOISY_MOMENT_DEGREE`` by their moments
(:mod:`sph3learn.local.moments1d`) when every column's noise is at least
``NOISY_MOMENT_RTOL`` of its RMS: the moment path then differs from the direct one by
about 5e-9 of a standard error at degrees 8-10 and is 1.5-3x faster (measured:
docs/measurements.md)."""

SHARE_GRID = True
"""Noisy ladders on a uniform grid evaluate the interior probes of a level, whose
windows have one shape, with one filter (``share_grid`` of
:func:`~sph3learn.local.window1d.corrected_1d`): equal to their own fits to
rounding, far below the noise.  Exact-data ladders fit every probe on its own."""

WIDENED_SHARE = 0.125
"""Largest share of probes whose window ``predict`` widens, for a level still to be scored."""


@dataclass(frozen=True)
class BandwidthChoice:
    """The outcome of :func:`~sph3learn.selection.exact.select_bandwidth`.

    Attributes
    ----------
    h : float
        Chosen half-width.
    degree : int
        Chosen polynomial degree.
    expected_error : float
        Estimated absolute error of f''' at the chosen setting (largest over
        the probes; their 90th percentile with a fixed degree).
    ladders : dict
        Per scored degree: the ``h`` ladder and the estimated error on it.
    profile : HProfile or None
        The local choice ``h(x)`` (``h`` is then its typical value).

    Examples
    --------
    >>> BandwidthChoice(h=0.2, degree=8, expected_error=1e-9)
    BandwidthChoice(h=0.2, degree=8, expected_error=1e-09)
    """

    h: float
    degree: int
    expected_error: float
    ladders: dict[int, dict[str, FloatArray]] = field(repr=False, default_factory=dict)
    profile: HProfile | None = field(repr=False, default=None)
    ends: BandwidthChoice | None = field(repr=False, default=None)
    """Exact data: the ends' own setting, for particles within ``TAPER h`` of an end
    (``None`` where the interior's serves them)."""


@dataclass(frozen=True)
class LadderSpec:
    """How a 1-D ladder is scored (what the old positional ``args`` tuple carried).

    Attributes
    ----------
    sigma : ndarray (k,) or (P, k)
        Noise standard deviation per column (0 for exact data), or per probe
        and column (a noise level that varies along x).
    window : str
        Window weight of the fits.
    max_neighbours : int, None or "auto"
        Thinning cap; ``"auto"`` thins each degree to
        :func:`~sph3learn.local.window1d.exact_data_neighbours`.
    as_predicted : bool
        Score what ``predict`` returns at each fixed ``h``: the rounding bound is
        replaced by its typical size ``ROUNDING_RMS r / sqrt(m)``
        (:func:`window_counts`), and a level keeps the widened estimates of up
        to :data:`WIDENED_SHARE` of its probes.
    counts : ndarray (n,) or None
        Multiplicities of merged duplicates: the fits weight by them, as the
        fitted scheme does.
    check_residual : bool
        Exact data: add the fit's own misfit at the probe to the error
        (:func:`residual_error`), so a window too wide to follow ``f`` (an
        oscillation, a narrow bump, a gap) cannot look accurate because every
        degree agrees on a wrong, smooth value.
    binned : BinnedLadder or None
        Noisy ladders: the particles' binned levels (shared by a selector's
        degrees); wide windows are fitted on them
        (:mod:`sph3learn.local.binning`).  ``None``: one is built when needed.
    """

    sigma: FloatArray
    window: str = "triweight"
    max_neighbours: int | None | str = None
    as_predicted: bool = False
    counts: FloatArray | None = field(default=None, repr=False)
    check_residual: bool = False
    binned: BinnedLadder | None = field(default=None, repr=False)


def stochastic_error(
    sigma: FloatArray, weight_norm: FloatArray, rounding: FloatArray
) -> FloatArray:
    """``sqrt((sigma ||w||)^2 + r^2)``: noise and rounding of an estimate, per column.

    Parameters
    ----------
    sigma : ndarray (k,)
        Noise standard deviation per column.
    weight_norm : ndarray (..., 1)
        ``||w||_2`` of each estimate.
    rounding : ndarray (..., k)
        Rounding bound ``r`` of each estimate.

    Returns
    -------
    ndarray (..., k)

    Examples
    --------
    >>> float(stochastic_error(np.array([3.0]), np.array([1.0]), np.array([4.0]))[0])
    5.0
    """
    return np.sqrt((sigma * weight_norm) ** 2 + rounding**2)


def k_ladder(n: int, dim: int, degree: int, ratio: float = K_LADDER_RATIO) -> NDArray[np.intp]:
    """``K_0 r^i`` from :func:`~sph3learn.local.knn.default_neighbours` up to ``n``, distinct.

    Parameters
    ----------
    n : int
        Number of particles (the last rung).
    dim, degree : int
        Dimension and total degree (set ``K_0``).
    ratio : float
        Geometric ratio ``r``.

    Returns
    -------
    ndarray of int
        Increasing neighbour counts.

    Examples
    --------
    >>> k_ladder(100, 2, 4).tolist()
    [34, 44, 57, 75, 97, 100]
    """
    k0 = min(n, default_neighbours(dim, degree))
    count = int(np.ceil(np.log(n / k0) / np.log(ratio))) + 1 if n > k0 else 1
    return np.unique(np.minimum(np.round(k0 * ratio ** np.arange(count)), n).astype(np.intp))


def probe_indices(n: int, n_probes: int = N_PROBES) -> NDArray[np.intp]:
    """Evenly spaced particle ranks, both ends included.

    Parameters
    ----------
    n : int
        Number of particles.
    n_probes : int
        Probes wanted (at most ``n``).

    Returns
    -------
    ndarray of int
        Sorted distinct ranks.
    """
    return np.unique(np.linspace(0, n - 1, min(n, n_probes)).round().astype(np.intp))


def h_ladder(
    x: FloatArray, degree: int, ratio: float = LADDER_RATIO, support: float = 1.0
) -> FloatArray:
    """Half-widths from about ``(p + 2) / (2 support)`` mean spacings up to half the span.

    With ``support=TAPER`` the first window's support ``2 TAPER h`` spans just
    ``p + 2`` mean spacings, the smallest that holds a degree-``p`` fit on a
    grid, where an under-resolved signal is most accurate (measured:
    docs/measurements.md).  The noisy selectors keep ``support=1``.

    Parameters
    ----------
    x : ndarray (n,)
        Sorted positions.
    degree : int
        Polynomial degree ``p``.
    ratio : float
        Geometric ratio of the ladder.
    support : float
        Support radius per ``h`` the first rung is sized for.

    Returns
    -------
    ndarray
        Increasing half-widths, the last at half the span.
    """
    span = float(x[-1] - x[0])
    spacing = span / max(len(x) - 1, 1)
    h0 = 0.5 * (min_particles(degree) + 1) * spacing
    top = 0.5 * span
    if h0 >= top:
        return np.array([top])
    # rungs below h0 continue the same geometric grid (the rungs above are unchanged)
    below = int(np.floor(np.log(support * (1 + 1e-9)) / np.log(ratio)))
    count = int(np.ceil(np.log(top / h0) / np.log(ratio))) + 1
    return np.minimum(h0 * ratio ** np.arange(-below, count), top)


def noisy_moment_degree(sigma: FloatArray, f: FloatArray) -> int | None:
    """:data:`NOISY_MOMENT_DEGREE` when every column's noise is at least
    :data:`NOISY_MOMENT_RTOL` of its RMS, else ``None`` (the default moment path).

    Parameters
    ----------
    sigma : ndarray (k,) or (P, k)
        Noise level per column (per probe and column).
    f : ndarray (n, k)
        Samples.

    Returns
    -------
    int or None
    """
    low = np.min(sigma, axis=0) if np.ndim(sigma) == 2 else np.asarray(sigma)
    rms = np.sqrt(np.mean(f * f, axis=0))
    if np.all(low > 0) and np.all(low >= NOISY_MOMENT_RTOL * rms):
        return NOISY_MOMENT_DEGREE
    return None


def ladder_estimates(
    x: FloatArray,
    f: FloatArray,
    probes: FloatArray,
    hs: FloatArray,
    degree: int,
    spec: LadderSpec,
) -> tuple[FloatArray, FloatArray]:
    """Estimates and stochastic errors, each ``(L, P, k)``, of one degree on a ladder.

    Entries whose window is too small for the degree (it had to be widened)
    are ``inf``, so they never win.  The stochastic error is
    ``sqrt(sigma^2 ||w||^2 + r^2)`` with ``r`` the rounding bound
    ``eps ||w||_2 ||f||_2``.  With ``as_predicted`` the ladder scores what
    ``predict`` returns at each fixed ``h``: ``r`` is replaced by its typical
    size ``ROUNDING_RMS r / sqrt(m)`` (:func:`window_counts`), and a level
    keeps the widened estimates of up to :data:`WIDENED_SHARE` of its probes
    (only the rest of a level is then ``inf``).

    Parameters
    ----------
    x, f : ndarray (n,), (n, k)
        Sorted distinct positions and samples.
    probes : ndarray (P,)
        Probe positions.
    hs : ndarray (L,)
        The ``h`` ladder.
    degree : int
        Polynomial degree.
    spec : LadderSpec
        Noise, window, thinning and scoring mode.

    Returns
    -------
    est, stoch : ndarray (L, P, k)
        Third-derivative estimates and their stochastic errors (``inf`` where unusable).
    """
    est = np.full((len(hs), len(probes), f.shape[1]), np.inf)
    stoch = np.full_like(est, np.inf)
    spacing = float(x[-1] - x[0]) / max(len(x) - 1, 1)
    needs = (min_particles(degree) + 1) * spacing * (1 - 1e-9)
    levels = np.flatnonzero(2 * TAPER * hs >= needs)
    if len(levels) == 0:
        return est, stoch
    sigma, window, as_predicted = spec.sigma, spec.window, spec.as_predicted
    cap = exact_data_neighbours(degree, len(x)) if spec.max_neighbours == "auto" else None
    if spec.max_neighbours != "auto":
        cap = spec.max_neighbours  # type: ignore[assignment]
    P = len(probes)
    h_all = np.repeat(hs[levels], P)
    fit = FitSettings(degree, window, cap, spec.counts, moment_degree=noisy_moment_degree(sigma, f))
    noisy = fit.moment_degree is not None
    share = SHARE_GRID and noisy
    orders = (3, 0) if spec.check_residual else (3,)
    at = f[np.searchsorted(x, probes)] if spec.check_residual else None  # probes are particles
    if noisy:  # wide windows on binned pseudo-particles (their noise, not their digits, counts)
        binned = spec.binned if spec.binned is not None else BinnedLadder(x, f, spec.counts)
        run = partial(binned.fit, fit=fit, orders=orders, share_grid=share)
    else:
        run = partial(corrected_1d, x, f, fit=fit, orders=orders, share_grid=share)
    try:  # every (level, probe) pair in one batched call
        r = run(np.tile(probes, len(levels)), h_all)
    except ValueError:  # some level is singular even when widened: score level by level
        for i in levels:
            try:
                one = run(probes, hs[i])
            except ValueError:
                continue
            shrink = (
                ROUNDING_RMS / np.sqrt(window_counts(x, probes, hs[i], cap)) if as_predicted else 1
            )
            _store(est, stoch, np.array([i]), one, hs[i] * np.ones(P), sigma, shrink,
                   as_predicted, at, spacing)  # fmt: skip
        return est, stoch
    shrink = 1.0
    if as_predicted:
        shrink = ROUNDING_RMS / np.sqrt(window_counts(x, np.tile(probes, len(levels)), h_all, cap))
    _store(est, stoch, levels, r, h_all, sigma, shrink, as_predicted, at, spacing)
    return est, stoch


def residual_error(r: LocalEstimate, f_at: FloatArray, spacing: float) -> FloatArray:
    """The third-derivative error that a fit's misfit at its own query point implies.

    With ``e = |f(x_q) - fit(x_q)|`` beyond its rounding (:data:`RESIDUAL_ROUNDING`
    times the order-0 bound ``r_0`` plus ``eps |f(x_q)|``), the error is scored
    as ``e / dx^3`` (``dx`` the mean spacing): the window missed structure it
    cannot resolve, which may be as fine as the sampling.  On exact data a
    window up to the truncation-rounding optimum leaves ``e`` at rounding (the
    value's truncation is ``h^3`` times smaller than the derivative's), so the
    term only rules out windows too wide to follow ``f``.

    Parameters
    ----------
    r : LocalEstimate
        Fits for the orders ``(3, 0)``, with norms and rounding.
    f_at : ndarray (Q, k)
        ``f`` at the query points (particles).
    spacing : float
        Mean particle spacing ``dx``.

    Returns
    -------
    ndarray (Q, k)
    """
    assert r.rounding is not None
    eps = np.finfo(np.float64).eps
    misfit = np.abs(f_at - r.values[:, 1, :])
    floor = RESIDUAL_ROUNDING * (r.rounding[:, 1, :] + eps * np.abs(f_at))
    return np.maximum(misfit - floor, 0.0) / spacing**3


def noisy_ladder(
    x: FloatArray, f: FloatArray, probes: FloatArray, degree: int, spec: LadderSpec
) -> tuple[FloatArray, FloatArray, FloatArray] | None:
    """The noisy rules' ladder of one degree: ``h`` (ratio 1.2), estimates, stochastic errors.

    Levels below the first whose every probe could be fitted are dropped.

    Parameters
    ----------
    x, f : ndarray (n,), (n, k)
        Sorted distinct positions and samples.
    probes : ndarray (P,)
        Probe positions.
    degree : int
        Polynomial degree.
    spec : LadderSpec
        Noise, window and counts.

    Returns
    -------
    (hs (L,), est (L, P, k), stoch (L, P, k)), or None
        ``None`` with too few particles for the degree or no usable level.
    """
    if len(x) < 2 * min_particles(degree):
        return None
    hs = h_ladder(x, degree, ratio=1.2)
    est, stoch = ladder_estimates(x, f, probes, hs, degree, spec)
    valid = np.all(np.isfinite(est), axis=(1, 2))
    if not valid.any():
        return None
    first = int(np.argmax(valid))
    return hs[first:], est[first:], stoch[first:]


def window_counts(
    x: FloatArray, queries: FloatArray, h: float | FloatArray, cap: int | None
) -> FloatArray:
    """Particles ``m`` in each query's window (after thinning to ``cap``), at least 1.

    The rounding bound ``r = eps ||w||_2 ||f||_2`` assumes every rounding error
    at its largest and aligned with ``w``.  Independent errors of at most
    ``eps/2`` relative (standard deviation ``eps / sqrt(12)``) in the ``f_j``
    give an error of standard deviation ``eps sqrt(sum_j w_j^2 f_j^2) / sqrt(12)``,
    about ``r / sqrt(12 m)`` for slowly varying ``f`` (measured:
    docs/measurements.md).

    Parameters
    ----------
    x : ndarray (n,)
        Sorted positions.
    queries : ndarray (Q,)
        Query positions.
    h : float or ndarray (Q,)
        Half-widths.
    cap : int or None
        Thinning cap.

    Returns
    -------
    ndarray (Q,)
        ``m`` per query, as float.
    """
    h = np.broadcast_to(np.asarray(h, dtype=np.float64), np.shape(queries))
    lo, hi, _ = window_bounds(x, queries, h)
    m = (hi - lo).astype(np.float64)
    if cap is not None:
        m = np.ceil(m / np.maximum(1.0, np.ceil(m / cap)))
    return np.maximum(m, 1.0)


def _store(
    est: FloatArray,
    stoch: FloatArray,
    levels: NDArray[np.intp],
    r: LocalEstimate,
    h_asked: FloatArray,
    sigma: FloatArray,
    shrink: FloatArray | float = 1.0,
    tolerate: bool = False,
    f_at: FloatArray | None = None,
    spacing: float = 1.0,
) -> None:
    """Write a batched ladder result into ``est``/``stoch``; widened windows stay ``inf``.

    ``shrink`` (scalar or per query) multiplies the rounding bound; with
    ``tolerate``, levels with at most :data:`WIDENED_SHARE` widened probes keep them.
    """
    assert r.reach is not None and r.weight_norm is not None and r.rounding is not None
    P = est.shape[1]
    sigma = sigma if sigma.ndim == 1 else np.tile(sigma, (len(levels), 1))
    widened = (r.reach > h_asked * (1 + 1e-12)).reshape(len(levels), P)
    if tolerate:
        widened &= widened.mean(axis=1, keepdims=True) > WIDENED_SHARE
    values = r.values[:, 0, :].reshape(len(levels), P, -1)
    rounding = r.rounding[:, 0, :] * np.reshape(shrink, (-1, 1))
    s = stochastic_error(
        sigma if sigma.ndim == 2 else sigma[None, :], r.weight_norm[:, 0, None], rounding
    )
    if f_at is not None:  # exact data: the misfit of a window too wide to follow f
        s = s + residual_error(r, np.tile(f_at, (len(levels), 1)), spacing)
    est[levels] = np.where(widened[:, :, None], np.inf, values)
    stoch[levels] = np.where(widened[:, :, None], np.inf, s.reshape(len(levels), P, -1))
