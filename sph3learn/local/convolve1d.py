"""Weights of the noise pilots on a uniform grid: the interior rows from one filter.

On nodes ``x_i = x_0 + i dx`` at one half-width ``h``, every window inside the
data holds the same relative positions ``(x_j - x_i)/h``, so the local fit's
weights are the same at every interior node (the Savitzky-Golay view of a
local polynomial fit; a fitted setting's filter and its use at queries are in
:mod:`sph3learn.local.grid_filter`).  :func:`grid_weights_1d` returns the
weights at particle rows with per-row half-widths equal to rounding (the noise
pilots), the interior rows from one filter; :func:`pilot_weights_1d` does so
for several degrees at once.  The filter is taken from the general engine at
the middle row and checked against the first and last interior rows, and the
grid must be uniform to rounding (:data:`UNIFORM_RTOL`), so the result equals
the per-row fits to rounding.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..kernels import window_weight
from .estimate import FitSettings
from .grid_filter import UNIFORM_RTOL
from .window1d import WindowWeights, corrected_weights_1d, nested_weights_1d
from .windows import TAPER

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

EPS = np.finfo(np.float64).eps

FILTER_RTOL = 1e-9
"""Largest relative difference of a pilot's filters taken at its first, middle and last
interior nodes."""

MIN_NODES = 64
"""Fewer interior queries than this are not worth the filter's set-up."""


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
