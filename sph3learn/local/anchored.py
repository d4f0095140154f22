"""Many queries from few local fits: the anchors' Taylor polynomials, blended (any d).

A local fit of degree ``p`` at a point ``a`` estimates the whole Taylor
polynomial of f there, ``D_beta f(a)`` for ``|beta| <= p``, not only f'''.  So
the fits are made only at the nodes ``a_c`` of a lattice over the data's
bounding box, spaced at most :data:`ANCHOR_SPACING` times the neighbourhood's
``scale`` ``s`` per axis (1-D: the half-width ``h``; N-D: the typical ``K``-th
neighbour distance), and a query ``x`` in the cell with corners ``a_c`` gets

.. math:: \\widehat{\\partial^\\alpha f}(x) = \\sum_c \\lambda_c(x)
    \\sum_{\\beta \\ge \\alpha} D_\\beta f(a_c)\\, \\frac{(x - a_c)^{\\beta - \\alpha}}
    {(\\beta - \\alpha)!},

with multilinear weights ``lambda_c`` (in 1-D ``1 - lambda`` and ``lambda``
of the two neighbouring anchors): a partition of unity, continuous in ``x``,
and exact for every polynomial of degree ``<= p`` (each corner's Taylor
polynomial is).  The Taylor steps are taken in scaled coordinates
``u = (x - a_c)/s`` with coefficients ``E_beta = s^|beta| D_beta``.  The lattice
depends on ``s`` and the data only, so predictions do not depend on which
other points are predicted with them, and within ``h`` of a 1-D end every
anchor has the same clipped window, so the blend *is* the centred estimate.

The cost is one fit per needed anchor plus ``O(R)`` per query; the
neighbourhood decides whether that pays (``Neighbourhood.anchors_pay``), and
otherwise every query is fitted where it is.

Standard errors: with ``M_c`` the Gram matrix of anchor ``c``'s weight vectors
(one per Taylor order), ``||w_c(x)|| = sqrt(t^T M_c t)`` exactly, with ``t``
the Taylor factors, and the blend is bounded by the triangle inequality,
``||w(x)|| <= sum_c lambda_c ||w_c(x)||`` (the corners' weights nearly
coincide, so the bound is tight).  :func:`anchored_weights` returns the same
linear map as two sparse factors: the blend ``C`` and the anchors' weights ``A``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from math import factorial

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from .basis import multi_indices
from .estimate import LocalEstimate
from .neighbourhoods import Neighbourhood
from .windows import QUERY_BLOCK

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

MAX_CELLS = 2**31
"""Cells per axis at most (beyond, anchoring never pays and the count must not overflow)."""

ANCHOR_SPACING = 0.1
"""Anchor spacing over the neighbourhood's scale: denser lattices cost more fits,
sparser ones lose accuracy to the Taylor steps (measured: docs/measurements.md)."""


@dataclass(frozen=True)
class Lattice:
    """Nodes ``lower + i * step`` (``0 <= i <= count`` per axis); the last at ``upper``.

    Parameters
    ----------
    lower, upper : ndarray (d,)
        The box.
    step : ndarray (d,)
        Spacing per axis.
    count : ndarray (d,) of int
        Cells per axis.
    """

    lower: FloatArray
    upper: FloatArray
    step: FloatArray
    count: IntArray

    @classmethod
    def for_box(cls, lower: FloatArray, upper: FloatArray, scale: float) -> Lattice:
        """The lattice with spacing at most ``ANCHOR_SPACING * scale`` per axis.

        Parameters
        ----------
        lower, upper : ndarray (d,)
            The data's bounding box.
        scale : float
            The neighbourhood's scale ``s``.

        Returns
        -------
        Lattice

        Examples
        --------
        >>> Lattice.for_box(np.array([0.0]), np.array([1.0]), 0.5).step
        array([0.05])
        """
        lower, upper = np.asarray(lower, float), np.asarray(upper, float)
        span = upper - lower
        cells = np.ceil(span / (ANCHOR_SPACING * scale) - 1e-9)
        # a scale far below the span (a tiny h) would overflow the count: no lattice that
        # fine can pay, so it is capped where anchors_pay says no
        count = np.clip(cells, 1, MAX_CELLS).astype(np.intp)
        step = np.where(span > 0, span / count, 1.0)
        return cls(lower, upper, step, count)

    @property
    def nodes(self) -> int:
        """Total number of lattice nodes."""
        return int(min(np.prod((self.count + 1).astype(np.float64)), 2.0**62))

    def cells(self, queries: FloatArray) -> tuple[IntArray, FloatArray]:
        """Each query's lower cell corner (per axis) and its position ``t`` in ``[0, 1]^d``.

        Parameters
        ----------
        queries : ndarray (Q, d)
            Positions (clipped to the box).

        Returns
        -------
        corner : ndarray (Q, d) of int
        t : ndarray (Q, d)
        """
        pos = np.clip((queries - self.lower) / self.step, 0.0, self.count)
        corner = np.minimum(pos.astype(np.intp), self.count - 1)
        return corner, pos - corner

    def flat(self, corner: IntArray) -> IntArray:
        """Linear node index of per-axis indices ``corner`` (last axis).

        Parameters
        ----------
        corner : ndarray (Q, d) of int
            Per-axis node indices.

        Returns
        -------
        ndarray (Q,) of int
        """
        return np.ravel_multi_index(tuple(corner.T), tuple(self.count + 1))

    def position(self, flat: IntArray) -> FloatArray:
        """Coordinates of linear node indices (the last node of each axis exactly at ``upper``).

        Parameters
        ----------
        flat : ndarray (A,) of int
            Linear node indices.

        Returns
        -------
        ndarray (A, d)
        """
        idx = np.stack(np.unravel_index(flat, tuple(self.count + 1)), axis=1)
        return np.where(idx == self.count, self.upper, self.lower + idx * self.step)

    def corners(self, queries: FloatArray) -> list[tuple[IntArray, FloatArray]]:
        """Per cell corner: each query's node and multilinear weight ``lambda_c``.

        Parameters
        ----------
        queries : ndarray (Q, d)
            Positions.

        Returns
        -------
        list of (ndarray (Q,) of int, ndarray (Q,))
            One ``(node, lambda_c)`` pair per corner, ``2^d`` in all.
        """
        corner, t = self.cells(queries)
        dim = queries.shape[1]
        offsets = np.array(np.meshgrid(*[[0, 1]] * dim, indexing="ij")).reshape(dim, -1).T
        return [
            (self.flat(corner + o), np.prod(np.where(o == 1, t, 1.0 - t), axis=1)) for o in offsets
        ]


def needed_nodes(lattice: Lattice, queries: FloatArray) -> IntArray:
    """Sorted nodes that some query weights positively, built block by block from the queries.

    Parameters
    ----------
    lattice : Lattice
        The anchor lattice.
    queries : ndarray (Q, d)
        Positions.

    Returns
    -------
    ndarray of int
        Sorted linear node indices.
    """
    parts = []
    for start in range(0, len(queries), QUERY_BLOCK):
        corners = lattice.corners(queries[start : start + QUERY_BLOCK])
        parts.append(np.unique(np.concatenate([node[lam > 0] for node, lam in corners])))
    return np.unique(np.concatenate(parts)) if parts else np.zeros(0, dtype=np.intp)


def taylor_indices(degree: int, orders: IntArray) -> IntArray:
    """Multi-indices ``beta`` with ``|beta| <= p`` and ``beta >= alpha`` for some ``alpha``.

    Parameters
    ----------
    degree : int
        Total degree ``p``.
    orders : ndarray (T, d) of int
        The requested ``alpha``.

    Returns
    -------
    ndarray (R, d) of int
        The Taylor coefficients an anchor must supply.

    Examples
    --------
    >>> taylor_indices(4, np.array([[3, 0]])).tolist()
    [[3, 0], [4, 0], [3, 1]]
    """
    rows = multi_indices(orders.shape[1], degree)
    keep = np.any(np.all(rows[:, None, :] >= orders[None, :, :], axis=2), axis=1)
    return rows[keep]


def taylor_factors(u: FloatArray, taylor: IntArray, orders: IntArray) -> FloatArray:
    """``c[q, t, r] = u^(beta_r - alpha_t) / (beta_r - alpha_t)!`` (0 unless ``beta_r >= alpha_t``).

    Parameters
    ----------
    u : ndarray (Q, d)
        Scaled Taylor steps ``(x - a_c)/s``.
    taylor : ndarray (R, d) of int
        The ``beta`` (:func:`taylor_indices`).
    orders : ndarray (T, d) of int
        The ``alpha``.

    Returns
    -------
    ndarray (Q, T, R)

    Examples
    --------
    >>> taylor_factors(np.array([[0.5, 2.0]]), np.array([[3, 0], [3, 1]]), np.array([[3, 0]]))
    array([[[1., 2.]]])
    """
    out = np.zeros((len(u), len(orders), len(taylor)))
    top = int(taylor.max()) if len(taylor) else 0
    # per-axis power tables by repeated products: pow() per (t, r) pair dominated
    # the anchored evaluation's time
    powers = np.empty((top + 1,) + u.shape)
    powers[0] = 1.0
    for k in range(1, top + 1):
        np.multiply(powers[k - 1], u, out=powers[k])
    axes = np.arange(u.shape[1])
    for t, alpha in enumerate(orders):
        for r, beta in enumerate(taylor):
            gap = beta - alpha
            if np.all(gap >= 0):
                fact = float(np.prod([factorial(int(g)) for g in gap]))
                column = powers[gap[0], :, 0].copy()
                for a in axes[1:]:
                    if gap[a]:
                        column *= powers[gap[a], :, a]
                out[:, t, r] = column / fact
    return out


def in_scale(nb: Neighbourhood, unit: float) -> Neighbourhood:
    """``nb`` with weights in units of ``unit`` (``FitSettings.unit``): no ``unit^-p`` formed.

    Parameters
    ----------
    nb : Neighbourhood
        A neighbourhood (a frozen dataclass with a ``fit`` field).
    unit : float
        The length of the scaled coordinates.

    Returns
    -------
    Neighbourhood
        The same neighbourhood, fitting in units of ``unit``.
    """
    return replace(nb, fit=replace(nb.fit, unit=unit))  # type: ignore[type-var]


def anchored_estimate(
    nb: Neighbourhood, f: FloatArray, queries: FloatArray, orders: IntArray, need_norm: bool
) -> LocalEstimate:
    """Derivatives ``d^alpha f`` at ``queries (Q, d)`` from anchored fits (or direct ones).

    Parameters
    ----------
    nb : Neighbourhood
        The neighbourhood (and fit settings) of every fit.
    f : ndarray (n, k)
        Samples.
    queries : ndarray (Q, d)
        Query positions inside the data's bounding box.
    orders : ndarray (T, d) of int
        Multi-indices, each of total degree ``<= p``.
    need_norm : bool
        Also return the (bounded) weight norms.

    Returns
    -------
    LocalEstimate
        ``values (Q, T, k)``, ``weight_norm (Q, T)`` or ``None``.
    """
    lattice = Lattice.for_box(nb.lower, nb.upper, nb.scale)
    if not nb.anchors_pay(lattice.nodes):
        est = nb.estimate(f, queries, orders, need_norm)
        return LocalEstimate(est.values, est.weight_norm if need_norm else None, reach=est.reach)
    s = nb.scale
    needed = needed_nodes(lattice, queries)
    anchors = lattice.position(needed)
    taylor = taylor_indices(nb.fit.degree, orders)
    R, k = len(taylor), f.shape[1]
    E = np.empty((len(anchors), R, k))
    M = np.empty((len(anchors), R, R)) if need_norm else None
    counts = nb.fit.counts

    def store(rows: IntArray, index: IntArray, w: FloatArray) -> None:
        E[rows] = np.einsum("amr,amk->ark", w, f[index])
        if M is not None:
            inv = 1.0 if counts is None else 1.0 / counts[index][:, :, None]
            M[rows] = np.einsum("amr,ams->ars", w, w * inv)

    in_scale(nb, s).fit_weights(anchors, taylor, k, store)  # weights of s^|beta| D_beta
    Q, T = len(queries), len(orders)
    values = np.zeros((Q, T, k))
    norm = np.zeros((Q, T)) if need_norm else None
    for start in range(0, Q, QUERY_BLOCK):  # bounded (q, T, R) temporaries
        block = queries[start : start + QUERY_BLOCK]
        for node, lam in lattice.corners(block):
            keep = np.flatnonzero(lam > 0)
            a = np.searchsorted(needed, node[keep])
            c = taylor_factors((block[keep] - anchors[a]) / s, taylor, orders)  # (q, T, R)
            rows = keep + start
            w = lam[keep]
            values[rows] += w[:, None, None] * np.einsum("qtr,qrk->qtk", c, E[a])
            if norm is not None and M is not None:
                quad = np.einsum("qtr,qrs,qts->qt", c, M[a], c)
                norm[rows] += w[:, None] * np.sqrt(np.maximum(quad, 0.0))
    unscale = s ** -orders.sum(axis=1).astype(np.float64)
    values *= unscale[None, :, None]
    if norm is not None:
        norm *= unscale[None, :]
    return LocalEstimate(values, norm)


def _weights_matrix(
    nb: Neighbourhood, points: FloatArray, orders: IntArray, n: int
) -> sparse.csr_array:
    """The fits' weights at ``points`` as a sparse ``(P * T, n)`` matrix, row ``p * T + t``."""
    parts: list[tuple[IntArray, IntArray, FloatArray]] = []
    owner = np.full(len(points), -1)

    def store(rows: IntArray, index: IntArray, w: FloatArray) -> None:
        owner[rows] = len(parts)  # a widened refit replaces the earlier one
        parts.append((rows, index, w))

    nb.fit_weights(points, orders, 1, store)
    T = len(orders)
    data, rows_out, cols = [], [], []
    for i, (rows, index, w) in enumerate(parts):
        live = owner[rows] == i
        r, idx, ww = rows[live], index[live], w[live]  # (P', m), (P', m, T)
        data.append(ww.transpose(0, 2, 1).ravel())
        rows_out.append(np.repeat((r[:, None] * T + np.arange(T)[None, :]).ravel(), idx.shape[1]))
        cols.append(np.repeat(idx, T, axis=0).ravel())
    shape = (len(points) * T, n)
    out = sparse.csr_array(
        (np.concatenate(data), (np.concatenate(rows_out), np.concatenate(cols))), shape
    )
    out.eliminate_zeros()
    return out


def direct_weights(
    nb: Neighbourhood, queries: FloatArray, order: IntArray, n: int
) -> sparse.csr_array:
    """The linear map of one fit at each query (``nb.estimate``), one order: ``W (Q, n)``.

    Parameters
    ----------
    nb : Neighbourhood
        The neighbourhood (and fit settings) of every fit.
    queries : ndarray (Q, d)
        Positions inside the data's bounding box.
    order : ndarray (d,) of int
        The one multi-index ``alpha``.
    n : int
        Number of particles (columns).

    Returns
    -------
    scipy.sparse.csr_array
    """
    return _weights_matrix(nb, queries, order.reshape(1, -1), n)


def anchored_weights(
    nb: Neighbourhood, queries: FloatArray, order: IntArray, n: int
) -> tuple[sparse.csr_array, ...]:
    """The linear map of :func:`anchored_estimate` for one order, as sparse factors.

    Returns ``(C, A)`` with ``C (Q, N_a R)`` each query's blend of Taylor factors
    (at most ``2^d R`` non-zeros per row) and ``A (N_a R, n)`` the weight vectors
    of the ``N_a`` anchors, so ``C @ (A @ f)`` is the estimate in the order
    :func:`anchored_estimate` computes it; or ``(W,)`` where each query is
    fitted where it is.

    Parameters
    ----------
    nb : Neighbourhood
        The neighbourhood (and fit settings) of every fit.
    queries : ndarray (Q, d)
        Positions inside the data's bounding box.
    order : ndarray (d,) of int
        The one multi-index ``alpha``.
    n : int
        Number of particles (columns).

    Returns
    -------
    tuple of scipy.sparse.csr_array
        ``(C, A)`` or ``(W,)``.
    """
    orders = order.reshape(1, -1)
    lattice = Lattice.for_box(nb.lower, nb.upper, nb.scale)
    if not nb.anchors_pay(lattice.nodes):
        return (_weights_matrix(nb, queries, orders, n),)
    s = nb.scale
    needed = needed_nodes(lattice, queries)
    anchors = lattice.position(needed)
    taylor = taylor_indices(nb.fit.degree, orders)
    R = len(taylor)
    A = _weights_matrix(in_scale(nb, s), anchors, taylor, n)  # rows: s^|beta| D_beta
    data, rows_c, cols_c = [], [], []
    for node, lam in lattice.corners(queries):
        keep = np.flatnonzero(lam > 0)
        a = np.searchsorted(needed, node[keep])
        c = taylor_factors((queries[keep] - anchors[a]) / s, taylor, orders)[:, 0, :]
        data.append((c * lam[keep, None]).ravel() / s ** int(order.sum()))
        rows_c.append(np.repeat(keep, R))
        cols_c.append((a[:, None] * R + np.arange(R)[None, :]).ravel())
    C = sparse.csr_array(
        (np.concatenate(data), (np.concatenate(rows_c), np.concatenate(cols_c))),
        (len(queries), len(anchors) * R),
    )
    return C, A
