"""Neighbour windows, padded into rectangular blocks; chunking; the one widen loop.

In 1-D the particles are sorted, so the neighbours of any interval are a
contiguous index range found with two ``searchsorted`` calls; no tree and no
Python lists are involved.  A block of queries becomes a rectangular
``(n_queries, width)`` index array with a validity mask, which the schemes
reduce with vectorised NumPy.  Memory is bounded by :func:`chunks`.

Every neighbourhood (1-D window, ``K`` nearest, ball) that is too small or
singular for its fit is widened by :func:`widen_until_solvable`, the engine's
one widen loop, with the constants below shared by every dimension.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .basis import RCOND_FLOOR, RCOND_MIN

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

DEFAULT_BLOCK = 1 << 21
"""Target number of (query, neighbour) pairs per chunk: ~16 MiB per float array."""

QUERY_BLOCK = 1 << 16
"""Queries per chunk of the anchored Taylor evaluation (bounds its temporaries)."""

TAPER = 1.5
"""Support radius of the window weight over the neighbourhood's reach: the
farthest neighbour keeps ``W(1/TAPER) > 0``, so the end particles still count;
a larger ``TAPER`` flattens the weight over the reach (measured:
docs/measurements.md).  In 1-D the reach is ``h``; in N-D it is the distance to
the ``K``-th neighbour, or the ball radius."""

WIDEN_FACTOR = 1.5
"""A neighbourhood too small or singular for its fit is retried with its reach
(1-D ``h``, ``K``, or the ball radius) multiplied by this factor."""


def widen_until_solvable(
    reach: FloatArray,
    cap: float,
    fit: Callable[[IntArray], FloatArray],
    describe: Callable[[int, float], str],
    integer: bool = False,
) -> FloatArray:
    """Fit every point, widening the singular ones until solvable; return each ``rcond``.

    Parameters
    ----------
    reach : ndarray (P,)
        Each point's neighbourhood reach, updated in place to the one used.
    cap : float
        Largest reach (half the span in 1-D, ``n`` neighbours, the data's
        diameter); a point still singular there is an error.
    fit : callable
        ``fit(points)`` fits the given point indices at ``reach[points]``,
        stores their results and returns their ``rcond``.
    describe : callable
        ``describe(point, rcond)``: the ``ValueError`` text for a point that
        stays singular at ``cap``.
    integer : bool
        Round the widened reach up (neighbour counts).

    Returns
    -------
    ndarray (P,)
        ``rcond`` of each point's final fit.

    Raises
    ------
    ValueError
        When a point is singular even at ``cap``.
    """
    rcond = np.zeros(len(reach))
    todo = np.arange(len(reach))
    while len(todo):
        rcond[todo] = fit(todo)
        bad = todo[rcond[todo] < RCOND_MIN]
        at_cap = reach[bad] >= cap
        # at the cap no wider window exists: a fit solvable to RCOND_FLOOR is kept
        # (a polynomial through a few points), below it the point is an error
        stuck = bad[at_cap & (rcond[bad] < RCOND_FLOOR)]
        if len(stuck):
            q = int(stuck[0])
            raise ValueError(describe(q, float(rcond[q])))
        bad = bad[~at_cap]
        wider = reach[bad] * WIDEN_FACTOR
        reach[bad] = np.minimum(np.ceil(wider) if integer else wider, cap)
        todo = bad
    return rcond


def interval_bounds(
    x_sorted: FloatArray, left: FloatArray, right: FloatArray
) -> tuple[IntArray, IntArray]:
    """Index range ``[lo, hi)`` of the sorted particles inside each ``[left, right]``.

    Parameters
    ----------
    x_sorted : ndarray (n,)
        Sorted positions.
    left, right : ndarray (Q,)
        Closed intervals.

    Returns
    -------
    lo, hi : ndarray (Q,) of int
        Half-open index ranges.
    """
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
    """Slices of ``range(n_items)`` holding about ``block / per_item`` items each.

    Parameters
    ----------
    n_items : int
        Items to split.
    per_item : int
        Cost (array entries) of one item.
    block : int
        Target cost per chunk.

    Yields
    ------
    slice
        Consecutive, at least one item each.
    """
    size = max(1, block // max(1, per_item))
    for start in range(0, n_items, size):
        yield slice(start, min(start + size, n_items))


def nearest_index(x_sorted: FloatArray, points: FloatArray) -> IntArray:
    """Index of the sorted particle nearest to each point.

    Parameters
    ----------
    x_sorted : ndarray (n,)
        Sorted positions, ``n >= 2``.
    points : ndarray (Q,)
        Points to match.

    Returns
    -------
    ndarray (Q,) of int
        The nearest particle (the left one on a tie).
    """
    j = np.clip(np.searchsorted(x_sorted, points), 1, len(x_sorted) - 1)
    left_closer = (points - x_sorted[j - 1]) <= (x_sorted[j] - points)
    return np.where(left_closer, j - 1, j)


@dataclass(frozen=True)
class WindowFrame:
    """A block of padded 1-D windows and their two frames.

    The window weight of neighbour ``j`` is ``W(|x_j - centre| / scale)``; the
    basis coordinate is ``(x_j - mid) / rad``, with ``[mid - rad, mid + rad]``
    the span of the neighbours present, so that it fills ``[-1, 1]`` at the
    ends too.

    Attributes
    ----------
    index, valid : ndarray (Q, m)
        Neighbour indices and their mask.
    centre, scale : ndarray (Q,)
        Window frame.
    mid, rad : ndarray (Q,)
        Basis frame.
    """

    index: IntArray
    valid: NDArray[np.bool_]
    centre: FloatArray
    scale: FloatArray
    mid: FloatArray
    rad: FloatArray


@dataclass(frozen=True)
class WindowRanges:
    """A block of 1-D windows as index ranges, unpadded, with the frames of :class:`WindowFrame`.

    Window ``q`` holds the particles ``lo[q] + i * stride[q]`` for
    ``0 <= i < count[q]``.  Ragged consumers (:mod:`sph3learn.local.moments1d`)
    read these ``sum(count)`` particles only, where a padded block reads
    ``Q * max(count)``.

    Attributes
    ----------
    lo, count, stride : ndarray (Q,) of int
        First particle, number of particles and step of each window.
    centre, scale : ndarray (Q,)
        Window frame.
    mid, rad : ndarray (Q,)
        Basis frame.
    """

    lo: IntArray
    count: IntArray
    stride: IntArray
    centre: FloatArray
    scale: FloatArray
    mid: FloatArray
    rad: FloatArray
