"""The corrected scheme on sorted 1-D particles: contiguous windows, batched fits.

For a query ``x`` and half-width ``h`` the neighbourhood is the particles in
``[c - h, c + h]`` with the window centre ``c = clip(x, x_0 + h, x_{n-1} - h)``.
Inside the data this is the symmetric window ``c = x``; within ``h`` of an end
it is the one-sided window of the same width, so every query sees the same
number of particles and no stencil runs off the data.  The local fit of
:mod:`sph3learn.schemes.corrected` is evaluated at ``u_0 = (x - c)/h``.

Windows come from ``searchsorted`` on the sorted positions; queries are
processed in chunks so that the padded ``(chunk, width)`` blocks stay within
:data:`sph3learn.neighbours.DEFAULT_BLOCK` pairs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..kernels import window_weight
from ..neighbours import DEFAULT_BLOCK, chunks, interval_bounds, padded_windows
from .corrected import RCOND_MIN, local_polynomial_weights

FloatArray = NDArray[np.float64]

TAPER = 1.5
"""Window weights are ``W(|u| / TAPER)``: they taper over the window but do not
vanish at its edge, so the end particle of a one-sided window keeps a weight.
Measured on 51 i.i.d. particles (exp, sin, degree 11): a window that vanishes at
its edge loses about 10x at the ends, and the taper recovers it."""

WIDEN_FACTOR = 1.5
"""A degenerate neighbourhood (too few particles, or ``rcond < RCOND_MIN``) is
retried with its half-width multiplied by this factor, up to the data span."""


@dataclass(frozen=True)
class LocalEstimate:
    """Derivative estimates of a batch of queries.

    Attributes
    ----------
    values : ndarray (Q, T, k)
        ``d^r f / dx^r`` for each requested order ``r`` and output column.
    weight_norm : ndarray (Q, T)
        ``sqrt(sum_j w_j^2)`` in x units: the standard error per unit noise.
    rounding : ndarray (Q, T, k)
        ``eps * sum_j |w_j f_j|``: the size of the rounding error of the sum.
    h : ndarray (Q,)
        Half-width actually used (after any widening).
    rcond : ndarray (Q,)
        Pivot ratio of each local Gram matrix.
    """

    values: FloatArray
    weight_norm: FloatArray
    rounding: FloatArray
    h: FloatArray
    rcond: FloatArray


def min_particles(degree: int) -> int:
    """Distinct particles a degree-``p`` fit needs: ``p + 1``."""
    return degree + 1


def _block_weights(
    x: FloatArray,
    queries: FloatArray,
    h: FloatArray,
    degree: int,
    orders: tuple[int, ...],
    window: str,
    max_neighbours: int | None,
) -> tuple[NDArray[np.intp], FloatArray, FloatArray]:
    """Neighbour indices ``(Q, m)``, x-unit weights ``(Q, m, T)`` and ``rcond`` of a block.

    Padding entries carry zero weight.
    """
    n = len(x)
    centre = np.clip(queries, x[0] + h, x[-1] - h)
    lo, hi = interval_bounds(x, centre - h, centre + h)
    stride = None
    if max_neighbours is not None:
        stride = np.maximum(1, -(-(hi - lo) // max_neighbours))
    index, valid = padded_windows(lo, hi, n, stride)
    U = (x[index] - centre[:, None]) / h[:, None]
    W = window_weight(np.abs(U) / TAPER, window) * valid
    u0 = ((queries - centre) / h)[:, None]
    order_idx = np.array(orders, dtype=np.intp)[:, None]
    lw = local_polynomial_weights(U[:, :, None], W, u0, degree, order_idx)
    scale = h[:, None] ** -order_idx[:, 0][None, :].astype(float)  # (Q, T)
    support = np.count_nonzero(W > 0, axis=1)
    rcond = np.where(support >= min_particles(degree), lw.rcond, 0.0)
    return index, lw.weights * scale[:, None, :], rcond


def _fit_block(
    x: FloatArray,
    f: FloatArray,
    queries: FloatArray,
    h: FloatArray,
    degree: int,
    orders: tuple[int, ...],
    window: str,
    max_neighbours: int | None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    index, w, rcond = _block_weights(x, queries, h, degree, orders, window, max_neighbours)
    fn = f[index]  # (Q, m, k)
    values = np.einsum("qmt,qmk->qtk", w, fn)
    norm = np.sqrt(np.einsum("qmt,qmt->qt", w, w))
    rounding = np.finfo(float).eps * np.einsum("qmt,qmk->qtk", np.abs(w), np.abs(fn))
    return values, norm, rounding, rcond


def _widen(
    queries: FloatArray,
    hq: FloatArray,
    rcond: FloatArray,
    todo: NDArray[np.intp],
    cap: float,
    degree: int,
    n: int,
) -> NDArray[np.intp]:
    """Queries of ``todo`` to retry wider (``hq`` updated in place); raise if at the cap."""
    bad = todo[rcond[todo] < RCOND_MIN]
    stuck = bad[hq[bad] >= cap]
    if len(stuck):
        q = int(stuck[0])
        raise ValueError(
            f"the degree-{degree} local fit at query {q} (x={queries[q]!r}) is singular even "
            f"with all {n} particles (rcond={rcond[q]:.1e}); use a lower degree or more "
            "distinct particles"
        )
    hq[bad] = np.minimum(hq[bad] * WIDEN_FACTOR, cap)
    return bad


def _prepare(
    x: FloatArray, queries: FloatArray, h: float | FloatArray, degree: int
) -> tuple[FloatArray, float]:
    if len(x) < min_particles(degree):
        raise ValueError(
            f"too few particles: a degree-{degree} fit needs at least "
            f"{min_particles(degree)} distinct x values, got {len(x)}"
        )
    cap = 0.5 * float(x[-1] - x[0])
    hq = np.minimum(np.broadcast_to(np.asarray(h, dtype=np.float64), (len(queries),)), cap).copy()
    return hq, cap


@dataclass(frozen=True)
class WindowWeights:
    """Explicit weights: ``estimate[q, t] = sum_m weights[q, m, t] * f[index[q, m]]``."""

    index: NDArray[np.intp]
    weights: FloatArray
    h: FloatArray
    rcond: FloatArray


def corrected_weights_1d(
    x: FloatArray,
    queries: FloatArray,
    h: float | FloatArray,
    degree: int,
    orders: tuple[int, ...] = (3,),
    window: str = "triweight",
    max_neighbours: int | None = None,
) -> WindowWeights:
    """The corrected scheme's weights themselves, for reuse across many signals.

    Same neighbourhoods, widening and errors as :func:`corrected_1d`, but the
    weights are returned (unchunked: ``Q * width * len(orders)`` floats) so
    that they can be applied to many ``f`` sampled at the same ``x``, e.g. as a
    sparse matrix.
    """
    hq, cap = _prepare(x, queries, h, degree)
    Q = len(queries)
    rcond = np.empty(Q)
    passes: list[tuple[NDArray[np.intp], NDArray[np.intp], FloatArray]] = []
    todo = np.arange(Q)
    while len(todo):
        index, w, rcond[todo] = _block_weights(
            x, queries[todo], hq[todo], degree, orders, window, max_neighbours
        )
        passes.append((todo, index, w))
        todo = _widen(queries, hq, rcond, todo, cap, degree, len(x))
    width = max(p[1].shape[1] for p in passes)
    index = np.zeros((Q, width), dtype=np.intp)
    weights = np.zeros((Q, width, len(orders)))
    for rows, idx, w in passes:  # later passes (widened) overwrite earlier ones
        index[rows] = 0
        weights[rows] = 0.0
        index[rows, : idx.shape[1]] = idx
        weights[rows, : idx.shape[1]] = w
    return WindowWeights(index, weights, hq, rcond)


def corrected_1d(
    x: FloatArray,
    f: FloatArray,
    queries: FloatArray,
    h: float | FloatArray,
    degree: int,
    orders: tuple[int, ...] = (3,),
    window: str = "triweight",
    max_neighbours: int | None = None,
    block: int = DEFAULT_BLOCK,
) -> LocalEstimate:
    """Moment-corrected derivative estimates at 1-D query points.

    Parameters
    ----------
    x : ndarray (n,)
        Sorted, distinct particle positions.
    f : ndarray (n, k)
        Samples, one column per output.
    queries : ndarray (Q,)
        Query positions inside ``[x[0], x[-1]]``.
    h : float or ndarray (Q,)
        Half-width of each window; capped at half the data span.
    degree : int
        Local polynomial degree ``p >= max(orders)``.
    orders : tuple of int
        Derivative orders to return (3 for f''').
    window : str
        Window weight, see :data:`sph3learn.kernels.WINDOWS`.
    max_neighbours : int, optional
        Thin windows holding more particles than this to every ``s``-th one.
    block : int
        Target ``(query, neighbour)`` pairs per chunk.

    Returns
    -------
    LocalEstimate

    Raises
    ------
    ValueError
        If a window stays degenerate even when widened to the whole data.
    """
    hq, cap = _prepare(x, queries, h, degree)
    Q = len(queries)
    k = f.shape[1]
    T = len(orders)
    values = np.empty((Q, T, k))
    norm = np.empty((Q, T))
    rounding = np.empty((Q, T, k))
    rcond = np.empty(Q)
    todo = np.arange(Q)
    while len(todo):
        lo, hi = interval_bounds(x, queries[todo] - hq[todo], queries[todo] + hq[todo])
        width = int((hi - lo).max()) + 1
        if max_neighbours is not None:
            width = min(width, max_neighbours + 1)
        per_item = width * (degree + 1) * (degree + 1 + T)
        for part in chunks(len(todo), per_item, block):
            sel = todo[part]
            out = _fit_block(x, f, queries[sel], hq[sel], degree, orders, window, max_neighbours)
            values[sel], norm[sel], rounding[sel], rcond[sel] = out
        todo = _widen(queries, hq, rcond, todo, cap, degree, len(x))
    return LocalEstimate(values, norm, rounding, hq, rcond)
