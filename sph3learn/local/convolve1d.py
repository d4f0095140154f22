"""The corrected fit on a uniform grid's interior nodes: one filter, one correlation.

On nodes ``x_i = x_0 + i dx`` with a fixed half-width ``h``, every window that
lies inside the data holds the same relative positions ``(x_j - x_i)/h``, so the
local fit's weights are the same at every interior node: the estimate there is
the correlation of ``f`` with one filter ``w`` (the Savitzky-Golay view of a
local polynomial fit),

.. math:: \\hat f^{(3)}(x_i) = \\sum_{m=-r}^{r} w_m f_{i+m}.

:func:`interior_nodes` finds the queries that are such nodes and
:func:`grid_filter_estimate` evaluates them with ``numpy.correlate``; every other
query (near the ends, between nodes) keeps the general path.  The filter is
taken from the general engine at the middle node and checked against the first
and last interior nodes, and the grid must be uniform to rounding
(:data:`UNIFORM_RTOL`), so the result equals the per-node fits to rounding.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .estimate import FitSettings, LocalEstimate
from .window1d import corrected_weights_1d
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


def grid_filter_estimate(
    x: FloatArray,
    f: FloatArray,
    nodes: IntArray,
    h: float,
    fit: FitSettings,
    orders: tuple[int, ...],
    need_norm: bool,
) -> LocalEstimate | None:
    """Estimates at interior grid ``nodes`` by correlating ``f`` with one filter per order.

    Parameters
    ----------
    x : ndarray (n,)
        Uniform sorted positions.
    f : ndarray (n, k)
        Samples.
    nodes : ndarray (Q,) of int
        Interior node indices (:func:`interior_nodes`).
    h : float
        Half-width.
    fit : FitSettings
        Settings of the fit (no thinning, no counts).
    orders : tuple of int
        Derivative orders.
    need_norm : bool
        Also return the weight norms.

    Returns
    -------
    LocalEstimate or None
        ``None`` when the filters at the first, middle and last interior nodes
        differ (the general path is then used).
    """
    first, last = int(nodes.min()), int(nodes.max())
    probe = np.array([first, (first + last) // 2, last])
    ww = corrected_weights_1d(x, x[probe], h, fit, orders)
    live = [np.any(ww.weights[q] != 0.0, axis=1) for q in range(3)]
    rel = [ww.index[q][live[q]] - int(probe[q]) for q in range(3)]
    offset = min(int(r.min()) for r in rel)  # the union of the three windows, relative
    top = max(int(r.max()) for r in rel)
    filters = []
    for q in range(3):
        dense = np.zeros((top - offset + 1, len(orders)))
        dense[rel[q] - offset] = ww.weights[q][live[q]]
        filters.append(dense)
    # windows may differ by an edge node whose weight is ~0 (rounding at the support's
    # edge); the filters then still agree, a different window shape does not
    if not (nodes.min() + offset >= 0 and nodes.max() + top <= len(x) - 1):
        return None
    middle = filters[1]
    scale = np.abs(middle).max(axis=0)
    for other in (filters[0], filters[2]):
        if np.any(np.abs(other - middle).max(axis=0) > FILTER_RTOL * scale):
            return None
    start, stop = first + offset, last + top + 1  # the samples the nodes' windows read
    values = np.empty((len(nodes), len(orders), f.shape[1]))
    for t in range(len(orders)):
        for c in range(f.shape[1]):
            full = np.correlate(f[start:stop, c], middle[:, t], mode="valid")  # node i at i - first
            values[:, t, c] = full[nodes - first]
    norm = None
    if need_norm:
        norm = np.broadcast_to(np.sqrt(np.sum(middle**2, axis=0)), (len(nodes), len(orders)))
        norm = np.array(norm)
    return LocalEstimate(values, norm, reach=np.full(len(nodes), float(h)))
