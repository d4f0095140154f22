"""Fit-time and query-time checks of a fitted scheme, one wording per kind of warning.

Every face reaches these through :func:`sph3learn.schemes.model.fit_model` and
:class:`~sph3learn.schemes.model.Model`; none re-implements them.

* duplicates: samples at a repeated position are averaged (a warning with counts);
* gaps: a fit next to a wide gap that weights the other side (a warning); a
  query with no particle within its window inside a gap (a ``ValueError``);
* span: a user ``h`` whose windows hold every particle (one global polynomial).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..exceptions import Sph3learnWarning
from ..local.gaps import queries_in_gaps
from ..local.windows import TAPER
from ..particles import ParticleSet

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

MIN_DISTINCT = 4
"""A third derivative needs at least four distinct x values (the cubic through them)."""
MAX_GAP_CHECKS = 32
"""Gaps whose edges are checked for windows reaching across (the widest first)."""


def warn_duplicates(merged: int, rows: int, repeated: int, stacklevel: int = 3) -> None:
    """The duplicates' warning of every face: ``merged`` of ``rows`` samples repeat a
    position (``repeated`` positions occur more than once) and were averaged.

    Parameters
    ----------
    merged : int
        Samples merged into another's position.
    rows : int
        Samples given.
    repeated : int
        Positions that occur more than once.
    stacklevel : int
        Passed to :func:`warnings.warn`.
    """
    warnings.warn(
        f"{merged} of {rows} samples repeat the position of another ({repeated} positions "
        "occur more than once); each position's samples were averaged and weighted by their "
        "count. Aggregate them yourself (e.g. df.groupby(x).mean()) to choose otherwise",
        Sph3learnWarning,
        stacklevel=stacklevel,
    )


def warn_merged(particles: ParticleSet) -> None:
    """:func:`warn_duplicates` for a particle set whose repeated positions were merged."""
    counts = particles.counts
    repeated = int(np.sum(counts > 1)) if counts is not None else 0
    warn_duplicates(particles.n_merged, particles.n_rows, repeated)


def reaches_across(parts: list[Any], x: FloatArray, gaps: IntArray) -> NDArray[np.bool_]:
    """Per gap ``i``: whether the fit at ``x[i]`` or ``x[i + 1]`` weights the other side.

    Direct fits at the gap's two edge particles, after any widening, for each of
    ``parts`` (the scheme, or each group of columns that chose differently).

    Parameters
    ----------
    parts : list of Scheme
        Schemes with ``weights``.
    x : ndarray (n,)
        Sorted distinct positions.
    gaps : ndarray of int
        Gap indices (``x[i]`` to ``x[i + 1]``).

    Returns
    -------
    ndarray of bool, one per gap
    """
    queries = np.concatenate([x[gaps], x[gaps + 1]])[:, None]
    order = np.array([3])
    across = np.zeros(len(gaps), dtype=bool)
    for part in parts:
        try:
            W = part.weights(queries, order).matrix().tocsr()
        except (ValueError, NotImplementedError):
            continue
        for row in range(len(queries)):  # at most 2 * MAX_GAP_CHECKS rows
            span = slice(W.indptr[row], W.indptr[row + 1])
            cols = W.indices[span][W.data[span] != 0]
            g = row % len(gaps)
            side = cols > gaps[g] if row < len(gaps) else cols <= gaps[g]
            across[g] |= bool(np.any(side))
    return across


def warn_bridged_gaps(parts: list[Any], x: FloatArray, gaps: IntArray) -> None:
    """Warn when fits next to a gap (``x[i]`` to ``x[i + 1]``, ``i`` in ``gaps``) use the
    particles on its other side: the reach ``h``, or a window widened to be solvable.

    Parameters
    ----------
    parts : list of Scheme
        The scheme, or its groups of columns.
    x : ndarray (n,)
        Sorted distinct positions.
    gaps : ndarray of int
        Wide gaps (:func:`sph3learn.local.gaps.wide_gaps`).
    """
    widest = gaps[np.argsort(x[gaps] - x[gaps + 1], kind="stable")[:MAX_GAP_CHECKS]]
    bridged = widest[reaches_across(parts, x, widest)]
    if not bridged.size:
        return
    i = int(bridged[np.argmax(x[bridged + 1] - x[bridged])])
    a, b = float(x[i]), float(x[i + 1])
    median = float(np.median(np.diff(x)))
    warnings.warn(
        f"x has {bridged.size} gap(s) that the local fits reach across: the widest from "
        f"{a:.6g} to {b:.6g} (width {b - a:.4g}, {(b - a) / median:.0f}x the median spacing); "
        "estimates near it rest on a polynomial bridging the gap (h, or a window widened to "
        "be solvable, reaches the other side). If the two sides are separate records, fit "
        "each on its own, or pass a smaller h",
        Sph3learnWarning,
        stacklevel=2,
    )


def check_gap_queries(x: FloatArray, q: FloatArray, reach: Any, gaps: IntArray | None) -> None:
    """Refuse 1-D queries with no particle within their window inside a gap of x.

    Gaps are the spacings over :data:`~sph3learn.local.gaps.GAP_RATIO` times the
    median (found at fit); elsewhere a window too short for its fit is widened.

    Parameters
    ----------
    x : ndarray (n,)
        Sorted distinct positions.
    q : ndarray (Q,)
        Queries.
    reach : float or ndarray (Q,)
        Each query's half-width.
    gaps : ndarray of int or None
        The fit's wide gaps.

    Raises
    ------
    ValueError
        Naming the first such query and its gap.
    """
    if gaps is None or not gaps.size:
        return
    inside = queries_in_gaps(x, q, reach, gaps)
    if inside.size:
        first = float(q[inside[0]])
        right = int(np.searchsorted(x, first))
        a, b = float(x[right - 1]), float(x[right])
        h_first = float(reach if np.ndim(reach) == 0 else reach[inside[0]])
        raise ValueError(
            f"{inside.size} of {len(q)} queries lie in a gap of the data: x={first:.6g} "
            f"(query {int(inside[0])}) has no particle within h={h_first:.4g}, "
            f"inside the gap from {a:.6g} to {b:.6g} (width {b - a:.4g}); sph3learn never "
            "extrapolates across a gap: drop those queries, or pass a larger h"
        )


def warn_span(h: float, particles: ParticleSet, unit: str | None = None) -> None:
    """Warn when a user's 1-D ``h`` makes every window hold every particle.

    The support of a window is ``TAPER h`` either side of its centre; once
    ``h`` reaches the data's span over ``TAPER`` every fit weights all the
    data and the estimate is one global polynomial of degree ``p`` (its f'''
    a polynomial of degree ``p - 3`` in x), not a local one.

    Parameters
    ----------
    h : float
        The user's half-width (in the units of ``x``).
    particles : ParticleSet
        The fitted 1-D particles.
    unit : str or None
        Time unit of ``x``, for the message.
    """
    span = float(particles.upper[0] - particles.lower[0])
    if span <= 0 or TAPER * h < span:
        return
    suffix = f" {unit}" if unit else ""
    warnings.warn(
        f"h={h:.4g}{suffix} reaches across the whole data (span {span:.4g}{suffix}): every "
        "window holds every particle, so the fit is one global polynomial, not a local "
        f"one; pass an h well below the span, e.g. h={span / 10:.3g}{suffix}, or h='auto'",
        Sph3learnWarning,
        stacklevel=2,
    )
