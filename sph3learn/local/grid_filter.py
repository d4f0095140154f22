"""A fitted setting on a uniform grid: one filter per order, and the blend between nodes.

On nodes ``x_i = x_0 + i dx`` at one half-width ``h``, every window that lies
inside the data holds the same relative positions ``(x_j - x_i)/h``, so the
local fit of degree ``p`` has the same weights at every interior node: its
estimate of ``f^(beta)`` there is the correlation of ``f`` with one filter
``w^(beta)`` (the Savitzky-Golay view of a local polynomial fit),

.. math:: D_\\beta f(x_i) = \\sum_m w^{(\\beta)}_m f_{i + low + m},
    \\qquad \\beta = 0, \\dots, p.

:func:`grid_filter` takes the filters once per fitted setting from the general
engine, fitted on the ideal grid's scaled offsets ``m dx / h``: a
:class:`GridFilter` is a property of the grid and ``h``, so an estimate never
depends on the other queries, and a translated grid (whose stored positions
round differently) gets the same filter.  A node is served only where its own
samples lie on ``x_0 + i dx`` to :data:`UNIFORM_RTOL` and the rounding of their
magnitude; there the filter is its local fit to that rounding.  The
window is symmetric about its node and so is its weight, so ``w^(beta)`` has
the parity of ``beta``; imposing it (``(w_m + (-1)^beta w_{-m}) / 2``) removes
the rounding component of the solve that would meet the even part of ``f``,
the part that dominates the rounding of an odd-order estimate.

A query between two served nodes ``a_0 = x_k`` and ``a_1 = x_{k+1}`` takes the
blend of their Taylor polynomials (the anchored evaluation of
:mod:`sph3learn.local.anchored`, with the grid's own nodes as anchors),

.. math:: \\widehat{f^{(\\alpha)}}(x) = \\sum_{c=0}^{1} \\lambda_c
    \\sum_{\\beta=\\alpha}^{p} D_\\beta f(a_c) \\frac{(x - a_c)^{\\beta-\\alpha}}
    {(\\beta - \\alpha)!}, \\quad \\lambda_1 = \\frac{x - a_0}{dx} = 1 - \\lambda_0,

exact for polynomials of degree ``<= p`` and continuous in ``x``; its Taylor
steps are at most ``dx``, so its error beyond the nodes' own is of relative
order ``dx/h``.  :meth:`GridFilter.matrix` gives the same numbers as sparse
weight rows.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import factorial

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from ..kernels import window_weight
from .estimate import FitSettings, LocalEstimate
from .window1d import corrected_weights_1d, min_particles
from .windows import TAPER

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

EPS = np.finfo(np.float64).eps

UNIFORM_RTOL = 1e-13
"""Largest deviation from ``x_0 + i dx``, per ``dx``, of a window the filter may serve."""

SPARSE_NODES = 8
"""Nodes are correlated over the span they read while it is at most this many times
their number; sparser nodes are gathered one window at a time."""

MAX_FILTER_TAPS = 512
"""Widest window of exact data served by the filter rather than thinned: one tap of a
correlation costs about a five-hundredth of a thinned fit per node (measured on 1e5
grid nodes: 6350 taps 4.3 s, thinned to 24 particles 0.36 s)."""

GATHER_BLOCK = 1 << 20
"""Samples gathered at once when sparse nodes are filtered one by one."""


@dataclass(frozen=True)
class GridFilter:
    """The filters ``w^(beta)``, ``beta = 0..p``, of every interior node ``first..last``.

    Attributes
    ----------
    first, last : int
        The interior nodes served (their windows lie inside the data).
    low : int
        Offset of the filters' first tap: node ``i`` reads ``f[i + low + m]``.
    taps : ndarray (W, p + 1)
        Column ``beta`` is the filter of ``h^beta f^(beta)`` (scaled units, so
        that high orders at small scales neither overflow nor underflow).
    h : float
        Half-width.
    x0, dx : float
        The grid ``x0 + i dx``.
    """

    first: int
    last: int
    low: int
    taps: FloatArray
    h: float
    x0: float
    dx: float

    @property
    def width(self) -> int:
        """Taps per filter."""
        return int(self.taps.shape[0])

    # ------------------------------------------------------------ which queries
    def nodes(self, x: FloatArray, queries: FloatArray) -> tuple[IntArray, IntArray]:
        """The queries that are served nodes (to a few ulps): their rows and grid indices.

        Examples
        --------
        >>> x = np.linspace(0.0, 1.0, 11)
        >>> filt = grid_filter(x, 0.2, FitSettings(3))
        >>> rows, nodes = filt.nodes(x, np.array([0.0, 0.35, 0.5, 0.9]))
        >>> rows.tolist(), nodes.tolist()
        ([2], [5])
        """
        node = np.rint((queries - self.x0) / self.dx).astype(np.intp)
        on = (node >= self.first) & (node <= self.last)
        on &= np.abs(queries - x[np.clip(node, 0, len(x) - 1)]) <= 4 * EPS * np.abs(queries)
        rows = np.flatnonzero(on)
        rows = rows[self._uniform_windows(x, node[rows], 0)]
        return rows, node[rows]

    def cells(
        self, x: FloatArray, queries: FloatArray, taken: IntArray
    ) -> tuple[IntArray, IntArray]:
        """Queries strictly between two served nodes (rows not in ``taken``): rows, left node.

        Examples
        --------
        >>> x = np.linspace(0.0, 1.0, 11)
        >>> filt = grid_filter(x, 0.2, FitSettings(3))
        >>> rows, left = filt.cells(x, np.array([0.0, 0.45, 0.5, 0.9]), np.array([2]))
        >>> rows.tolist(), left.tolist()
        ([1], [4])
        """
        left = np.floor((queries - self.x0) / self.dx).astype(np.intp)
        inside = (left >= self.first) & (left + 1 <= self.last)
        inside[taken] = False
        rows = np.flatnonzero(inside)
        left = left[rows]
        # the position must lie in [x_k, x_k+1] of the actual nodes (rounding at a node)
        q = queries[rows]
        within = (q >= x[left]) & (q <= x[left + 1])
        rows, left = rows[within], left[within]
        keep = self._uniform_windows(x, left, 1)
        return rows[keep], left[keep]

    def _uniform_windows(self, x: FloatArray, nodes: IntArray, extra: int) -> NDArray[np.bool_]:
        """Whether the samples ``nodes + low .. nodes + low + W - 1 + extra`` are
        ``x_0 + j dx`` to :data:`UNIFORM_RTOL`: read over those windows only, so a
        few queries do not touch every particle and a query's path depends on its
        own window alone."""
        if len(nodes) == 0:
            return np.ones(0, dtype=bool)
        W = self.width + extra
        lo, hi = int(nodes.min()) + self.low, int(nodes.max()) + self.low + W - 1
        if hi - lo + 1 <= SPARSE_NODES * len(nodes) + W:
            span = np.arange(lo, hi + 1)
            bad = ~self._on_grid(x[span], span)
            count = np.concatenate([[0], np.cumsum(bad)])  # bad positions before each one
            start = nodes + self.low - lo
            return (count[start + W] - count[start]) == 0
        good = np.empty(len(nodes), dtype=bool)
        block = max(1, GATHER_BLOCK // W)
        for b in range(0, len(nodes), block):
            idx = nodes[b : b + block, None] + self.low + np.arange(W)
            good[b : b + block] = np.all(self._on_grid(x[idx], idx), axis=1)
        return good

    def _on_grid(self, values: FloatArray, index: IntArray) -> NDArray[np.bool_]:
        tol = UNIFORM_RTOL * self.dx + 8 * EPS * np.abs(values)
        return np.abs(values - (self.x0 + index * self.dx)) <= tol

    # ------------------------------------------------------------ numbers
    def _unscale(self, orders: IntArray) -> FloatArray:
        """``h^-alpha`` per order: scaled taps to x units."""
        return float(self.h) ** -np.asarray(orders, dtype=np.float64)

    def _scaled(self, f: FloatArray, nodes: IntArray, orders: IntArray) -> FloatArray:
        """``h^beta D_beta f`` at ``nodes`` for ``beta`` in ``orders``: ``(Q, T, k)``.

        Dense nodes by one ``numpy.correlate`` over the span they read; sparse
        ones (a span over :data:`SPARSE_NODES` times their number) gathered in
        blocks, so a few queries read their own windows only.
        """
        taps = self.taps[:, orders]
        Q, (W, T), k = len(nodes), taps.shape, f.shape[1]
        values = np.empty((Q, T, k))
        if Q and int(np.ptp(nodes)) <= SPARSE_NODES * Q:
            first, last = int(nodes.min()), int(nodes.max())
            start, stop = first + self.low, last + self.low + W
            for t in range(T):
                for c in range(k):
                    full = np.correlate(f[start:stop, c], taps[:, t], mode="valid")
                    values[:, t, c] = full[nodes - first]
        else:
            block = max(1, GATHER_BLOCK // W)
            for lo in range(0, Q, block):
                idx = nodes[lo : lo + block, None] + self.low + np.arange(W)
                values[lo : lo + block] = np.einsum("qmc,mt->qtc", f[idx], taps)
        return values

    def estimate(
        self, f: FloatArray, nodes: IntArray, orders: IntArray, need_norm: bool
    ) -> LocalEstimate:
        """``D_alpha f`` at ``nodes`` for ``alpha`` in ``orders``: ``(Q, T, k)`` values."""
        unscale = self._unscale(orders)
        values = self._scaled(f, nodes, orders) * unscale[None, :, None]
        norm = None
        if need_norm:
            taps = self.taps[:, orders]
            norm = np.array(
                np.broadcast_to(
                    np.sqrt(np.sum(taps**2, axis=0)) * unscale, (len(nodes), len(orders))
                )
            )
        return LocalEstimate(values, norm, reach=np.full(len(nodes), float(self.h)))

    def blend(
        self,
        f: FloatArray,
        x: FloatArray,
        queries: FloatArray,
        left: IntArray,
        orders: IntArray,
        need_norm: bool,
    ) -> LocalEstimate:
        """The blend of the Taylor polynomials of nodes ``left`` and ``left + 1`` at ``queries``.

        In scaled units: ``E_beta = h^beta D_beta f`` at the nodes and steps
        ``u = (x - a_c)/h``, unscaled by ``h^-alpha`` at the end.
        """
        p = self.taps.shape[1] - 1
        nodes = np.concatenate([left, left + 1])
        E = self._scaled(f, nodes, np.arange(p + 1))  # (2Q, p + 1, k)
        Q, k = len(left), f.shape[1]
        values = np.zeros((Q, len(orders), k))
        lam = (queries - x[left]) / (x[left + 1] - x[left])
        for c, (weight, anchor) in enumerate(((1.0 - lam, x[left]), (lam, x[left + 1]))):
            factors = self._taylor((queries - anchor) / self.h, orders)  # (Q, T, p + 1)
            part = np.einsum("qtb,qbk->qtk", factors, E[c * Q : (c + 1) * Q])
            values += weight[:, None, None] * part
        values *= self._unscale(orders)[None, :, None]
        norm = None
        if need_norm:
            norm = np.empty((Q, len(orders)))
            block = max(1, GATHER_BLOCK // (self.width + 1))
            for t, alpha in enumerate(orders):
                for lo in range(0, Q, block):
                    part = slice(lo, lo + block)
                    rows = self._blend_rows(x, queries[part], left[part], int(alpha))
                    norm[part, t] = np.sqrt(np.sum(rows**2, axis=1))
        return LocalEstimate(values, norm, reach=np.full(Q, float(self.h)))

    def _taylor(self, u: FloatArray, orders: IntArray) -> FloatArray:
        """``u^(beta - alpha) / (beta - alpha)!`` where ``beta >= alpha``, else 0.

        Returns ``(Q, T, p + 1)``.
        """
        p = self.taps.shape[1] - 1
        out = np.zeros((len(u), len(orders), p + 1))
        for t, alpha in enumerate(orders):
            for beta in range(int(alpha), p + 1):
                out[:, t, beta] = u ** (beta - alpha) / factorial(beta - alpha)
        return out

    def _blend_rows(
        self, x: FloatArray, queries: FloatArray, left: IntArray, alpha: int
    ) -> FloatArray:
        """The blend's x-unit weights on the samples ``left + low .. left + low + W``:
        ``(Q, W + 1)``."""
        lam = (queries - x[left]) / (x[left + 1] - x[left])
        orders = np.array([alpha])
        rows = np.zeros((len(left), self.width + 1))
        for shift, (weight, anchor) in enumerate(((1.0 - lam, x[left]), (lam, x[left + 1]))):
            factors = self._taylor((queries - anchor) / self.h, orders)[:, 0]  # (Q, p + 1)
            rows[:, shift : shift + self.width] += weight[:, None] * (factors @ self.taps.T)
        return rows * self._unscale(orders)[0]

    def matrix(self, nodes: IntArray, alpha: int, n: int) -> sparse.csr_array:
        """The rows of order ``alpha`` at ``nodes`` as a sparse ``(Q, n)`` map (the same taps)."""
        W = self.width
        cols = nodes[:, None] + self.low + np.arange(W)
        taps = self.taps[:, alpha] * self._unscale(np.array([alpha]))[0]
        data = np.broadcast_to(taps, cols.shape)
        indptr = np.arange(0, len(nodes) * W + 1, W)
        return sparse.csr_array((data.ravel(), cols.ravel(), indptr), shape=(len(nodes), n))

    def blend_matrix(
        self, x: FloatArray, queries: FloatArray, left: IntArray, alpha: int, n: int
    ) -> sparse.csr_array:
        """The blend's rows of order ``alpha`` as a sparse ``(Q, n)`` map."""
        W = self.width + 1
        rows = self._blend_rows(x, queries, left, alpha)
        cols = left[:, None] + self.low + np.arange(W)
        indptr = np.arange(0, len(left) * W + 1, W)
        return sparse.csr_array((rows.ravel(), cols.ravel(), indptr), shape=(len(left), n))


def grid_filter(
    x: FloatArray, h: float, fit: FitSettings, span: float | None = None
) -> GridFilter | None:
    """The :class:`GridFilter` of a uniform grid at one ``h``, or ``None`` where none serves.

    ``None`` when the fit weighs counts or thins, no node has its window inside
    the data, the fit on the ideal window is not solvable or had to be widened,
    an edge particle sits on the support edge where the window weight does not
    vanish, or the first, middle and last interior nodes' windows are not
    uniform.  Costs one local fit; a query is served only where its own window
    is uniform to :data:`UNIFORM_RTOL` (:meth:`GridFilter.nodes`).

    Parameters
    ----------
    x : ndarray (n,)
        Sorted positions.
    h : float
        Half-width (support ``TAPER h``).
    fit : FitSettings
        Settings of the fit.
    span : float, optional
        The extent ``h`` is capped by (half of it), default ``x``'s own: a
        partition of the data passes the whole data's.

    Returns
    -------
    GridFilter or None

    Examples
    --------
    >>> x = np.linspace(0.0, 1.0, 101)
    >>> filt = grid_filter(x, 0.1, FitSettings(4))
    >>> (filt.first, filt.last, filt.taps.shape)
    (16, 84, (31, 5))
    >>> w3 = filt.taps[:, 3] / filt.h**3  # scaled units to x units
    >>> bool(np.allclose(w3 @ (x[50 + filt.low : 66] ** 3), 6.0, rtol=1e-9))
    True
    """
    n = len(x)
    if n < 3 or fit.counts is not None or fit.max_neighbours is not None:
        return None
    dx = (x[-1] - x[0]) / (n - 1)
    h = min(h, 0.5 * float(x[-1] - x[0] if span is None else span))
    support = TAPER * h / dx
    reach = int(np.floor(support * (1 + 1e-12)))
    edge = abs(support - round(support)) <= 1e-9 * max(support, 1.0)
    first, last = reach + 1, n - 2 - reach
    if last < first or (edge and window_weight(1.0, fit.window) != 0.0):
        return None
    if 2 * reach + 1 < min_particles(fit.degree):
        return None  # a window this narrow is widened: the general path fits it
    probe = np.array([first, (first + last) // 2, last])
    orders = tuple(range(fit.degree + 1))
    # the fit on the ideal grid, in local scaled coordinates m dx / h: the same at every
    # node, so a translated grid (whose stored positions round differently) gets the
    # same filter; a node is served where its own samples lie on the grid
    # (:meth:`GridFilter.nodes`), and there the filter is its local fit
    offsets = np.arange(-reach - 1, reach + 2)
    try:
        ww = corrected_weights_1d(offsets * (dx / h), np.zeros(1), 1.0, fit, orders)
    except ValueError:  # not solvable on its own window: the general path widens it
        return None
    if np.any(ww.h > 1.0 + 1e-12):
        return None  # widened: the fit there is not the plain window
    live = np.any(ww.weights[0] != 0.0, axis=1)
    rel = offsets[ww.index[0][live]]
    low, top = int(rel.min()), int(rel.max())
    middle = np.zeros((top - low + 1, len(orders)))
    middle[rel - low] = ww.weights[0][live]  # filters of h^beta f^(beta)
    if first + low < 0 or last + top > n - 1:
        return None
    if low == -top:  # a symmetric window: the filter of f^(beta) has the parity of beta
        parity = (-1.0) ** np.arange(len(orders))
        middle = 0.5 * (middle + parity * middle[::-1])
    filt = GridFilter(first, last, low, middle, float(h), float(x[0]), float(dx))
    return filt if filt._uniform_windows(x, probe, 0).all() else None
