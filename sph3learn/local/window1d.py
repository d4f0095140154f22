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
from .basis import (
    RCOND_MIN,
    LocalWeights,
    basis_derivatives,
    basis_matrix,
    batched_cholesky,
    cholesky_solve,
    local_polynomial_weights,
)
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

EPS = float(np.finfo(np.float64).eps)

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


def window_bounds(
    x: FloatArray, queries: FloatArray, h: float | FloatArray
) -> tuple[IntArray, IntArray, FloatArray]:
    """Index ranges ``[lo, hi)`` of the fits' windows and their centres.

    A window's centre is the query clipped ``h`` inside the ends, and its
    support ``TAPER h`` around that centre.

    Parameters
    ----------
    x : ndarray (n,)
        Sorted positions.
    queries : ndarray (Q,)
        Query positions.
    h : float or ndarray (Q,)
        Half-widths (after any widening).

    Returns
    -------
    lo, hi : ndarray (Q,) of int
    centre : ndarray (Q,)
    """
    centre = np.clip(queries, x[0] + h, x[-1] - h)
    lo, hi = interval_bounds(x, centre - TAPER * h, centre + TAPER * h)
    return lo, hi, centre


def _ranges(x: FloatArray, queries: FloatArray, h: FloatArray, fit: FitSettings) -> WindowRanges:
    """The block's windows as index ranges: centres clipped ``h`` inside the ends, support
    ``TAPER h``, every ``stride``-th particle when thinned."""
    lo, hi, centre = window_bounds(x, queries, h)
    scale = TAPER * h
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
    lw = _weights_by_window(x, queries, h, fit, xi, W, xi0, order_idx)
    length = fr.rad if fit.unit is None else fr.rad / fit.unit
    per_x = length[:, None] ** -order_idx[:, 0][None, :].astype(float)  # (Q, T)
    ok = _usable(fr, np.count_nonzero(W > 0, axis=1), fit.degree)
    return fr.index, lw.weights * per_x[:, None, :], np.where(ok, lw.rcond, 0.0)


def _weights_by_window(
    x: FloatArray,
    queries: FloatArray,
    h: FloatArray,
    fit: FitSettings,
    xi: FloatArray,
    W: FloatArray,
    xi0: FloatArray,
    order_idx: IntArray,
) -> LocalWeights:
    """:func:`~sph3learn.local.basis.local_polynomial_weights` of a block, each distinct
    window factored once.

    Queries within ``h`` of an end share the window of the clipped centre
    ``x_0 + h`` (``x_{n-1} - h``); their basis, Gram matrix and factor are formed
    once (``window=``), the rest per query as before: the same bits as one fit per
    query, whichever queries come together.
    """
    rep, inverse = moments1d.unique_windows(_ranges(x, queries, h, fit))
    if len(rep) == len(queries):  # every window its own
        return local_polynomial_weights(xi[:, :, None], W, xi0, fit.degree, order_idx)
    return local_polynomial_weights(
        xi[rep, :, None], W[rep], xi0, fit.degree, order_idx, window=inverse
    )


def _fit_block(
    x: FloatArray,
    f: FloatArray,
    queries: FloatArray,
    h: FloatArray,
    fit: FitSettings,
    orders: tuple[int, ...],
    need_norm: bool,
    share_grid: bool = False,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Values ``(Q, T, k)``, weight norms ``(Q, T)``, rounding ``(Q, T, k)`` and ``rcond``.

    Wide windows take the moment path; its queries with ``rcond <``
    :data:`MOMENT_RCOND_MIN` are redone by the direct path (iterative
    refinement).  A window whose neighbours fill less than :data:`FILL_MIN` of
    the support gets ``rcond = 0`` (degenerate: the caller widens it).  With
    ``share_grid``, interior nodes of a uniform grid that share a window shape
    take one filter (:func:`_grid_groups`, :func:`_filtered_fit`).
    """
    rg = _ranges(x, queries, h, fit)
    width = max(int(rg.count.max()), 1)  # the padded width
    wide = width > moments1d.MIN_WIDTH_FACTOR * (fit.degree + 1)
    top = moments1d.MAX_DEGREE if fit.moment_degree is None else fit.moment_degree
    moment = wide and fit.degree <= top
    groups = _grid_groups(x, queries, h, rg, fit) if share_grid else None
    if groups is None:
        return _general_fit(x, f, queries, h, fit, orders, need_norm, moment, rg)
    members, group, reps = groups
    Q, T, k = len(queries), len(orders), f.shape[1]
    values = np.empty((Q, T, k))
    norm = np.empty((Q, T))
    rounding = np.empty((Q, T, k))
    rcond = np.empty(Q)
    rest = np.ones(Q, dtype=bool)
    rest[members] = False
    rest_idx = np.flatnonzero(rest)
    if len(rest_idx):
        sub, q_rest, h_rest = _take(rg, rest_idx), queries[rest_idx], h[rest_idx]
        out = _general_fit(x, f, q_rest, h_rest, fit, orders, need_norm, moment, sub)
        values[rest_idx], norm[rest_idx], rounding[rest_idx], rcond[rest_idx] = out
    out = _filtered_fit(x, f, queries, h, rg, members, group, reps, fit, orders, need_norm, moment)
    values[members], norm[members], rounding[members], rcond[members] = out
    return values, norm, rounding, rcond


GROUP_MIN = 3
"""Fewest queries sharing a window shape for :func:`_grid_groups` to give them a filter."""

UNIFORM_RTOL = 1e-13
"""Largest deviation from ``x_0 + i dx``, per ``dx``, of a grid whose windows share a filter."""


def _take(rg: WindowRanges, rows: IntArray) -> WindowRanges:
    """The windows ``rows`` of a block."""
    return WindowRanges(
        rg.lo[rows], rg.count[rows], rg.stride[rows], rg.centre[rows], rg.scale[rows],
        rg.mid[rows], rg.rad[rows],
    )  # fmt: skip


def _grid_groups(
    x: FloatArray, queries: FloatArray, h: FloatArray, rg: WindowRanges, fit: FitSettings
) -> tuple[IntArray, IntArray, IntArray] | None:
    """Queries at interior grid nodes, grouped by window shape, or ``None``.

    On ``x_i = x_0 + i dx`` the window of a query at node ``i`` (centre
    unclipped, neither end particle inside) holds the particles ``lo .. lo +
    count - 1``; queries with the same ``h``, ``lo - i`` and ``count`` see the
    same offsets ``(x_j - x_i)/h``, so their fits are one filter ``w``:
    ``\\hat f^{(r)}(x_i) = \\sum_m w_m f_{lo + m}``.  Only unthinned, unweighted
    fits qualify, over a stretch of ``x`` uniform to :data:`UNIFORM_RTOL`.

    Returns
    -------
    (members, group, reps) or None
        ``members`` the grouped queries, ``group[i]`` the group of
        ``members[i]``, ``reps[g]`` one query of group ``g``; ``None`` when no
        group has :data:`GROUP_MIN` queries.
    """
    n = len(x)
    plain = fit.counts is None and fit.max_neighbours is None
    if not plain or n < 3 or len(queries) < GROUP_MIN:
        return None
    dx = (x[-1] - x[0]) / (n - 1)
    node = np.rint((queries - x[0]) / dx).astype(np.intp)
    on = (node >= 0) & (node < n)
    on &= np.abs(queries - x[np.clip(node, 0, n - 1)]) <= 4 * EPS * np.abs(queries)
    on &= (rg.centre == queries) & (rg.lo >= 1) & (rg.lo + rg.count <= n - 1)
    on &= rg.count >= min_particles(fit.degree)
    cand = np.flatnonzero(on)
    if len(cand) < GROUP_MIN:
        return None
    shift, count, hc = rg.lo[cand] - node[cand], rg.count[cand], h[cand]
    order = np.lexsort((shift, count, hc))
    new = np.ones(len(order), dtype=bool)
    new[1:] = (
        (hc[order][1:] != hc[order][:-1])
        | (count[order][1:] != count[order][:-1])
        | (shift[order][1:] != shift[order][:-1])
    )
    label = np.cumsum(new) - 1
    sizes = np.bincount(label)
    keep = sizes[label] >= GROUP_MIN
    if not keep.any():
        return None
    members = cand[order][keep]
    _, group = np.unique(label[keep], return_inverse=True)
    lo = int(rg.lo[members].min()) - 1
    hi = int((rg.lo[members] + rg.count[members]).max()) + 1
    span = x[lo:hi]
    ideal = x[0] + np.arange(lo, hi) * dx
    if not np.max(np.abs(span - ideal)) <= UNIFORM_RTOL * dx + 8 * EPS * np.abs(span).max():
        return None
    first = np.flatnonzero(np.r_[True, group[1:] != group[:-1]])  # members sorted by group
    middle = first + (np.bincount(group) // 2)
    return members, group, members[middle]


def _filtered_fit(
    x: FloatArray,
    f: FloatArray,
    queries: FloatArray,
    h: FloatArray,
    rg: WindowRanges,
    members: IntArray,
    group: IntArray,
    reps: IntArray,
    fit: FitSettings,
    orders: tuple[int, ...],
    need_norm: bool,
    moment: bool,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """:func:`_fit_block` of the grouped grid queries: each group's weights ``w`` from its
    representative, by the path the block takes, then ``sum_m w_m f_{lo + m}``.

    The moment path's weights are :func:`~sph3learn.local.moments1d.moment_weights`;
    a representative below :data:`MOMENT_RCOND_MIN` takes the direct path's, as
    the general path would.  The weight norm ``||w||_2`` is the path's own (from
    the moments, or from the weights) and the rounding bound
    ``eps ||w||_2 ||f_window||_2``.
    """
    G = len(reps)
    width = int(rg.count[reps].max())
    weights = np.zeros((G, width, len(orders)))
    rcond = np.zeros(G)
    direct = np.arange(G)
    w_norm = np.full((G, len(orders)), np.nan)
    if moment:
        w, wn, rc = moments1d.moment_weights(x, _take(rg, reps), queries[reps], fit, orders)
        if need_norm:
            w_norm[:] = wn
        ok = _usable(_take(rg, reps), rg.count[reps], fit.degree)
        rc = np.where(ok, rc, 0.0)
        weights[:, : w.shape[1]] = w
        rcond[:] = rc
        direct = np.flatnonzero(ok & (rc < MOMENT_RCOND_MIN))
    if len(direct):
        index, w, rc = _block_weights(x, queries[reps[direct]], h[reps[direct]], fit, orders)
        m = min(w.shape[1], width)
        weights[direct] = 0.0
        weights[direct, :m] = w[:, :m]  # padding beyond the window carries zero weight
        rcond[direct] = rc
    # flat: member i reads particles lo_i + j, j < count, with its group's weights
    count = rg.count[members]
    ends = np.cumsum(count)
    starts = ends - count
    row = np.repeat(np.arange(len(members)), count)
    pos = np.arange(int(ends[-1])) - starts[row]
    F = f[rg.lo[members][row] + pos]  # (N, k)
    Wf = weights[group[row], pos]  # (N, T)
    values = np.add.reduceat(Wf[:, :, None] * F[:, None, :], starts, axis=0)
    # the rounding bound reads the window's particles (moment path) or those with a
    # weight (direct path), as the general path does
    used = np.any(weights != 0.0, axis=2)
    used[~np.isin(np.arange(G), direct)] = True
    f_norm = np.sqrt(np.add.reduceat(F * F * used[group[row], pos][:, None], starts, axis=0))
    # the direct path's norm is that of its weights (the moment path's from the moments)
    w_norm[direct] = np.sqrt(np.einsum("gmt,gmt->gt", weights[direct], weights[direct]))
    rounding = EPS * w_norm[group][:, :, None] * f_norm[:, None, :]
    return values, w_norm[group], rounding, rcond[group]


def _general_fit(
    x: FloatArray,
    f: FloatArray,
    queries: FloatArray,
    h: FloatArray,
    fit: FitSettings,
    orders: tuple[int, ...],
    need_norm: bool,
    moment: bool,
    rg: WindowRanges,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """:func:`_fit_block` with every window fitted on its own, by the path ``moment`` says."""
    if not moment:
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


def nested_weights_1d(
    x: FloatArray,
    queries: FloatArray,
    h: float | FloatArray,
    window: str,
    degrees: tuple[int, ...],
) -> dict[int, WindowWeights | None]:
    """Order-0 weights of :func:`corrected_weights_1d` at several degrees on the same windows.

    In the Legendre basis the degree-``p`` Gram matrix ``G_p`` is the leading
    ``(p + 1)``-block of ``G_P`` for ``P > p``, and so is its Cholesky factor:
    ``L_p = (L_P)_{:p+1, :p+1}``.  One basis, Gram matrix and factor at the
    highest degree thus serve every lower one, each with its own solve and
    refinement step, as :func:`~sph3learn.local.basis.local_polynomial_weights`
    makes them.  A degree whose windows ``_prepare`` sizes differently, or with
    a row to widen or any singular row, is fitted on its own.

    Parameters
    ----------
    x : ndarray (n,)
        Sorted, distinct particle positions.
    queries : ndarray (Q,)
        Query positions.
    h : float or ndarray (Q,)
        Half-widths.
    window : str
        Window weight (no thinning, no counts).
    degrees : tuple of int
        Degrees wanted.

    Returns
    -------
    dict
        Degree to :class:`WindowWeights` (``weights`` of shape ``(Q, m, 1)``), or
        ``None`` where that degree's fit is singular even widened.
    """
    out: dict[int, WindowWeights | None] = {}

    def own(p: int) -> WindowWeights | None:
        try:
            return corrected_weights_1d(x, queries, h, FitSettings(p, window), (0,))
        except ValueError:
            return None

    top = max(degrees)
    try:
        hq, _ = _prepare(x, queries, h, top)
        same = [p for p in degrees if np.array_equal(_prepare(x, queries, h, p)[0], hq)]
    except ValueError:
        same = []
    if len(same) < 2:
        return {p: own(p) for p in degrees}
    fit = FitSettings(top, window)
    fr = _windows(x, queries, hq, fit)
    W = window_weight(np.abs(x[fr.index] - fr.centre[:, None]) / fr.scale[:, None], window)
    W = W * fr.valid
    xi = (x[fr.index] - fr.mid[:, None]) / fr.rad[:, None]
    phi = basis_matrix(xi[:, :, None], top)  # (Q, m, P + 1)
    wphi = phi * W[:, :, None]
    G = np.matmul(wphi.transpose(0, 2, 1), phi)
    diag = np.einsum("qii->qi", G).copy()
    scale = 1.0 / np.sqrt(np.where(diag > 0, diag, np.inf))
    G *= scale[:, :, None] * scale[:, None, :]
    L, rcond_top = batched_cholesky(G)
    # the pivots d_j = G_jj - sum_{k<j} L_jk^2, as batched_cholesky forms them
    lower = np.tril(L, -1)
    piv = np.einsum("qjj->qj", G) - np.einsum("qjk,qjk->qj", lower, lower)
    D = basis_derivatives(((queries - fr.mid) / fr.rad)[:, None], top, np.zeros((1, 1), np.intp))
    support = np.count_nonzero(W > 0, axis=1)
    for p in degrees:
        if p not in same:
            out[p] = own(p)
            continue
        nb = p + 1
        Lp, sp, Dp = L[:, :nb, :nb], scale[:, :nb, None], D[:, :nb]
        wp, php = wphi[:, :, :nb], phi[:, :, :nb]
        Z = cholesky_solve(Lp, Dp * sp) * sp
        weights = np.matmul(wp, Z)
        residual = Dp - np.matmul(php.transpose(0, 2, 1), weights)
        weights += np.matmul(wp, cholesky_solve(Lp, residual * sp) * sp)
        pv = piv[:, :nb]
        big, small = pv.max(axis=1), pv.min(axis=1)
        rcond = np.where((small > 0) & (big > 0), small / np.where(big > 0, big, 1.0), 0.0)
        rcond = np.where(np.all(diag[:, :nb] > 0, axis=1), rcond, 0.0)
        rcond = np.where(_usable(fr, support, p), rcond, 0.0)
        if np.any(rcond_top == 0.0) or np.any(rcond < RCOND_MIN):  # to widen: on its own
            out[p] = own(p)
            continue
        out[p] = WindowWeights(fr.index, weights, hq, rcond)
    return out


def corrected_1d(
    x: FloatArray,
    f: FloatArray,
    queries: FloatArray,
    h: float | FloatArray,
    fit: FitSettings | int,
    orders: tuple[int, ...] = (3,),
    need_norm: bool = True,
    share_grid: bool = False,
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
    share_grid : bool
        Queries at interior nodes of a uniform grid whose windows have one shape
        (same ``h``, same offsets) share one filter, from the fit at one of them:
        equal to their own fits to rounding, not bit for bit (for noisy data,
        where that rounding lies far below the noise).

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
            out = _fit_block(x, f, queries[sel], hq[sel], fit, orders, need_norm, share_grid)
            values[sel], norm[sel], rounding[sel], rcond_all[sel] = out
        return rcond_all[todo]

    rcond = widen_until_solvable(hq, cap, run, _singular(x, queries, fit.degree))
    return LocalEstimate(values, norm, rounding, hq, rcond)
