"""Confidence intervals for f''' with robust bias correction (Calonico, Cattaneo, Farrell).

The point estimate ``theta_p(x)`` of ``predict`` is a local fit of degree ``p``
at the half-width ``h(x)`` the selection chose.  The selection balances the
fit's bias against its noise, so at that ``h`` the bias is of the size of the
standard error and a band ``theta_p +- z se_p`` under-covers.  Robust bias
correction (RBC; Calonico, Cattaneo and Farrell, JASA 113 (2018) 767-779)
subtracts an estimate of the bias made with a fit of higher degree, and takes
the standard error from the *combined* weights, so that the variance of the
bias estimate is counted.  With the bias fit at the same half-width
(``rho = h / b = 1``) the bias-corrected estimate is the local fit of degree
``q = p + RAISE`` itself, with weights ``w^(q)``:

.. math::
    \\theta_q(x) = \\sum_j w^{(q)}_j f_j, \\qquad
    \\mathrm{se}_q(x)^2 = \\sum_j \\bigl(w^{(q)}_j\\bigr)^2 \\sigma^2(x_j)
    \\approx \\sigma^2(x) \\lVert w^{(q)} \\rVert_2^2,

and the interval at level ``1 - a`` is ``theta_q +- z_{1 - a/2} se_q``
(:func:`confidence_interval`).  The fit of degree ``q`` is exact for polynomials
of degree ``q``: the moment conditions of the paper's eqs. (5)-(6) up to
``|alpha| <= q`` (:mod:`sph3learn.local.basis`), so its bias is of a higher
order in ``h`` than the point estimate's.  ``sigma(x)`` is the noise profile
of the automatic choice (heteroscedastic, with its tail factor) or the global
noise level of a fixed setting.

The interval is centred on ``theta_q``, not on ``predict``'s ``theta_p``: the
point estimate stays the most accurate one, the interval is the one that
covers.  Where the fit of degree ``q`` needs a wider window than ``h(x)`` to be
solvable (near the ends, on few particles), the engine widens it, and the
interval is that of the widened fit.

On data exact to rounding (``sigma = 0``) there is no noise to count: the
error is truncation and rounding.  The interval is then centred on
``theta_p`` (the exact-data choice balances exactly these two), and its
half-width is the larger of
:data:`EXACT_SAFETY` times ``|theta_p - theta_q|`` (a bound on the error of
``theta_p`` when the higher degree is the more accurate) and ``z`` times the
standard deviation of the rounding of the samples, ``eps / sqrt(12)
||w^(p)||_2 max_j |f_j|`` (independent relative errors of at most ``eps / 2``
in the ``f_j``).  It is an error bound, not a probability: exact data have no
sampling distribution.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.stats import norm

from ..local.knn import default_neighbours
from .base import Estimate
from .columns import ColumnGroups, DegreeBlend
from .corrected import CorrectedScheme
from .parts import corrected_fits

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

RAISE = 2
"""Degrees added for the bias-corrected fit: ``q = p + 2`` keeps the parity of
``q - 3`` (the interior variance of a local fit of derivative order 3 steps up
only at odd ``p``; one more degree at even ``p`` corrects the boundary bias but
not the interior's)."""

EXACT_SAFETY = 2.0
"""Half-width on exact data, per ``|theta_p - theta_q|``."""

HETERO_RATIO = 2.0
"""A noise profile whose largest and smallest levels differ by more than this
factor (in some column) gets the per-particle standard error
(:func:`heteroscedastic_error`).  White noise's profile varies by up to about
1.6x (its running medians' own scatter, measured at n = 200 to 1e4): below the
threshold ``sigma(x)`` barely changes across a window and the query's own level
serves."""

CHUNK = 512
"""Queries whose explicit weights are formed at once."""

RATIO_QUERIES = 48
"""Beyond this many queries the per-particle standard error is formed at at most
this many of them (half evenly spread, a quarter packed towards each end, where
``h(x)`` and the degree change fastest) and carried to the others as its ratio to
``sigma(x) ||w||``, interpolated in x: explicit weights of wide windows cost
about 0.2 s a query at n = 1e5 (measured: docs/measurements.md)."""

ROUNDING_STD = np.finfo(np.float64).eps / np.sqrt(12.0)
"""Standard deviation of a float64 sample's rounding, per unit of its size."""

LocalFit = CorrectedScheme | DegreeBlend | ColumnGroups


def probes_dense_at_ends(n: int, count: int) -> IntArray:
    """At most ``count`` of ``n`` sorted ranks: evenly spread, plus geometric runs towards
    both ends.

    Half of ``count`` is spread evenly and a quarter packed geometrically towards
    each end, where the variance, ``h(x)`` and the degree change fastest.  (The
    selection's probes, :func:`sph3learn.selection.ladder.probe_indices`, are
    evenly spaced only.)

    Parameters
    ----------
    n : int
        Number of sorted particles (or queries).
    count : int
        Most ranks.

    Returns
    -------
    ndarray of int
        Sorted, distinct, with ``0`` and ``n - 1``; every rank when ``n <= count``.

    Examples
    --------
    >>> probes_dense_at_ends(10, 96).tolist()
    [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
    >>> idx = probes_dense_at_ends(10**6, 96)
    >>> int(idx[0]), int(idx[1]), int(idx[-1]), len(idx) <= 96
    (0, 1, 999999, True)
    """
    if n <= count:
        return np.arange(n, dtype=np.intp)
    even = np.linspace(0, n - 1, count // 2)
    run = np.geomspace(1, max(n // 4, 2), count // 4) - 1
    idx = np.concatenate([even, run, n - 1 - run])
    return np.unique(np.rint(idx).astype(np.intp))


def map_parts(scheme: LocalFit, change: Callable[[CorrectedScheme], CorrectedScheme]) -> LocalFit:
    """``scheme`` with ``change`` applied to each of its corrected fits (parts, groups).

    Parameters
    ----------
    scheme : CorrectedScheme, DegreeBlend or ColumnGroups
        A fitted corrected scheme.
    change : callable
        ``CorrectedScheme -> CorrectedScheme``.

    Returns
    -------
    The same kind of scheme; ``scheme`` itself is unchanged.
    """
    if isinstance(scheme, CorrectedScheme):
        return change(scheme)
    if isinstance(scheme, DegreeBlend):
        return replace(scheme, parts=[change(p) for p in scheme.parts])
    groups = [(cols, map_parts(s, change)) for cols, s in scheme.groups]
    return replace(scheme, groups=groups)


def bias_corrected(scheme: LocalFit, raise_by: int = RAISE) -> LocalFit:
    """The same fit with every local degree raised by ``raise_by`` (same ``h(x)``).

    In N-D with ``K`` nearest neighbours, ``K`` grows to the default for the
    raised degree (the fit must stay determined); a ball keeps its radius.

    Parameters
    ----------
    scheme : CorrectedScheme, DegreeBlend or ColumnGroups
        A fitted corrected scheme.
    raise_by : int
        Degrees to add.

    Returns
    -------
    The same kind of scheme.  It never warns of widening (the user's ``h``
    stays the point estimate's).
    """

    def raise_degree(part: CorrectedScheme) -> CorrectedScheme:
        degree = part.degree + raise_by
        neighbours = part.neighbours
        if neighbours is not None:
            neighbours = max(neighbours, default_neighbours(part.particles.dim, degree))
            neighbours = min(neighbours, part.particles.n)
        return replace(part, degree=degree, neighbours=neighbours, user_h=False)

    return map_parts(scheme, raise_degree)


def can_raise(scheme: LocalFit, raise_by: int = RAISE) -> bool:
    """Whether every corrected fit of ``scheme`` can take ``raise_by`` more degrees: a 1-D
    fit of degree ``q`` needs ``q + 1`` distinct x (N-D fits grow their ``K``)."""
    return all(
        fit.particles.dim > 1 or fit.particles.n >= fit.degree + raise_by + 1
        for fit in corrected_fits(scheme)
    )


def lowest_degree(scheme: LocalFit) -> int:
    """The lowest degree among the corrected fits of ``scheme``."""
    return min(int(fit.degree) for fit in corrected_fits(scheme))


def lowered_interval(
    point: Estimate,
    lowered: Estimate | None,
    sigma: FloatArray,
    level: float,
    f_scale: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """``(centre, half-width)`` where the points cannot carry degree ``p + 2``.

    Too few distinct x for the bias-corrected fit (a few points, whose fit is
    the polynomial through them): the band is centred on ``theta_p`` and holds
    ``EXACT_SAFETY |theta_p - theta_{p-2}|`` (``theta_{p-2} = 0`` where
    ``p - 2 < 3``: no information) plus ``z sigma ||w^(p)||`` and the rounding.
    It is wide where the data cannot say more, and never centred on a fit they
    cannot support.

    Parameters
    ----------
    point : Estimate
        ``theta_p`` with its weight norms.
    lowered : Estimate or None
        ``theta_{p-2}`` (``None``: degree ``p - 2 < 3``).
    sigma : ndarray (Q, k)
        Noise level at the queries.
    level : float
        Confidence level.
    f_scale : ndarray (k,)
        ``max_j |f_j|`` per column.

    Returns
    -------
    centre, half : ndarray (Q, k)
    """
    z = float(norm.ppf(0.5 + 0.5 * level))
    centre = point.values[:, 0, :]
    other = 0.0 if lowered is None else lowered.values[:, 0, :]
    rounding = standard_error(point, ROUNDING_STD * f_scale[None, :])
    half = EXACT_SAFETY * np.abs(centre - other) + z * (standard_error(point, sigma) + rounding)
    return centre.copy(), half


def noise_at(scheme: Any, queries: FloatArray) -> FloatArray:
    """``sigma`` at the queries ``(Q, k)``: the noise profile, else the global level.

    A column whose noise level is 0 (exact to rounding) is 0 everywhere: its
    profile's running level (rounding-sized, about 1e-16) would make it count as a
    noisy column, whose band of a few ulps misses its truncation error.
    """
    profile = getattr(scheme, "noise_profile", None)
    if profile is not None:
        sigma = profile.local_at(queries[:, 0])
        exact = np.asarray(scheme.noise_std()) == 0
        return np.where(exact[None, :], 0.0, sigma) if exact.any() else sigma
    return np.broadcast_to(scheme.noise_std()[None, :], (len(queries), scheme.particles.f.shape[1]))


def standard_error(est: Estimate, sigma: FloatArray) -> FloatArray:
    """``sigma ||w||`` of the first order, ``(Q, k)`` (weight norms per query or per column)."""
    assert est.weight_norm is not None
    w = est.weight_norm
    w = w[:, 0, :] if w.ndim == 3 else w[:, 0][:, None]
    return w * sigma


def varies(scheme: Any) -> bool:
    """Whether the noise profile changes by more than :data:`HETERO_RATIO` along x."""
    profile = getattr(scheme, "noise_profile", None)
    if profile is None:
        return False
    sigma = profile.sigma if profile.detail is None else profile.detail
    low = np.min(sigma, axis=0)
    return bool(np.any(np.max(sigma, axis=0) > HETERO_RATIO * np.where(low > 0, low, np.inf)))


def _weight_errors(
    scheme: LocalFit, queries: FloatArray, order: IntArray
) -> tuple[FloatArray, FloatArray]:
    """``sqrt(sum_j w_j^2 sigma^2(x_j))`` and ``sigma(x_q) sqrt(sum_j w_j^2)``, each ``(Q, k)``,
    from one explicit weight matrix (:meth:`weights`), :data:`CHUNK` queries at a time,
    per column group (``w_j^2`` divided by the multiplicities ``c_j``)."""
    p = scheme.particles
    variance = scheme.noise_profile.local_at(p.x1) ** 2  # (n, k)
    spread = np.ones(p.n)
    if p.counts is not None:
        variance = variance / p.counts[:, None]
        spread = spread / p.counts
    groups = (
        scheme.groups if isinstance(scheme, ColumnGroups) else [(np.arange(p.f.shape[1]), scheme)]
    )
    hetero = np.empty((len(queries), p.f.shape[1]))
    norm = np.empty_like(hetero)
    for cols, sub in groups:
        for start in range(0, len(queries), CHUNK):
            rows = slice(start, start + CHUNK)
            W = sub.weights(queries[rows], order).matrix()
            W2 = W.multiply(W)
            hetero[rows, cols] = np.sqrt(W2 @ variance[:, cols])
            norm[rows, cols] = np.sqrt(W2 @ spread)[:, None]
    return hetero, norm * scheme.noise_profile.local_at(queries[:, 0])


def heteroscedastic_error(scheme: LocalFit, queries: FloatArray, order: IntArray) -> FloatArray:
    """``sqrt(sum_j w_j^2 sigma^2(x_j))`` per query and column, ``(Q, k)``.

    The standard error with the noise of each particle in the window rather
    than the query's: with ``sigma(x)`` convex across a wide window (noise
    rising 10x across the data) ``sigma(x)^2 ||w||^2`` is too small.  The
    weights are formed explicitly (:meth:`weights`), :data:`CHUNK` queries at
    a time, per column group.

    Parameters
    ----------
    scheme : CorrectedScheme, DegreeBlend or ColumnGroups
        The fit whose weights count (1-D, with a noise profile).
    queries : ndarray (Q, 1)
        Query positions.
    order : ndarray (1,) of int
        The derivative order.

    Returns
    -------
    ndarray (Q, k)
    """
    return _weight_errors(scheme, queries, order)[0]


def heteroscedastic_scaled(
    scheme: LocalFit, queries: FloatArray, order: IntArray, base: FloatArray
) -> FloatArray:
    """:func:`heteroscedastic_error` at every query, or by its ratio to ``base``.

    With more than :data:`RATIO_QUERIES` queries the explicit weights are
    formed at that many of them (:func:`probes_dense_at_ends` over the queries in
    x order), and the ratio of the per-particle error to
    the query's own level with the same weights (the heteroscedastic
    correction alone, smooth in x as ``sigma(x)`` and ``h(x)`` are) is
    interpolated linearly in x and applied to ``base``.

    Parameters
    ----------
    scheme : CorrectedScheme, DegreeBlend or ColumnGroups
        The fit whose weights count (1-D, with a noise profile).
    queries : ndarray (Q, 1)
        Query positions.
    order : ndarray (1,) of int
        The derivative order.
    base : ndarray (Q, k)
        ``sigma(x_q) ||w_q||`` at the queries.

    Returns
    -------
    ndarray (Q, k)
    """
    if len(queries) <= RATIO_QUERIES:
        return heteroscedastic_error(scheme, queries, order)
    xq = queries[:, 0]
    order_q = np.argsort(xq, kind="stable")
    pick = order_q[probes_dense_at_ends(len(xq), RATIO_QUERIES)]
    pick = pick[np.unique(xq[pick], return_index=True)[1]]  # distinct, in x order
    exact, own = _weight_errors(scheme, queries[pick], order)
    ratio = np.where(own > 0, exact / np.where(own > 0, own, 1.0), 1.0)
    scale = np.stack([np.interp(xq, xq[pick], col) for col in ratio.T], axis=1)
    return base * scale


def exact_columns(sigma: FloatArray) -> NDArray[np.bool_]:
    """Columns of ``sigma (Q, k)`` that are 0 at every query (exact data), ``(k,)``."""
    return np.all(sigma == 0, axis=0)


def confidence_interval(
    point: Estimate | None,
    corrected: Estimate,
    sigma: FloatArray,
    level: float,
    f_scale: FloatArray | None,
    se: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(centre, half-width, se_q)``, each ``(Q, k)``, of the RBC interval.

    Parameters
    ----------
    point : Estimate or None
        The point estimate ``theta_p`` with its weight norms, needed only where
        a column is exact (``sigma = 0`` at every query; :func:`exact_columns`).
    corrected : Estimate
        The fit of degree ``q`` with its weight norms.
    sigma : ndarray (Q, k)
        Noise standard deviation at the queries.
    level : float
        Confidence level in (0, 1).
    f_scale : ndarray (k,) or None
        ``max_j |f_j|`` per column (the rounding of exact samples); needed only
        where a column is exact.
    se : ndarray (Q, k), optional
        ``se_q`` when already known (:func:`heteroscedastic_error`), else
        ``sigma ||w^(q)||``.

    Returns
    -------
    centre, half, se : ndarray (Q, k)
        ``theta_q`` and ``z se_q`` where the column is noisy, else ``theta_p`` and
        the exact-data bound (module docstring); ``se_q``.
    """
    z = float(norm.ppf(0.5 + 0.5 * level))
    centre = corrected.values[:, 0, :].copy()
    if se is None:
        se = standard_error(corrected, sigma)
    half = z * se
    exact = exact_columns(sigma)
    if np.any(exact):
        assert point is not None and f_scale is not None
        gap = np.abs(point.values[:, 0, :] - centre)
        weights = point if point.weight_norm is not None else corrected  # CSPM: no norms
        rounding = standard_error(weights, ROUNDING_STD * f_scale[None, :])
        half[:, exact] = np.maximum(EXACT_SAFETY * gap, z * rounding)[:, exact]
        centre[:, exact] = point.values[:, 0, exact]
    return centre, half, se
