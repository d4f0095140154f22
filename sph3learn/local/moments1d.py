"""The 1-D corrected fit from window moments, without forming per-neighbour weights.

In one dimension the Gram matrix of the window-weighted local fit is a Hankel
matrix of the window's power moments.  With ``v_j = (x_j - mid)/rad`` (``|v_j| <= 1``
over the neighbours) and window weights ``W_j``,

.. math::
    S_m = \\sum_j W_j v_j^m \\ (m \\le 2p), \\qquad
    B_k = \\sum_j W_j v_j^k f_j \\ (k \\le p), \\qquad
    G = T H T^\\top,\\ H_{il} = S_{i+l}, \\qquad b = T B,

where ``T`` holds the monomial coefficients of the Legendre polynomials
``P_0 .. P_p``.  The derivative estimate is ``d^T G^{-1} b`` and its weight
norm ``sqrt(z^T T H^{(2)} T^T z)`` with ``z = G^{-1} d`` and ``H^(2)`` the Hankel
matrix of ``sum_j W_j^2 v_j^m``.  This costs ``O(p m)`` per query instead of the
``O(p^2 m)`` of forming the basis matrix, and gives the same numbers to about
``eps * |T|^2``: ``|v| <= 1`` keeps every power moment bounded by ``S_0``, and the
Legendre coefficients stay below ``2^p``.  It is used for wide windows
(:data:`MIN_WIDTH_FACTOR`), and only up to degree :data:`MAX_DEGREE`.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from ..kernels import window_weight
from .basis import basis_derivatives, basis_matrix, batched_cholesky, cholesky_solve
from .estimate import FitSettings
from .windows import WindowRanges

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

MAX_DEGREE = 6
"""Highest degree of the moment path: higher degrees lose digits to the monomial
moments, against the direct path's cost (measured: docs/measurements.md)."""

MIN_WIDTH_FACTOR = 4
"""The moment path is used when the padded window holds more than this many
particles per basis function."""


@lru_cache(maxsize=32)
def legendre_monomial_matrix(degree: int) -> FloatArray:
    """``T[k, i]``: coefficient of ``v^i`` in the Legendre polynomial ``P_k(v)``.

    Parameters
    ----------
    degree : int
        Highest Legendre degree ``p``.

    Returns
    -------
    ndarray (p + 1, p + 1)
        Lower triangular, read-only.
    """
    T = np.zeros((degree + 1, degree + 1))
    for k in range(degree + 1):
        T[k, : k + 1] = np.polynomial.legendre.leg2poly(np.eye(degree + 1)[k][: k + 1])
    T.setflags(write=False)
    return T


def unique_windows(ranges: WindowRanges) -> tuple[IntArray, IntArray]:
    """Representatives of the distinct windows of a block, and each query's window.

    A window is fixed by its frame ``(centre, scale)``: queries within ``h`` of
    an end share the clipped centre ``x_0 + h`` (``x_{n-1} - h``), so a ladder
    level whose ``h`` reaches past the middle holds one window for all its probes.

    Parameters
    ----------
    ranges : WindowRanges
        The block's windows.

    Returns
    -------
    rep : ndarray (U,) of int
        One query per distinct window.
    inverse : ndarray (Q,) of int
        ``inverse[q]``: the position in ``rep`` of query ``q``'s window.

    Examples
    --------
    >>> from sph3learn.local.windows import WindowRanges
    >>> one = np.zeros(4, dtype=np.intp)
    >>> c = np.array([0.5, 0.2, 0.5, 0.5])
    >>> rep, inv = unique_windows(WindowRanges(one, one, one, c, np.ones(4), c, c))
    >>> rep.tolist(), inv.tolist()
    ([1, 0], [1, 0, 1, 1])
    """
    centre, scale = ranges.centre, ranges.scale
    order = np.lexsort((centre, scale))
    c, s = centre[order], scale[order]
    new = np.ones(len(order), dtype=bool)
    new[1:] = (c[1:] != c[:-1]) | (s[1:] != s[:-1])
    inverse = np.empty(len(order), dtype=np.intp)
    inverse[order] = np.cumsum(new) - 1
    return order[new], inverse


def _segment_sum(values: FloatArray, starts: IntArray, nonempty: NDArray[np.bool_]) -> FloatArray:
    """Sums of consecutive segments of ``values`` (axis 0) starting at ``starts``; 0 if empty."""
    out = np.zeros((len(nonempty),) + values.shape[1:])
    if len(starts):
        out[nonempty] = np.add.reduceat(values, starts, axis=0)
    return out


def _gram(S: FloatArray, degree: int) -> FloatArray:
    """``G = T H T^T`` (Legendre basis) from the power moments ``S (U, 2p + 1)``."""
    T = legendre_monomial_matrix(degree)
    hankel = np.add.outer(np.arange(degree + 1), np.arange(degree + 1))
    return T @ S[:, hankel] @ T.T


def _factor(G: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Cholesky factor of the equilibrated ``G`` (overwritten), the scaling and ``rcond``.

    ``rcond`` is 0 where a diagonal entry is not positive (an empty window).
    """
    diag = np.einsum("qii->qi", G)
    eq = 1.0 / np.sqrt(np.where(diag > 0, diag, np.inf))
    G *= eq[:, :, None] * eq[:, None, :]
    L, rcond = batched_cholesky(G)
    return L, eq, np.where(np.all(diag > 0, axis=1), rcond, 0.0)


def _directions(
    queries: FloatArray,
    ranges: WindowRanges,
    degree: int,
    orders: tuple[int, ...],
    L: FloatArray,
    eq: FloatArray,
) -> FloatArray:
    """``z = G^{-1} d`` per query and order, ``(Q, nb, T)``, in x units (``d`` the basis
    derivatives at the query in the window's frame ``(mid, rad)``)."""
    order_idx = np.array(orders, dtype=np.intp)[:, None]
    D = basis_derivatives(((queries - ranges.mid) / ranges.rad)[:, None], degree, order_idx)
    D = D * (ranges.rad[:, None] ** -order_idx[:, 0].astype(float))[:, None, :]
    return cholesky_solve(L, D * eq[:, :, None]) * eq[:, :, None]


def moment_fit(
    x: FloatArray,
    f: FloatArray,
    ranges: WindowRanges,
    queries: FloatArray,
    fit: FitSettings,
    orders: tuple[int, ...],
    need_norm: bool = True,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Values ``(Q, T, k)``, weight norms ``(Q, T)``, rounding ``(Q, T, k)`` and ``rcond``.

    The moments ``S, S^(2), B``, the Gram matrix and its factor depend on the
    window only, so they are formed once per distinct window
    (:func:`unique_windows`) and from its ``count`` particles only (no
    padding); the query enters through ``d`` alone.

    Parameters
    ----------
    x, f : ndarray (n,), (n, k)
        Sorted particles and samples.
    ranges : WindowRanges
        The block's windows, window frame ``(centre, scale)`` and basis frame
        ``(mid, rad)``: weights ``W(|x_j - c|/s)``, ``v = (x_j - mid)/rad``.
    queries : ndarray (Q,)
        Query positions.
    fit : FitSettings
        Degree, window and particle counts (the fit weight is ``W_j c_j`` and
        the sample variance ``sigma^2 / c_j``).
    orders : tuple of int
        Derivative orders.
    need_norm : bool
        Compute the weight norms (else they are NaN and so is ``rounding``).

    Returns
    -------
    values : ndarray (Q, T, k)
        Derivative estimates in x units.
    norm : ndarray (Q, T)
        Weight norms ``||w||_2`` (count-weighted).
    rounding : ndarray (Q, T, k)
        ``eps ||w||_2 ||f_window||_2``.
    rcond : ndarray (Q,)
        Pivot ratio of each equilibrated Gram matrix.
    """
    degree, window, counts = fit.degree, fit.window, fit.counts
    rep, inverse = unique_windows(ranges)
    count = ranges.count[rep]
    nonempty = count > 0
    ends = np.cumsum(count)
    starts = (ends - count)[nonempty]
    row = np.repeat(np.arange(len(rep)), count)  # the window of each flat entry
    first = ranges.lo[rep]
    pos = np.arange(int(ends[-1]) if len(ends) else 0) - (ends - count)[row]
    index = first[row] + pos * ranges.stride[rep][row]
    xn = x[index]
    centre, scale = ranges.centre[rep][row], ranges.scale[rep][row]
    W = window_weight(np.abs(xn - centre) / scale, window)
    V = (xn - ranges.mid[rep][row]) / ranges.rad[rep][row]
    if counts is not None:
        c = counts[index]
        W2 = W * W * c
        W = W * c
    else:
        W2 = W * W
    F = f[index]
    nb = degree + 1
    U = len(rep)
    S = np.empty((U, 2 * degree + 1))
    S2 = np.empty_like(S)
    B = np.empty((U, nb, f.shape[1]))
    power = W.copy()
    power2 = W2
    for m in range(2 * degree + 1):
        if m:
            power *= V
            if need_norm:
                power2 *= V
        S[:, m] = _segment_sum(power, starts, nonempty)
        if need_norm:
            S2[:, m] = _segment_sum(power2, starts, nonempty)
        if m < nb:
            B[:, m] = _segment_sum(power[:, None] * F, starts, nonempty)
    b = legendre_monomial_matrix(degree) @ B
    L, eq, rcond = _factor(_gram(S, degree))
    Z = _directions(queries, ranges, degree, orders, L[inverse], eq[inverse])  # (Q, nb, T)
    values = np.einsum("qat,qak->qtk", Z, b[inverse])
    if need_norm:
        G2 = _gram(S2, degree)
        norm = np.sqrt(np.maximum(np.einsum("qat,qab,qbt->qt", Z, G2[inverse], Z), 0.0))
    else:
        norm = np.full(Z.shape[::2], np.nan)
    f_norm = np.sqrt(_segment_sum(F * F, starts, nonempty))[inverse]
    rounding = np.finfo(float).eps * norm[:, :, None] * f_norm[:, None, :]
    return values, norm, rounding, rcond[inverse]


def moment_weights(
    x: FloatArray,
    ranges: WindowRanges,
    queries: FloatArray,
    fit: FitSettings,
    orders: tuple[int, ...],
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Explicit weights ``(R, m, T)`` of the moment-path fit, its weight norms and ``rcond``.

    The moment path's estimate is ``z^T b`` with ``b = sum_j W_j phi(v_j) f_j``
    (``phi`` the Legendre basis, ``z = G^{-1} d`` per order), so its weight on
    particle ``j`` is ``w_j = W_j phi(v_j)^T z``: the same ``z`` as
    :func:`moment_fit`, without the iterative refinement of the direct path, so
    that ``sum_j w_j f_j`` is the moment path's number to its own rounding.
    The norms are :func:`moment_fit`'s, ``sqrt(z^T T H^{(2)} T^T z)``.  For a
    few windows: padded to the widest (padding carries zero weight).

    Parameters
    ----------
    x : ndarray (n,)
        Sorted particles.
    ranges : WindowRanges
        The windows (unthinned: ``stride`` 1), no particle counts.
    queries : ndarray (R,)
        Query positions.
    fit : FitSettings
        Degree and window.
    orders : tuple of int
        Derivative orders.

    Returns
    -------
    weights : ndarray (R, m, T)
        x-unit weights, ``weights[r, i]`` on particle ``lo[r] + i``.
    norm : ndarray (R, T)
        Weight norms ``||w||_2`` from the moments.
    rcond : ndarray (R,)
        Pivot ratio of each equilibrated Gram matrix.
    """
    degree = fit.degree
    width = max(int(ranges.count.max()), 1)
    col = np.arange(width)
    valid = col[None, :] < ranges.count[:, None]
    xn = x[np.minimum(ranges.lo[:, None] + col[None, :], len(x) - 1)]
    W = window_weight(np.abs(xn - ranges.centre[:, None]) / ranges.scale[:, None], fit.window)
    W = W * valid
    V = (xn - ranges.mid[:, None]) / ranges.rad[:, None]
    S = np.empty((len(queries), 2 * degree + 1))
    S2 = np.empty_like(S)
    power, power2 = W.copy(), W * W
    for m in range(2 * degree + 1):
        if m:
            power *= V
            power2 *= V
        S[:, m] = power.sum(axis=1)
        S2[:, m] = power2.sum(axis=1)
    L, eq, rcond = _factor(_gram(S, degree))
    Z = _directions(queries, ranges, degree, orders, L, eq)  # (R, nb, T)
    G2 = _gram(S2, degree)
    norm = np.sqrt(np.maximum(np.einsum("qat,qab,qbt->qt", Z, G2, Z), 0.0))
    phi = basis_matrix(V[:, :, None], degree)  # (R, m, nb)
    return np.matmul(phi, Z) * W[:, :, None], norm, rcond
