"""The corrected scheme on scattered particles in d dimensions (KD-tree neighbours).

For a query ``x`` the neighbourhood is its ``K`` nearest particles (one
vectorised ``scipy.spatial.cKDTree.query`` for a whole chunk of queries, no
Python lists), with ``r_K`` the distance to the farthest.  The local fit of
:mod:`sph3learn.schemes.corrected` uses window weights ``W(|x_j - x| /
(TAPER r_K))``, which keep the farthest neighbour's weight positive, and the
tensor Legendre basis of total degree ``p`` in scaled coordinates that map
the neighbours' bounding box onto ``[-1, 1]^d`` (measured at the hull of 2e4
points in 3-D: centring on the query instead loses 5 more digits).  Near the
hull the nearest neighbours lie on one side: the neighbourhood is one-sided by
construction.  Any mixed partial ``d^alpha f`` comes from the same solve.

A neighbourhood whose Gram matrix is singular (``rcond < RCOND_MIN``, e.g.
all neighbours on a line in 2-D) is retried with ``K`` multiplied by
:data:`WIDEN_FACTOR`; if even all particles do not suffice, a ``ValueError``
names the query.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from math import comb

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from ..kernels import window_weight
from .basis import RCOND_MIN, local_polynomial_weights, multi_indices
from .neighbourhoods import DEFAULT_BLOCK, chunks

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

TAPER = 1.5
WIDEN_FACTOR = 1.5


def basis_size(dim: int, degree: int) -> int:
    """Number of polynomials of total degree ``<= p`` in ``d`` variables: ``C(p+d, d)``."""
    return comb(degree + dim, dim)


def default_neighbours(dim: int, degree: int) -> int:
    """Neighbours per query: twice the basis size plus ``2 d`` (a mildly overdetermined fit)."""
    return 2 * basis_size(dim, degree) + 2 * dim


def third_order_indices(dim: int) -> IntArray:
    """All multi-indices with ``|alpha| = 3``, in the order of :func:`multi_indices`.

    Examples
    --------
    >>> third_order_indices(2).tolist()
    [[3, 0], [2, 1], [1, 2], [0, 3]]
    """
    rows = multi_indices(dim, 3)
    return rows[rows.sum(axis=1) == 3]


@dataclass(frozen=True)
class LocalEstimateND:
    """Estimates ``(Q, T, k)``, weight norms ``(Q, T)``, neighbour counts and ``rcond``."""

    values: FloatArray
    weight_norm: FloatArray
    neighbours: IntArray
    rcond: FloatArray


def knn_weights(
    tree: cKDTree,
    x: FloatArray,
    queries: FloatArray,
    k: int,
    degree: int,
    orders: IntArray,
    window: str,
    radius: FloatArray | None = None,
) -> tuple[IntArray, FloatArray, FloatArray]:
    """Neighbour indices ``(Q, K)``, x-unit weights ``(Q, K, T)`` and ``rcond``.

    Without ``radius`` the neighbourhood is the ``k`` nearest particles and
    ``r`` is the distance to the farthest; with ``radius`` (shape ``(Q,)``) it
    is those of the ``k`` nearest within ``radius`` (the caller makes ``k``
    large enough), ``r = radius``, and the others get weight 0.  Weights are
    ``W(|x_j - x| / (TAPER r))``.
    """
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
    W = np.where(inside, window_weight(dist / (TAPER * reach[:, None]), window), 0.0)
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
    lw = local_polynomial_weights(xi, W, xi0, degree, orders)
    per_x = np.prod(half[:, None, :] ** -orders[None, :, :].astype(float), axis=2)  # (Q, T)
    return index, lw.weights * per_x[:, None, :], lw.rcond


def corrected_nd(
    tree: cKDTree,
    x: FloatArray,
    f: FloatArray,
    queries: FloatArray,
    degree: int,
    orders: IntArray,
    neighbours: int | None = None,
    window: str = "triweight",
    block: int = DEFAULT_BLOCK,
    radius: float | None = None,
) -> LocalEstimateND:
    """Moment-corrected partial derivatives at scattered d-dimensional queries.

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
    degree : int
        Total degree ``p`` of the local polynomial.
    orders : ndarray (T, d) of int
        Multi-indices ``alpha`` of the partials ``d^alpha f`` to return.
    neighbours : int, optional
        ``K`` (default :func:`default_neighbours`).
    window : str
        Window weight.
    block : int
        Bound on (query, neighbour) pairs per chunk.
    radius : float, optional
        A fixed neighbourhood radius ``h`` instead of ``K`` nearest: every
        particle within ``h`` of the query, weighted ``W(|x_j - x| / (TAPER h))``.
        A query with too few particles in its ball, or a singular fit, is
        retried with ``h`` multiplied by :data:`WIDEN_FACTOR`.

    Returns
    -------
    LocalEstimateND
        ``neighbours`` holds the number of particles each fit used.

    Raises
    ------
    ValueError
        With too few particles, or a neighbourhood singular even with all of them.
    """
    n, dim = x.shape
    nb = basis_size(dim, degree)
    if n < nb:
        raise ValueError(
            f"too few particles: a degree-{degree} fit in {dim} dimensions needs at least "
            f"{nb} distinct points, got {n}"
        )
    if radius is not None:
        return _corrected_radius(tree, x, f, queries, degree, orders, radius, window, block)
    K = min(n, neighbours or default_neighbours(dim, degree))
    Q, T = len(queries), len(orders)
    values = np.empty((Q, T, f.shape[1]))
    norm = np.empty((Q, T))

    def store(sel: IntArray, index: IntArray, w: FloatArray) -> None:
        values[sel] = np.einsum("qmt,qmk->qtk", w, f[index])
        norm[sel] = np.sqrt(np.einsum("qmt,qmt->qt", w, w))

    used, rcond = knn_fits(tree, x, queries, K, degree, orders, window, block, f.shape[1], store)
    return LocalEstimateND(values, norm, used, rcond)


def knn_fits(
    tree: cKDTree,
    x: FloatArray,
    points: FloatArray,
    k: int,
    degree: int,
    orders: IntArray,
    window: str,
    block: int,
    columns: int,
    store: Callable[[IntArray, IntArray, FloatArray], None],
    label: str = "query",
) -> tuple[IntArray, FloatArray]:
    """:func:`knn_weights` over ``points`` in chunks, widening ``K`` where a fit is singular.

    ``store(sel, index, weights)`` receives each chunk; a point whose fit has
    ``rcond < RCOND_MIN`` is refitted with ``K`` times :data:`WIDEN_FACTOR`
    until it is solvable or uses all particles, then a ``ValueError`` names it.
    Returns the ``K`` used and the ``rcond`` of each point.
    """
    n, dim = x.shape
    nb = basis_size(dim, degree)
    rcond = np.zeros(len(points))
    used = np.full(len(points), min(n, k))
    todo = np.arange(len(points))
    while len(todo):
        k_now = int(used[todo[0]])
        for part in chunks(len(todo), k_now * (nb + len(orders) + columns), block):
            sel = todo[part]
            index, w, rcond[sel] = knn_weights(tree, x, points[sel], k_now, degree, orders, window)
            store(sel, index, w)
        bad = todo[rcond[todo] < RCOND_MIN]
        if len(bad) and k_now >= n:
            q = int(bad[0])
            raise ValueError(
                f"the degree-{degree} local fit at {label} {q} ({points[q].tolist()}) is singular "
                f"even with all {n} particles (rcond={rcond[q]:.1e}); the points may be "
                "degenerate (e.g. on a line); use a lower degree"
            )
        used[bad] = min(n, int(np.ceil(k_now * WIDEN_FACTOR)))
        todo = bad
    return used, rcond


def _corrected_radius(
    tree: cKDTree,
    x: FloatArray,
    f: FloatArray,
    queries: FloatArray,
    degree: int,
    orders: IntArray,
    radius: float,
    window: str,
    block: int,
) -> LocalEstimateND:
    """:func:`corrected_nd` with a fixed radius: vectorised ball counts, then kNN.

    The ball counts come from ``cKDTree.query_ball_point(..., return_length=True)``
    (no neighbour lists); queries are bucketed by count so each chunk asks
    the tree for about as many neighbours as its balls hold.
    """
    n, dim = x.shape
    nb = basis_size(dim, degree)
    Q, T = len(queries), len(orders)
    values = np.empty((Q, T, f.shape[1]))
    norm = np.empty((Q, T))
    rcond = np.zeros(Q)
    counts = np.zeros(Q, dtype=np.intp)
    reach = np.full(Q, float(radius))
    diameter = float(np.linalg.norm(x.max(axis=0) - x.min(axis=0)))
    todo = np.arange(Q)
    while len(todo):
        counts[todo] = tree.query_ball_point(queries[todo], reach[todo], return_length=True)
        ok = counts[todo] >= nb
        bucket = np.ceil(np.log(np.maximum(counts[todo], 1)) / np.log(WIDEN_FACTOR))
        for b in np.unique(bucket[ok]):
            group = todo[ok & (bucket == b)]
            k = int(min(n, counts[group].max()))
            for part in chunks(len(group), k * (nb + T + f.shape[1]), block):
                sel = group[part]
                index, w, rcond[sel] = knn_weights(
                    tree, x, queries[sel], k, degree, orders, window, reach[sel]
                )
                values[sel] = np.einsum("qmt,qmk->qtk", w, f[index])
                norm[sel] = np.sqrt(np.einsum("qmt,qmt->qt", w, w))
        rcond[todo[~ok]] = 0.0
        bad = todo[rcond[todo] < RCOND_MIN]
        too_wide = bad[reach[bad] > diameter]
        if len(too_wide):
            q = int(too_wide[0])
            raise ValueError(
                f"the degree-{degree} local fit at query {q} ({queries[q].tolist()}) is singular "
                f"even with a radius ({reach[q]:.3g}) wider than the data (rcond={rcond[q]:.1e}); "
                "the points may be degenerate (e.g. on a line); use a lower degree"
            )
        reach[bad] *= WIDEN_FACTOR
        todo = bad
    return LocalEstimateND(values, norm, counts, rcond)
