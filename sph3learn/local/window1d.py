"""The corrected scheme on sorted 1-D particles: contiguous windows, batched fits.

For a query ``x`` and smoothing length ``h`` the window centre is
``c = clip(x, x_0 + h, x_{n-1} - h)`` and the neighbourhood is the particles
within the support radius ``s = TAPER * h`` of ``c``, weighted by
``W(|x_j - c| / s)``.  Inside the data this is the symmetric window ``c = x``;
within ``h`` of an end it is one-sided of the same width, so every query sees
about the same number of particles and no stencil runs off the data.  The
weights vanish continuously at the support's edge (a particle on the edge is
not in or out by round-off) but not at the data's ends, where ``|x_j - c| <= h``
keeps the end particle's weight at ``W(1/TAPER)``.  The local fit of
:mod:`sph3learn.local.basis` is evaluated at ``v_0 = (x - c)/s``.

Windows come from ``searchsorted`` on the sorted positions.  A window holding
more than ``max_neighbours`` particles is thinned to every ``k``-th one (exact
data only: the rounding floor still falls as ``h`` grows).
Wide windows use the moment form of :mod:`sph3learn.local.moments1d`.
Queries are processed in chunks of at most
``FitSettings.block`` (query, neighbour) pairs; degenerate windows are widened
by :func:`sph3learn.local.windows.widen_until_solvable`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..kernels import window_weight
from . import moments1d
from .basis import local_polynomial_weights
from .estimate import FitSettings, LocalEstimate
from .windows import (
    TAPER,
    WIDEN_FACTOR,
    WindowFrame,
    WindowRanges,
    chunks,
    interval_bounds,
    padded_windows,
    widen_until_solvable,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

FILL_MIN = 0.1
"""Smallest acceptable ratio ``rad / s`` of the neighbours' half-span to the
support radius.  The basis frame is the neighbours' span, so ``rcond`` cannot
see a tight cluster inside a wide window; but the f''' of a fit over a span
``2 rad`` amplifies the rounding of ``f`` by ``(s / rad)^3`` over that of a
filled window, so such a window is widened instead (measured:
docs/measurements.md).  Filled windows have ``rad/s >= 0.8`` (``2/3`` at the
cap, where every particle is inside), so this never widens a window of regular
data."""

MOMENT_RCOND_MIN = 1e-3
"""Queries of the moment path (:mod:`sph3learn.local.moments1d`) whose
``rcond`` falls below this are recomputed by the direct path.  The moment
path forms ``G`` from monomial moments, without iterative refinement, so its
relative error grows like ``1 / rcond``; the threshold sends ill-conditioned
windows to the accurate path while regular data keep the fast one (measured:
docs/measurements.md)."""


def min_particles(degree: int) -> int:
    """Distinct particles a degree-``p`` fit needs: ``p + 1``.

    Parameters
    ----------
    degree : int
        Polynomial degree ``p``.

    Returns
    -------
    int
    """
    return degree + 1


THIN_MIN_PARTICLES = 20000
"""Exact data are thinned only above this many particles: below it the full
windows are cheap, and results stay identical to the explicit weights of
:func:`corrected_weights_1d` (used by the transformer and the pandas face)."""


def exact_data_neighbours(degree: int, n: int | None = None) -> int | None:
    """Window size to thin to on exact data: ``max(24, 4 (p + 1))`` particles.

    On exact data a wider window only lowers the rounding floor by
    ``1/sqrt(m)``, while the cost grows with ``m``: thinning trades a little
    accuracy for speed (measured: docs/measurements.md).  Noisy data are never
    thinned, nor are data with at most :data:`THIN_MIN_PARTICLES` particles.

    Parameters
    ----------
    degree : int
        Polynomial degree ``p``.
    n : int, optional
        Number of particles.

    Returns
    -------
    int or None
        The cap, or ``None`` (no thinning).
    """
    if n is not None and n <= THIN_MIN_PARTICLES:
        return None
    return max(24, 4 * (degree + 1))


def _ranges(x: FloatArray, queries: FloatArray, h: FloatArray, fit: FitSettings) -> WindowRanges:
    """The block's windows as index ranges: centres clipped ``h`` inside the ends, support
    ``TAPER h``, every ``stride``-th particle when thinned."""
    centre = np.clip(queries, x[0] + h, x[-1] - h)
    scale = TAPER * h
    lo, hi = interval_bounds(x, centre - scale, centre + scale)
    if fit.max_neighbours is not None:
        stride = np.maximum(1, -(-(hi - lo) // fit.max_neighbours))
    else:
        stride = np.ones_like(lo)
    count = (hi - lo + stride - 1) // stride
    n = len(x)
    first = x[np.minimum(lo, n - 1)]
    last = x[np.minimum(lo + np.maximum(count - 1, 0) * stride, n - 1)]
    mid = 0.5 * (first + last)
    rad = 0.5 * (last - first)
    rad = np.where(rad > 0, rad, scale)
    return WindowRanges(lo, count, stride, centre, scale, mid, rad)


def _windows(x: FloatArray, queries: FloatArray, h: FloatArray, fit: FitSettings) -> WindowFrame:
    """The block's windows (:func:`_ranges`), padded into a rectangular frame."""
    rg = _ranges(x, queries, h, fit)
    index, valid = padded_windows(rg.lo, rg.lo + rg.count * rg.stride, len(x), rg.stride)
    return WindowFrame(index, valid, rg.centre, rg.scale, rg.mid, rg.rad)


def _usable(frame: WindowFrame | WindowRanges, support: IntArray, degree: int) -> NDArray[np.bool_]:
    """Windows with enough particles that fill at least :data:`FILL_MIN` of the support."""
    return (support >= min_particles(degree)) & (frame.rad >= FILL_MIN * frame.scale)


def _block_weights(
    x: FloatArray, queries: FloatArray, h: FloatArray, fit: FitSettings, orders: tuple[int, ...]
) -> tuple[IntArray, FloatArray, FloatArray]:
    """Neighbour indices ``(Q, m)``, x-unit weights ``(Q, m, T)`` and ``rcond`` of a block.

    Padding entries carry zero weight.
    """
    fr = _windows(x, queries, h, fit)
    xn = x[fr.index]
    W = window_weight(np.abs(xn - fr.centre[:, None]) / fr.scale[:, None], fit.window) * fr.valid
    if fit.counts is not None:
        W = W * fit.counts[fr.index]
    order_idx = np.array(orders, dtype=np.intp)[:, None]
    xi = (xn - fr.mid[:, None]) / fr.rad[:, None]
    xi0 = ((queries - fr.mid) / fr.rad)[:, None]
    lw = local_polynomial_weights(xi[:, :, None], W, xi0, fit.degree, order_idx)
    length = fr.rad if fit.unit is None else fr.rad / fit.unit
    per_x = length[:, None] ** -order_idx[:, 0][None, :].astype(float)  # (Q, T)
    ok = _usable(fr, np.count_nonzero(W > 0, axis=1), fit.degree)
    return fr.index, lw.weights * per_x[:, None, :], np.where(ok, lw.rcond, 0.0)


def _fit_block(
    x: FloatArray,
    f: FloatArray,
    queries: FloatArray,
    h: FloatArray,
    fit: FitSettings,
    orders: tuple[int, ...],
    need_norm: bool,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Values ``(Q, T, k)``, weight norms ``(Q, T)``, rounding ``(Q, T, k)`` and ``rcond``.

    Wide windows take the moment path; its queries with ``rcond <``
    :data:`MOMENT_RCOND_MIN` are redone by the direct path (iterative
    refinement).  A window whose neighbours fill less than :data:`FILL_MIN` of
    the support gets ``rcond = 0`` (degenerate: the caller widens it).
    """
    rg = _ranges(x, queries, h, fit)
    width = max(int(rg.count.max()), 1)  # the padded width
    wide = width > moments1d.MIN_WIDTH_FACTOR * (fit.degree + 1)
    top = moments1d.MAX_DEGREE if fit.moment_degree is None else fit.moment_degree
    if not (wide and fit.degree <= top):
        return _direct_fit(x, f, queries, h, fit, orders, need_norm)
    values, norm, rounding, rcond = moments1d.moment_fit(x, f, rg, queries, fit, orders, need_norm)
    ok = _usable(rg, rg.count, fit.degree)
    rcond = np.where(ok, rcond, 0.0)
    redo = np.flatnonzero(ok & (rcond < MOMENT_RCOND_MIN))
    if len(redo):
        out = _direct_fit(x, f, queries[redo], h[redo], fit, orders, need_norm)
        values[redo], norm[redo], rounding[redo], rcond[redo] = out
    return values, norm, rounding, rcond


def _direct_fit(
    x: FloatArray,
    f: FloatArray,
    queries: FloatArray,
    h: FloatArray,
    fit: FitSettings,
    orders: tuple[int, ...],
    need_norm: bool,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """:func:`_fit_block` from explicit per-neighbour weights (:func:`_block_weights`)."""
    index, w, rcond = _block_weights(x, queries, h, fit, orders)
    fn = f[index]  # (Q, m, k)
    values = np.einsum("qmt,qmk->qtk", w, fn)
    inv_count = 1.0 if fit.counts is None else 1.0 / fit.counts[index][:, :, None]
    norm = np.sqrt(np.einsum("qmt,qmt->qt", w, w * inv_count))
    used = np.any(w != 0, axis=2)  # padding carries zero weight
    f_norm = np.sqrt(np.einsum("qm,qmk,qmk->qk", used.astype(float), fn, fn))
    rounding = np.finfo(float).eps * norm[:, :, None] * f_norm[:, None, :]
    return values, norm, rounding, rcond


def _prepare(
    x: FloatArray, queries: FloatArray, h: float | FloatArray, degree: int
) -> tuple[FloatArray, float]:
    if len(x) < min_particles(degree):
        raise ValueError(
            f"too few particles: a degree-{degree} fit needs at least "
            f"{min_particles(degree)} distinct x values, got {len(x)}"
        )
    cap = 0.5 * float(x[-1] - x[0])
    hq = np.minimum(np.broadcast_to(np.asarray(h, dtype=np.float64), (len(queries),)), cap)
    # a window far too small for p + 1 particles (h = 1e-300 once took 1700 widening
    # rounds) starts at one holding 2 (p + 1); a window a few steps short keeps the
    # 1.5x ladder of widen_until_solvable, as the automatic choice measured it
    lo, hi = interval_bounds(x, queries - TAPER * hq, queries + TAPER * hq)
    few = np.flatnonzero(hi - lo < min_particles(degree))
    hq = hq.copy()
    if len(few):
        floor = smallest_window(x, queries[few], 2 * min_particles(degree))
        jump = floor > hq[few] * WIDEN_FACTOR**4
        hq[few[jump]] = np.minimum(floor[jump], cap)
    return hq, cap


def smallest_window(x: FloatArray, queries: FloatArray, count: int) -> FloatArray:
    """Smallest ``h`` whose support ``TAPER h`` around each query holds ``count`` particles.

    The distance to each query's ``count``-th nearest particle (among the
    ``count`` on either side), over ``TAPER``, slightly enlarged so that the
    farthest particle has a positive window weight.

    Parameters
    ----------
    x : ndarray (n,)
        Sorted positions.
    queries : ndarray (Q,)
        Query positions.
    count : int
        Particles the window must hold.

    Returns
    -------
    ndarray (Q,)

    Examples
    --------
    >>> smallest_window(np.arange(10.0), np.array([0.0, 4.5]), 2) * TAPER / 1.01
    array([1. , 0.5])
    """
    i = np.searchsorted(x, queries)
    offsets = np.arange(-count, count + 1)
    near = i[:, None] + offsets[None, :]
    inside = (near >= 0) & (near < len(x))
    gap = np.abs(x[np.clip(near, 0, len(x) - 1)] - queries[:, None])
    dist = np.sort(np.where(inside, gap, np.inf), axis=1)
    far = dist[:, min(count, len(x)) - 1]
    return 1.01 * far / TAPER


def _singular(x: FloatArray, queries: FloatArray, degree: int) -> Callable[[int, float], str]:
    def describe(q: int, rcond: float) -> str:
        return (
            f"the degree-{degree} local fit at query {q} (x={queries[q]!r}) is singular even "
            f"with all {len(x)} particles (rcond={rcond:.1e}); use a lower degree or more "
            "distinct particles"
        )

    return describe


@dataclass(frozen=True)
class WindowWeights:
    """Explicit weights: ``estimate[q, t] = sum_m weights[q, m, t] * f[index[q, m]]``.

    Attributes
    ----------
    index : ndarray (Q, m) of int
        Neighbour indices (padding carries zero weight).
    weights : ndarray (Q, m, T)
        x-unit weights per derivative order.
    h : ndarray (Q,)
        Half-width used per query, after any widening.
    rcond : ndarray (Q,)
        Pivot ratio of each final fit.
    """

    index: IntArray
    weights: FloatArray
    h: FloatArray
    rcond: FloatArray


def corrected_weights_1d(
    x: FloatArray,
    queries: FloatArray,
    h: float | FloatArray,
    fit: FitSettings | int,
    orders: tuple[int, ...] = (3,),
) -> WindowWeights:
    """The corrected fit's weights themselves, for reuse across many signals.

    Same neighbourhoods, widening and errors as :func:`corrected_1d`, but the
    weights are returned (unchunked: ``Q * width * len(orders)`` floats) so
    that they can be applied to many ``f`` sampled at the same ``x``, e.g. as a
    sparse matrix.

    Parameters
    ----------
    x : ndarray (n,)
        Sorted, distinct particle positions.
    queries : ndarray (Q,)
        Query positions.
    h : float or ndarray (Q,)
        Half-width; capped at half the span.
    fit : FitSettings or int
        Fit settings, or the degree.
    orders : tuple of int
        Derivative orders.

    Returns
    -------
    WindowWeights

    Raises
    ------
    ValueError
        With too few particles, or a window degenerate even at the whole data.
    """
    fit = FitSettings.of(fit)
    hq, cap = _prepare(x, queries, h, fit.degree)
    Q = len(queries)
    passes: list[tuple[IntArray, IntArray, FloatArray]] = []

    def run(todo: IntArray) -> FloatArray:
        index, w, rcond = _block_weights(x, queries[todo], hq[todo], fit, orders)
        passes.append((todo, index, w))
        return rcond

    rcond = widen_until_solvable(hq, cap, run, _singular(x, queries, fit.degree))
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
    fit: FitSettings | int,
    orders: tuple[int, ...] = (3,),
    need_norm: bool = True,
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
        Smoothing length (support radius ``TAPER * h``); capped at half the span.
    fit : FitSettings or int
        Degree ``p >= max(orders)``, window, thinning cap, counts, block size
        (an int is the degree with default settings).
    orders : tuple of int
        Derivative orders to return (3 for f''').
    need_norm : bool
        Whether ``weight_norm`` (and ``rounding``) are needed; skipping them
        saves work on wide windows (measured: docs/measurements.md).

    Returns
    -------
    LocalEstimate
        With ``reach`` the ``h`` used per query (after any widening).

    Raises
    ------
    ValueError
        With fewer than ``p + 1`` particles, or if a window stays degenerate
        even when widened to the whole data.
    """
    fit = FitSettings.of(fit)
    hq, cap = _prepare(x, queries, h, fit.degree)
    Q, T, k = len(queries), len(orders), f.shape[1]
    values = np.empty((Q, T, k))
    norm = np.empty((Q, T))
    rounding = np.empty((Q, T, k))
    rcond_all = np.empty(Q)

    def run(todo: IntArray) -> FloatArray:
        s = TAPER * hq[todo]
        lo, hi = interval_bounds(x, queries[todo] - s, queries[todo] + s)
        width = int((hi - lo).max()) + 1
        if fit.max_neighbours is not None:
            width = min(width, fit.max_neighbours + 1)
        for part in chunks(len(todo), width * (fit.degree + 1 + T + k), fit.block):
            sel = todo[part]
            out = _fit_block(x, f, queries[sel], hq[sel], fit, orders, need_norm)
            values[sel], norm[sel], rounding[sel], rcond_all[sel] = out
        return rcond_all[todo]

    rcond = widen_until_solvable(hq, cap, run, _singular(x, queries, fit.degree))
    return LocalEstimate(values, norm, rounding, hq, rcond)
