"""The corrected fit on scattered particles in d dimensions (KD-tree neighbours).

For a query ``x`` the neighbourhood is its ``K`` nearest particles (one
vectorised ``scipy.spatial.cKDTree.query`` for a whole chunk of queries, no
Python lists), with ``r_K`` the distance to the farthest, or every particle
within a fixed radius ``h`` (a ball).  The local fit of
:mod:`sph3learn.local.basis` uses window weights ``W(|x_j - x| / (TAPER r))``,
which keep the farthest neighbour's weight positive, and the tensor Legendre
basis of total degree ``p`` in scaled coordinates that map the neighbours'
bounding box onto ``[-1, 1]^d`` (centring on the query instead loses digits at
the hull).  Near the hull the nearest neighbours lie on one side: the
neighbourhood is one-sided by construction.  Any mixed partial ``d^alpha f``
comes from the same solve.  Merged duplicates weigh by their counts, as in 1-D.

A neighbourhood whose Gram matrix is singular (``rcond < RCOND_MIN``, e.g.
all neighbours on a line in 2-D) is widened by
:func:`sph3learn.local.windows.widen_until_solvable`; if even all particles do
not suffice, a ``ValueError`` names the query.
"""

from __future__ import annotations

from collections.abc import Callable
from math import comb

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from ..kernels import window_weight
from .basis import local_polynomial_weights, multi_indices
from .estimate import FitSettings, LocalEstimate
from .windows import TAPER, WIDEN_FACTOR, chunks, widen_until_solvable

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


def basis_size(dim: int, degree: int) -> int:
    """Number of polynomials of total degree ``<= p`` in ``d`` variables: ``C(p+d, d)``.

    Parameters
    ----------
    dim : int
        Dimension ``d``.
    degree : int
        Total degree ``p``.

    Returns
    -------
    int
    """
    return comb(degree + dim, dim)


def default_neighbours(dim: int, degree: int) -> int:
    """Neighbours per query: twice the basis size plus ``2 d`` (a mildly overdetermined fit).

    Parameters
    ----------
    dim : int
        Dimension ``d``.
    degree : int
        Total degree ``p``.

    Returns
    -------
    int
    """
    return 2 * basis_size(dim, degree) + 2 * dim


def third_order_indices(dim: int) -> IntArray:
    """All multi-indices with ``|alpha| = 3``, in the order of :func:`multi_indices`.

    Parameters
    ----------
    dim : int
        Dimension ``d``.

    Returns
    -------
    ndarray (C(d + 2, 3), d) of int

    Examples
    --------
    >>> third_order_indices(2).tolist()
    [[3, 0], [2, 1], [1, 2], [0, 3]]
    """
    rows = multi_indices(dim, 3)
    return rows[rows.sum(axis=1) == 3]


def knn_weights(
    tree: cKDTree,
    x: FloatArray,
    queries: FloatArray,
    k: int,
    fit: FitSettings | int,
    orders: IntArray,
    radius: FloatArray | None = None,
) -> tuple[IntArray, FloatArray, FloatArray]:
    """Neighbour indices ``(Q, K)``, x-unit weights ``(Q, K, T)`` and ``rcond``.

    Without ``radius`` the neighbourhood is the ``k`` nearest particles and
    ``r`` is the distance to the farthest; with ``radius`` (shape ``(Q,)``) it
    is those of the ``k`` nearest within ``radius`` (the caller makes ``k``
    large enough), ``r = radius``, and the others get weight 0.  Weights are
    ``W(|x_j - x| / (TAPER r))``, times the particles' counts.

    Parameters
    ----------
    tree : cKDTree
        Tree over ``x``.
    x : ndarray (n, d)
        Distinct positions.
    queries : ndarray (Q, d)
        Fit positions.
    k : int
        Neighbours asked of the tree.
    fit : FitSettings or int
        Fit settings, or the degree.
    orders : ndarray (T, d) of int
        Derivative multi-indices.
    radius : ndarray (Q,), optional
        Ball radius per query.

    Returns
    -------
    index : ndarray (Q, k) of int
        Neighbour indices.
    weights : ndarray (Q, k, T)
        x-unit weights.
    rcond : ndarray (Q,)
        Pivot ratio of each Gram matrix.
    """
    fit = FitSettings.of(fit)
    dist, index = tree.query(queries, k=k)
    dist = dist.reshape(len(queries), k)
    index = index.reshape(len(queries), k)
    if radius is None:
        reach = dist[:, -1]
        inside = np.ones(dist.shape, dtype=bool)
    else:
        reach = np.asarray(radius, dtype=np.float64)
        inside = dist <= reach[:, None]
    reach = np.where(reach > 0, reach, 1.0)
    W = np.where(inside, window_weight(dist / (TAPER * reach[:, None]), fit.window), 0.0)
    if fit.counts is not None:
        W = W * fit.counts[index]
    # per-axis basis frame: the neighbours' bounding box mapped to [-1, 1]^d, so a
    # one-sided neighbourhood at the hull fills the Legendre box (conditioning)
    xn = x[index]
    lo = np.where(inside[:, :, None], xn, np.inf).min(axis=1)
    hi = np.where(inside[:, :, None], xn, -np.inf).max(axis=1)
    lo, hi = np.where(np.isfinite(lo), lo, queries), np.where(np.isfinite(hi), hi, queries)
    mid = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    half = np.where(half > 0, half, reach[:, None])
    xi = (xn - mid[:, None, :]) / half[:, None, :]
    xi0 = (queries - mid) / half
    lw = local_polynomial_weights(xi, W, xi0, fit.degree, orders)
    length = half if fit.unit is None else half / fit.unit
    per_x = np.prod(length[:, None, :] ** -orders[None, :, :].astype(float), axis=2)  # (Q, T)
    return index, lw.weights * per_x[:, None, :], lw.rcond


Store = Callable[[IntArray, IntArray, FloatArray], None]
"""``store(points, index, weights)``: receives each chunk of fitted weights."""


def _singular(
    points: FloatArray, degree: int, label: str, what: str
) -> Callable[[int, float], str]:
    def describe(q: int, rcond: float) -> str:
        return (
            f"the degree-{degree} local fit at {label} {q} ({points[q].tolist()}) is singular "
            f"even with {what} (rcond={rcond:.1e}); the points may be degenerate (e.g. on a "
            "line); use a lower degree"
        )

    return describe


def knn_fits(
    tree: cKDTree,
    x: FloatArray,
    points: FloatArray,
    k: int,
    fit: FitSettings,
    orders: IntArray,
    columns: int,
    store: Store,
    label: str = "query",
) -> tuple[FloatArray, FloatArray]:
    """:func:`knn_weights` over ``points`` in chunks, widening ``K`` where a fit is singular.

    Parameters
    ----------
    tree, x : cKDTree, ndarray (n, d)
        Tree and positions.
    points : ndarray (P, d)
        Fit positions.
    k : int
        Initial ``K``.
    fit : FitSettings
        Fit settings.
    orders : ndarray (T, d) of int
        Derivative multi-indices.
    columns : int
        Output columns (sizes the chunks).
    store : Store
        Receives each chunk's weights.
    label : str
        What a point is called in the error message.

    Returns
    -------
    used : ndarray (P,)
        ``K`` of each point's final fit.
    rcond : ndarray (P,)
        Its pivot ratio.

    Raises
    ------
    ValueError
        If a fit is singular even with all particles.
    """
    n, dim = x.shape
    nb = basis_size(dim, fit.degree)
    used = np.full(len(points), float(min(n, k)))

    def run(todo: IntArray) -> FloatArray:
        k_now = int(used[todo[0]])  # points widened together share K
        rcond = np.empty(len(todo))
        for part in chunks(len(todo), k_now * (nb + len(orders) + columns), fit.block):
            sel = todo[part]
            index, w, rcond[part] = knn_weights(tree, x, points[sel], k_now, fit, orders)
            store(sel, index, w)
        return rcond

    describe = _singular(points, fit.degree, label, f"all {n} particles")
    rcond = widen_until_solvable(used, float(n), run, describe, integer=True)
    return used, rcond


def ball_fits(
    tree: cKDTree,
    x: FloatArray,
    points: FloatArray,
    radius: float,
    fit: FitSettings,
    orders: IntArray,
    columns: int,
    store: Store,
) -> tuple[FloatArray, FloatArray]:
    """:func:`knn_weights` with every particle within ``radius``; singular balls widen.

    The ball counts come from ``cKDTree.query_ball_point(..., return_length=True)``
    (no neighbour lists); points are bucketed by count so each chunk asks the
    tree for about as many neighbours as its balls hold.

    Parameters
    ----------
    tree, x : cKDTree, ndarray (n, d)
        Tree and positions.
    points : ndarray (P, d)
        Fit positions.
    radius : float
        Initial ball radius.
    fit : FitSettings
        Fit settings.
    orders : ndarray (T, d) of int
        Derivative multi-indices.
    columns : int
        Output columns (sizes the chunks).
    store : Store
        Receives each chunk's weights.

    Returns
    -------
    reach : ndarray (P,)
        Radius of each point's final fit.
    rcond : ndarray (P,)
        Its pivot ratio.

    Raises
    ------
    ValueError
        If a ball is singular even as wide as the data.
    """
    n, dim = x.shape
    nb = basis_size(dim, fit.degree)
    reach = np.full(len(points), float(radius))
    diameter = float(np.linalg.norm(x.max(axis=0) - x.min(axis=0)))
    first = tree.query_ball_point(points, reach, return_length=True)
    few = np.flatnonzero(first < nb)
    fresh = [] if len(few) else [True]  # reach unchanged before the first pass
    if len(few):  # balls too small for the fit start at the smallest that holds nb particles
        dist, _ = tree.query(points[few], k=[min(nb, n)])
        reach[few] = np.minimum(np.maximum(reach[few], 1.01 * dist[:, 0]), diameter)

    def run(todo: IntArray) -> FloatArray:
        rcond = np.zeros(len(todo))
        if fresh:  # the first pass at the radius asked for: its counts are known
            fresh.clear()
            counts = first[todo]
        else:
            counts = tree.query_ball_point(points[todo], reach[todo], return_length=True)
        ok = counts >= nb
        bucket = np.ceil(np.log(np.maximum(counts, 1)) / np.log(WIDEN_FACTOR))
        for b in np.unique(bucket[ok]):
            group = np.flatnonzero(ok & (bucket == b))
            k = int(min(n, counts[group].max()))
            for part in chunks(len(group), k * (nb + len(orders) + columns), fit.block):
                local = group[part]
                sel = todo[local]
                index, w, rcond[local] = knn_weights(
                    tree, x, points[sel], k, fit, orders, reach[sel]
                )
                store(sel, index, w)
        return rcond

    describe = _singular(points, fit.degree, "query", "a radius as wide as the data")
    rcond = widen_until_solvable(reach, max(diameter, float(radius)), run, describe)
    return reach, rcond


def corrected_nd(
    tree: cKDTree,
    x: FloatArray,
    f: FloatArray,
    queries: FloatArray,
    fit: FitSettings | int,
    orders: IntArray,
    neighbours: int | None = None,
    radius: float | None = None,
) -> LocalEstimate:
    """Moment-corrected partial derivatives at scattered d-dimensional queries.

    The discrete moment conditions of eqs. (5)-(6) in ``d`` dimensions
    (:mod:`sph3learn.local.basis`).

    Parameters
    ----------
    tree : cKDTree
        Tree over ``x``.
    x : ndarray (n, d)
        Distinct particle positions.
    f : ndarray (n, k)
        Samples.
    queries : ndarray (Q, d)
        Query positions.
    fit : FitSettings or int
        Total degree ``p`` of the local polynomial, window, counts, block.
    orders : ndarray (T, d) of int
        Multi-indices ``alpha`` of the partials ``d^alpha f`` to return.
    neighbours : int, optional
        ``K`` (default :func:`default_neighbours`).
    radius : float, optional
        A fixed neighbourhood radius ``h`` instead of ``K`` nearest: every
        particle within ``h`` of the query, weighted ``W(|x_j - x| / (TAPER h))``.

    Returns
    -------
    LocalEstimate
        ``reach`` holds the ``K`` (or radius) each fit used.

    Raises
    ------
    ValueError
        With too few particles, or a neighbourhood singular even with all of them.
    """
    fit = FitSettings.of(fit)
    n, dim = x.shape
    nb = basis_size(dim, fit.degree)
    if n < nb:
        raise ValueError(
            f"too few particles: a degree-{fit.degree} fit in {dim} dimensions needs at least "
            f"{nb} distinct points, got {n}"
        )
    Q, T = len(queries), len(orders)
    values = np.empty((Q, T, f.shape[1]))
    norm = np.empty((Q, T))

    def store(sel: IntArray, index: IntArray, w: FloatArray) -> None:
        values[sel] = np.einsum("qmt,qmk->qtk", w, f[index])
        inv = 1.0 if fit.counts is None else 1.0 / fit.counts[index][:, :, None]
        norm[sel] = np.sqrt(np.einsum("qmt,qmt->qt", w, w * inv))

    if radius is not None:
        reach, rcond = ball_fits(tree, x, queries, radius, fit, orders, f.shape[1], store)
    else:
        K = min(n, neighbours or default_neighbours(dim, fit.degree))
        reach, rcond = knn_fits(tree, x, queries, K, fit, orders, f.shape[1], store)
    return LocalEstimate(values, norm, reach=reach, rcond=rcond)
