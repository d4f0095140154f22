"""The corrected fit on a uniform grid's interior nodes: one filter, one correlation.

On nodes ``x_i = x_0 + i dx`` with a fixed half-width ``h``, every window that
lies inside the data holds the same relative positions ``(x_j - x_i)/h``, so the
local fit's weights are the same at every interior node: the estimate there is
the correlation of ``f`` with one filter ``w`` (the Savitzky-Golay view of a
local polynomial fit),

.. math:: \\hat f^{(3)}(x_i) = \\sum_{m=-r}^{r} w_m f_{i+m}.

:func:`grid_filter` takes that filter once per fitted setting (a
:class:`GridFilter`, a property of the particles and ``h``), which finds the
queries that are interior nodes, evaluates them with ``numpy.correlate`` and
gives the same taps as a sparse weight map; every other query (near the ends,
between nodes) keeps the general path.
:func:`grid_weights_1d` returns the weights themselves at particle rows with
per-row half-widths equal to rounding (the noise pilots), the interior rows
from one filter; :func:`pilot_weights_1d` does so for several degrees at once.  The filter is
taken from the general engine at the middle node and checked against the first
and last interior nodes, and the grid must be uniform to rounding
(:data:`UNIFORM_RTOL`), so the result equals the per-node fits to rounding.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from ..kernels import window_weight
from .estimate import FitSettings, LocalEstimate
from .window1d import WindowWeights, corrected_weights_1d, nested_weights_1d
from .windows import TAPER

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

EPS = np.finfo(np.float64).eps

UNIFORM_RTOL = 1e-13
"""Largest deviation from ``x_0 + i dx``, per ``dx``, of a grid the filter may serve."""

FILTER_RTOL = 1e-9
"""Largest relative difference of the filters at the first, middle and last interior nodes."""

MIN_NODES = 64
"""Fewer interior queries than this are not worth the filter's set-up."""

SPARSE_NODES = 8
"""The filter reads every sample between the first and last node: it is used only
while that span is at most this many times the number of nodes."""


@dataclass(frozen=True)
class GridFilter:
    """One filter per order serving every interior node ``first <= i <= last`` of a grid.

    Taken from the general engine at the grid's middle interior node and checked
    against its first and last (:data:`FILTER_RTOL`), so it is a property of the
    particles and the setting only: a node's estimate does not depend on which
    other queries are asked with it.

    Attributes
    ----------
    first, last : int
        The interior nodes served (their windows lie inside the data).
    low : int
        Offset of the filter's first tap: node ``i`` reads ``f[i + low + m]``.
    taps : ndarray (W, T)
        The filter of each order.
    h : float
        Half-width.
    """

    first: int
    last: int
    low: int
    taps: FloatArray
    h: float

    def nodes(self, x: FloatArray, queries: FloatArray) -> tuple[IntArray, IntArray]:
        """The queries that are served nodes (to a few ulps): their rows and grid indices.

        Examples
        --------
        >>> x = np.linspace(0.0, 1.0, 11)
        >>> filt = grid_filter(x, 0.2, FitSettings(3), (3,))
        >>> rows, nodes = filt.nodes(x, np.array([0.0, 0.35, 0.5, 0.9]))
        >>> rows.tolist(), nodes.tolist()
        ([2], [5])
        """
        n = len(x)
        dx = (x[-1] - x[0]) / (n - 1)
        node = np.rint((queries - x[0]) / dx).astype(np.intp)
        on = (node >= self.first) & (node <= self.last)
        on &= np.abs(queries - x[np.clip(node, 0, n - 1)]) <= 4 * EPS * np.abs(queries)
        rows = np.flatnonzero(on)
        rows = rows[self._uniform_windows(x, node[rows])]
        return rows, node[rows]

    def _uniform_windows(self, x: FloatArray, nodes: IntArray) -> NDArray[np.bool_]:
        """Whether each node's window is ``x_0 + j dx`` to :data:`UNIFORM_RTOL`.

        Read over the nodes' own windows only (a few queries do not touch every
        particle); a node's answer depends on its window alone.
        """
        if len(nodes) == 0:
            return np.ones(0, dtype=bool)
        n, W = len(x), self.taps.shape[0]
        dx = (x[-1] - x[0]) / (n - 1)
        lo, hi = int(nodes.min()) + self.low, int(nodes.max()) + self.low + W - 1
        if hi - lo + 1 <= SPARSE_NODES * len(nodes) + W:
            span = np.arange(lo, hi + 1)
            bad = np.abs(x[span] - (x[0] + span * dx)) > UNIFORM_RTOL * dx + 8 * EPS * np.abs(
                x[span]
            )
            count = np.concatenate([[0], np.cumsum(bad)])  # bad positions before each one
            start = nodes + self.low - lo
            return (count[start + W] - count[start]) == 0
        good = np.empty(len(nodes), dtype=bool)
        block = max(1, GATHER_BLOCK // max(W, 1))
        for b in range(0, len(nodes), block):
            idx = nodes[b : b + block, None] + self.low + np.arange(W)
            dev = np.abs(x[idx] - (x[0] + idx * dx))
            good[b : b + block] = np.all(
                dev <= UNIFORM_RTOL * dx + 8 * EPS * np.abs(x[idx]), axis=1
            )
        return good

    def estimate(self, f: FloatArray, nodes: IntArray, need_norm: bool) -> LocalEstimate:
        """``sum_m w_m f_{i + low + m}`` at each node ``i``: ``(Q, T, k)`` values.

        Dense nodes by one ``numpy.correlate`` over the span they read; sparse
        ones (a span over :data:`SPARSE_NODES` times their number) gathered in
        blocks, so a few queries read their own windows only.
        """
        Q, (W, T), k = len(nodes), self.taps.shape, f.shape[1]
        values = np.empty((Q, T, k))
        if Q and int(np.ptp(nodes)) <= SPARSE_NODES * Q:
            first, last = int(nodes.min()), int(nodes.max())
            start, stop = first + self.low, last + self.low + W
            for t in range(T):
                for c in range(k):
                    full = np.correlate(f[start:stop, c], self.taps[:, t], mode="valid")
                    values[:, t, c] = full[nodes - first]
        else:
            block = max(1, GATHER_BLOCK // max(W, 1))
            for lo in range(0, Q, block):
                idx = nodes[lo : lo + block, None] + self.low + np.arange(W)
                values[lo : lo + block] = np.einsum("qmc,mt->qtc", f[idx], self.taps)
        norm = None
        if need_norm:
            norm = np.array(np.broadcast_to(np.sqrt(np.sum(self.taps**2, axis=0)), (Q, T)))
        return LocalEstimate(values, norm, reach=np.full(Q, float(self.h)))

    def matrix(self, nodes: IntArray, t: int, n: int) -> sparse.csr_array:
        """The rows of order ``t`` at ``nodes`` as a sparse ``(Q, n)`` map (the same taps)."""
        W = self.taps.shape[0]
        cols = nodes[:, None] + self.low + np.arange(W)
        data = np.broadcast_to(self.taps[:, t], cols.shape)
        indptr = np.arange(0, len(nodes) * W + 1, W)
        return sparse.csr_array((data.ravel(), cols.ravel(), indptr), shape=(len(nodes), n))


GATHER_BLOCK = 1 << 20
"""Samples gathered at once when sparse nodes are filtered one by one."""


def grid_filter(
    x: FloatArray, h: float, fit: FitSettings, orders: tuple[int, ...]
) -> GridFilter | None:
    """The :class:`GridFilter` of a uniform grid at one ``h``, or ``None`` where none serves.

    ``None`` when the fit weighs counts or thins, no node has its window inside
    the data, a probe's window is not uniform or had to be widened, an edge
    particle sits on the support edge where the window weight does not vanish,
    or the three probes' filters differ by more than :data:`FILTER_RTOL`.
    Costs three local fits; a node is served only where its own window is
    uniform to :data:`UNIFORM_RTOL` (:meth:`GridFilter.nodes`).

    Parameters
    ----------
    x : ndarray (n,)
        Sorted positions.
    h : float
        Half-width (support ``TAPER h``).
    fit : FitSettings
        Settings of the fit.
    orders : tuple of int
        Derivative orders.

    Returns
    -------
    GridFilter or None

    Examples
    --------
    >>> x = np.linspace(0.0, 1.0, 101)
    >>> filt = grid_filter(x, 0.1, FitSettings(4), (3,))
    >>> (filt.first, filt.last, filt.taps.shape)
    (16, 84, (31, 1))
    >>> bool(np.allclose(filt.taps[:, 0] @ (x[50 + filt.low : 66] ** 3), 6.0, rtol=1e-9))
    True
    """
    n = len(x)
    if n < 3 or fit.counts is not None or fit.max_neighbours is not None:
        return None
    dx = (x[-1] - x[0]) / (n - 1)
    support = TAPER * min(h, 0.5 * float(x[-1] - x[0])) / dx
    reach = int(np.floor(support * (1 + 1e-12)))
    edge = abs(support - round(support)) <= 1e-9 * max(support, 1.0)
    first, last = reach + 1, n - 2 - reach
    if last < first or (edge and window_weight(1.0, fit.window) != 0.0):
        return None
    probe = np.array([first, (first + last) // 2, last])
    ww = corrected_weights_1d(x, x[probe], h, fit, orders)
    if np.any(ww.h > h * (1 + 1e-12)):
        return None  # widened: the fit there is not the plain window
    live = [np.any(ww.weights[q] != 0.0, axis=1) for q in range(3)]
    rel = [ww.index[q][live[q]] - int(probe[q]) for q in range(3)]
    low = min(int(r.min()) for r in rel)  # the union of the three windows, relative
    top = max(int(r.max()) for r in rel)
    filters = []
    for q in range(3):  # windows may differ by an edge node whose weight is ~0
        dense = np.zeros((top - low + 1, len(orders)))
        dense[rel[q] - low] = ww.weights[q][live[q]]
        filters.append(dense)
    if first + low < 0 or last + top > n - 1:
        return None
    middle = filters[1]
    scale = np.abs(middle).max(axis=0)
    for other in (filters[0], filters[2]):
        if np.any(np.abs(other - middle).max(axis=0) > FILTER_RTOL * scale):
            return None
    filt = GridFilter(first, last, low, middle, float(h))
    return filt if filt._uniform_windows(x, probe).all() else None


def interior_nodes(x: FloatArray, queries: FloatArray, h: float) -> tuple[IntArray, IntArray, int]:
    """Queries that are grid nodes whose window lies inside the data.

    Parameters
    ----------
    x : ndarray (n,)
        Sorted positions on a grid (checked for uniformity to rounding over the
        windows of the returned nodes only).
    queries : ndarray (Q,)
        Query positions.
    h : float
        Half-width (support ``TAPER h``).

    Returns
    -------
    rows : ndarray of int
        Indices into ``queries``.
    nodes : ndarray of int
        The grid index of each of those queries.
    reach : int
        ``r``: the window holds nodes ``i - r .. i + r`` (0 when none qualify).

    Examples
    --------
    >>> x = np.linspace(0.0, 1.0, 11)
    >>> rows, nodes, r = interior_nodes(x, np.array([0.0, 0.35, 0.5, 0.9]), 0.2)
    >>> rows.tolist(), nodes.tolist(), r
    ([2], [5], 3)
    """
    n = len(x)
    empty = np.zeros(0, dtype=np.intp)
    if n < 3:
        return empty, empty, 0
    dx = (x[-1] - x[0]) / (n - 1)
    reach = int(np.floor(TAPER * min(h, 0.5 * (x[-1] - x[0])) / dx * (1 + 1e-12)))
    node = np.rint((queries - x[0]) / dx).astype(np.intp)
    on = (node >= reach + 1) & (node <= n - 2 - reach)
    on &= np.abs(queries - x[np.clip(node, 0, n - 1)]) <= 4 * np.finfo(float).eps * np.abs(queries)
    rows = np.flatnonzero(on)
    if len(rows) == 0:
        return empty, empty, 0
    # uniform to rounding over the windows the nodes use (not the whole grid: a few
    # queries must not touch every particle)
    lo, hi = int(node[rows].min()) - reach - 1, int(node[rows].max()) + reach + 1
    span = x[lo : hi + 1]
    ideal = x[0] + np.arange(lo, hi + 1) * dx
    if not np.max(np.abs(span - ideal)) <= UNIFORM_RTOL * dx + 8 * EPS * np.abs(span).max():
        return empty, empty, 0
    return rows, node[rows], reach


H_RTOL = 1e-12
"""Largest relative spread of the rows' half-widths that one filter may serve
(:func:`grid_weights_1d`: the pilots' ``h`` on a grid differ by rounding only)."""


def _uniform(x: FloatArray) -> bool:
    """Whether ``x`` is ``x_0 + i dx`` to :data:`UNIFORM_RTOL` (per ``dx``) everywhere."""
    n = len(x)
    dx = (x[-1] - x[0]) / (n - 1)
    ideal = x[0] + np.arange(n) * dx
    tol = UNIFORM_RTOL * dx + 8 * EPS * float(np.abs(x).max())
    return bool(dx > 0 and np.max(np.abs(x - ideal)) <= tol)


def grid_weights_1d(
    x: FloatArray,
    rows: IntArray,
    h: float | FloatArray,
    fit: FitSettings,
    orders: tuple[int, ...] = (3,),
) -> WindowWeights:
    """:func:`~sph3learn.local.window1d.corrected_weights_1d` at the particles ``x[rows]``,
    the interior rows of a uniform grid from one filter.

    On a grid ``x_i = x_0 + i dx`` every row ``i`` whose window
    ``|x_j - x_i| <= TAPER h`` lies inside the data, at one ``h`` (to
    :data:`H_RTOL`), holds the particles ``i + m`` at the same offsets
    ``m dx / h``, so its weights are one filter ``w_m``:
    ``\\hat f(x_i) = \\sum_m w_m f_{i+m}``.  The filter is taken from the general
    engine at the middle interior row and checked against the first and last
    (:data:`FILTER_RTOL`); every other row, and any input where a check fails
    (non-uniform ``x``, thinning, counts, a window whose edge particle sits on
    the support edge with a weight that does not vanish there), keeps the general
    path, so the weights equal the per-row fits to rounding.

    Parameters
    ----------
    x : ndarray (n,)
        Sorted, distinct particle positions.
    rows : ndarray (R,) of int
        Particles where the fits are evaluated (sorted).
    h : float or ndarray (R,)
        Half-width per row.
    fit : FitSettings
        Fit settings.
    orders : tuple of int
        Derivative orders.

    Returns
    -------
    WindowWeights
        As :func:`~sph3learn.local.window1d.corrected_weights_1d` returns for
        the queries ``x[rows]`` (rows of different window widths are padded
        with zero weights).

    Raises
    ------
    ValueError
        As :func:`~sph3learn.local.window1d.corrected_weights_1d`.

    Examples
    --------
    >>> x = np.linspace(0.0, 1.0, 200)
    >>> rows = np.arange(200)
    >>> fast = grid_weights_1d(x, rows, 0.05, FitSettings(4), (0,))
    >>> slow = corrected_weights_1d(x, x, 0.05, FitSettings(4), (0,))
    >>> f = np.sin(3 * x)
    >>> a = np.einsum("qm,qm->q", fast.weights[:, :, 0], f[fast.index])
    >>> b = np.einsum("qm,qm->q", slow.weights[:, :, 0], f[slow.index])
    >>> bool(np.allclose(a, b, rtol=1e-12, atol=0))
    True
    """
    queries = x[rows]
    hq = np.broadcast_to(np.asarray(h, dtype=np.float64), (len(rows),))
    plan = None
    if fit.counts is None and fit.max_neighbours is None:
        plan = _filter_plan(x, rows, hq, fit.window)
    if plan is None:
        return corrected_weights_1d(x, queries, hq, fit, orders)
    nodes, probe, rest = plan
    both = np.concatenate([probe, rest])  # one call: the probes and the other rows
    general = corrected_weights_1d(x, queries[both], hq[both], fit, orders)
    out = _assemble(x, rows, hq, nodes, probe, rest, general)
    return corrected_weights_1d(x, queries, hq, fit, orders) if out is None else out


def pilot_weights_1d(
    x: FloatArray, rows: IntArray, h: float | FloatArray, window: str, degrees: tuple[int, ...]
) -> dict[int, WindowWeights | None]:
    """Order-0 weights at the particles ``x[rows]`` for several degrees on the same windows.

    :func:`~sph3learn.local.window1d.nested_weights_1d` (one Gram matrix and
    factor for all the degrees) with the interior rows of a uniform grid from
    one filter per degree, as :func:`grid_weights_1d` makes them.

    Parameters
    ----------
    x : ndarray (n,)
        Sorted, distinct particle positions.
    rows : ndarray (R,) of int
        Particles where the fits are evaluated (sorted).
    h : float or ndarray (R,)
        Half-width per row.
    window : str
        Window weight.
    degrees : tuple of int
        Degrees wanted.

    Returns
    -------
    dict
        Degree to :class:`~sph3learn.local.window1d.WindowWeights` (as
        :func:`grid_weights_1d` returns for order 0), or ``None`` where the fit
        is singular even widened.

    Examples
    --------
    >>> x = np.linspace(0.0, 1.0, 200)
    >>> rows = np.arange(200)
    >>> both = pilot_weights_1d(x, rows, 0.05, "triweight", (6, 4))
    >>> four = grid_weights_1d(x, rows, 0.05, FitSettings(4), (0,))
    >>> f = np.sin(3 * x)
    >>> a = np.einsum("qm,qm->q", both[4].weights[:, :, 0], f[both[4].index])
    >>> b = np.einsum("qm,qm->q", four.weights[:, :, 0], f[four.index])
    >>> bool(np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b)))
    True
    """
    queries = x[rows]
    hq = np.broadcast_to(np.asarray(h, dtype=np.float64), (len(rows),))
    plan = _filter_plan(x, rows, hq, window)
    if plan is None:
        return nested_weights_1d(x, queries, hq, window, degrees)
    nodes, probe, rest = plan
    both = np.concatenate([probe, rest])
    general = nested_weights_1d(x, queries[both], hq[both], window, degrees)
    out: dict[int, WindowWeights | None] = {}
    for p in degrees:
        ww = general[p]
        one = None if ww is None else _assemble(x, rows, hq, nodes, probe, rest, ww)
        if one is None and ww is not None:  # the filter does not hold: every row on its own
            one = nested_weights_1d(x, queries, hq, window, (p,))[p]
        out[p] = one
    return out


def _filter_plan(
    x: FloatArray, rows: IntArray, hq: FloatArray, window: str
) -> tuple[IntArray, IntArray, IntArray] | None:
    """The rows a filter may serve (``nodes``), three of them to take it from
    (``probe``), and the ``rest``; ``None`` when the filter cannot apply."""
    R, n = len(rows), len(x)
    if R < MIN_NODES or n < 3:
        return None
    h0 = float(hq[R // 2])
    dx = (x[-1] - x[0]) / (n - 1)
    support = TAPER * min(h0, 0.5 * float(x[-1] - x[0])) / dx
    reach = int(np.floor(support * (1 + 1e-12)))
    # an edge particle on the support edge is in or out by rounding: harmless only
    # where the window weight vanishes there
    edge = abs(support - round(support)) <= 1e-9 * max(support, 1.0)
    inside = (rows >= reach + 1) & (rows <= n - 2 - reach) & (np.abs(hq - h0) <= H_RTOL * h0)
    nodes = np.flatnonzero(inside)
    if (edge and window_weight(1.0, window) != 0.0) or len(nodes) < MIN_NODES:
        return None
    if not _uniform(x):
        return None
    probe = nodes[[0, len(nodes) // 2, len(nodes) - 1]]
    return nodes, probe, np.flatnonzero(~inside)


def _assemble(
    x: FloatArray,
    rows: IntArray,
    hq: FloatArray,
    nodes: IntArray,
    probe: IntArray,
    rest: IntArray,
    general: WindowWeights,
) -> WindowWeights | None:
    """All rows' weights: the ``nodes`` from the filter of the middle probe, the ``rest``
    from ``general`` (fitted at ``probe`` then ``rest``); ``None`` when the three
    probes' filters differ, a probe was widened or a filter would run off the data."""
    n, R, T = len(x), len(rows), general.weights.shape[2]
    ww = WindowWeights(general.index[:3], general.weights[:3], general.h[:3], general.rcond[:3])
    live = [np.any(ww.weights[q] != 0.0, axis=1) for q in range(3)]
    offsets = [ww.index[q][live[q]] - rows[probe[q]] for q in range(3)]
    low = min(int(r.min()) for r in offsets)  # the union of the three windows, relative
    top = max(int(r.max()) for r in offsets)
    filters = []
    for q in range(3):  # windows may differ by an edge particle of weight ~0
        dense = np.zeros((top - low + 1, T))
        dense[offsets[q] - low] = ww.weights[q][live[q]]
        filters.append(dense)
    middle = filters[1]
    rel = np.arange(low, top + 1)
    scale = np.abs(middle).max(axis=0)
    fails = bool(np.any(ww.h > hq[probe] * (1 + 1e-12)))  # widened
    fails |= rows[nodes[0]] + low < 0 or rows[nodes[-1]] + top > n - 1
    for other in (filters[0], filters[2]):
        fails |= bool(np.any(np.abs(other - middle).max(axis=0) > FILTER_RTOL * scale))
    if fails:
        return None
    width = max(len(rel), general.index.shape[1])
    index = np.zeros((R, width), dtype=np.intp)
    weights = np.zeros((R, width, T))
    index[nodes, : len(rel)] = rows[nodes, None] + rel[None, :]
    weights[nodes, : len(rel)] = middle[None]
    h_used = np.array(hq, dtype=np.float64)
    rcond = np.full(R, float(ww.rcond[1]))
    m = general.index.shape[1]
    index[rest, :m] = general.index[3:]
    weights[rest, :m] = general.weights[3:]
    h_used[rest] = general.h[3:]
    rcond[rest] = general.rcond[3:]
    return WindowWeights(index, weights, h_used, rcond)
