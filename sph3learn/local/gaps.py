"""Gaps in 1-D particle positions: where they are, and which queries fall in one.

A window of half-width ``h`` centred at a query ``q`` holds no particle when the
nearest particle on each side is farther than ``h``: ``q`` then lies in a gap
wider than the window, and any estimate there would be an extrapolation across
it.  Separately, a gap much wider than the typical spacing that a window does
reach across joins data that may not belong to one smooth function (two bursts
of a log an hour apart): estimates near it rest on a polynomial bridging it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

GAP_RATIO = 50.0
"""A spacing this many times the median spacing is a gap (i.i.d. uniform positions
reach about 23x at 1e7 particles, so only a real hole in the data counts)."""


def wide_gaps(x: FloatArray, ratio: float = GAP_RATIO) -> IntArray:
    """Indices ``i`` of sorted ``x`` with ``x[i+1] - x[i] > ratio * median spacing``.

    Examples
    --------
    >>> wide_gaps(np.r_[np.arange(10.0), np.arange(100.0, 110.0)]).tolist()
    [9]
    """
    if len(x) < 3:
        return np.zeros(0, dtype=np.intp)
    dx = np.diff(x)
    typical = float(np.median(dx))
    if typical <= 0:
        positive = dx[dx > 0]
        typical = float(np.median(positive)) if positive.size else 0.0
    if typical <= 0:
        return np.zeros(0, dtype=np.intp)
    return np.flatnonzero(dx > ratio * typical)


def queries_in_gaps(
    x: FloatArray, queries: FloatArray, reach: FloatArray | float, gaps: IntArray | None = None
) -> IntArray:
    """Indices of ``queries`` with no particle of sorted ``x`` within ``reach`` of them.

    With ``gaps`` (from :func:`wide_gaps`), only queries inside one of those
    gaps count.  ``O(Q log n)``: one binary search per query, never a pass over ``x``.

    Examples
    --------
    >>> x = np.r_[np.arange(10.0), np.arange(100.0, 110.0)]
    >>> queries_in_gaps(x, np.array([5.0, 12.0, 50.0, 98.0]), 3.0).tolist()
    [2]
    >>> queries_in_gaps(x, np.array([4.5, 50.0]), 0.1, wide_gaps(x)).tolist()
    [1]
    """
    right = np.clip(np.searchsorted(x, queries), 1, len(x) - 1)
    left_gap = queries - x[right - 1]
    right_gap = x[right] - queries
    empty = (left_gap > reach) & (right_gap > reach)
    if gaps is not None:
        empty &= np.isin(right - 1, gaps)
    return np.flatnonzero(empty)
