"""Neighbour windows, padded into rectangular blocks, and query chunking.

In 1-D the particles are sorted, so the neighbours of any interval are a
contiguous index range found with two ``searchsorted`` calls; no tree and no
Python lists are involved.  A block of queries becomes a rectangular
``(n_queries, width)`` index array with a validity mask, which the schemes
reduce with vectorised NumPy.  Memory is bounded by :func:`chunks`.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

DEFAULT_BLOCK = 1 << 21
"""Target number of (query, neighbour) pairs per chunk: ~16 MiB per float array."""


def interval_bounds(
    x_sorted: FloatArray, left: FloatArray, right: FloatArray
) -> tuple[IntArray, IntArray]:
    """Index range ``[lo, hi)`` of the sorted particles inside each ``[left, right]``."""
    lo = np.searchsorted(x_sorted, left, side="left")
    hi = np.searchsorted(x_sorted, right, side="right")
    return lo, hi


def padded_windows(
    lo: IntArray, hi: IntArray, n: int, stride: IntArray | None = None
) -> tuple[IntArray, NDArray[np.bool_]]:
    """Rectangular ``(Q, width)`` particle indices for the ranges ``[lo, hi)``.

    Parameters
    ----------
    lo, hi : ndarray of int
        Half-open index ranges, one per query.
    n : int
        Number of particles (indices are clipped to ``n - 1``).
    stride : ndarray of int, optional
        Take every ``stride``-th particle of each range (thinning).

    Returns
    -------
    index : ndarray of shape (Q, width)
        Particle indices, padded with valid indices.
    valid : ndarray of bool, shape (Q, width)
        True where the index belongs to the range.
    """
    step = np.ones_like(lo) if stride is None else stride
    count = (hi - lo + step - 1) // step
    width = max(int(count.max()) if len(count) else 0, 1)
    col = np.arange(width)
    index = lo[:, None] + col[None, :] * step[:, None]
    valid = col[None, :] < count[:, None]
    np.minimum(index, n - 1, out=index)
    return index, valid


def chunks(n_items: int, per_item: int, block: int = DEFAULT_BLOCK) -> Iterator[slice]:
    """Slices of ``range(n_items)`` holding about ``block / per_item`` items each."""
    size = max(1, block // max(1, per_item))
    for start in range(0, n_items, size):
        yield slice(start, min(start + size, n_items))


def nearest_index(x_sorted: FloatArray, points: FloatArray) -> IntArray:
    """Index of the sorted particle nearest to each point."""
    j = np.clip(np.searchsorted(x_sorted, points), 1, len(x_sorted) - 1)
    left_closer = (points - x_sorted[j - 1]) <= (x_sorted[j] - points)
    return np.where(left_closer, j - 1, j)
