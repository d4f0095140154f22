"""The fitted particle set: sorted positions, merged duplicates, lazy extras.

A :class:`ParticleSet` holds what every scheme shares.  What only some schemes
need is built on first use and cached: the particle volumes (CSPM), the
uniform-grid description (gridded schemes) and the ``scipy.spatial`` KD-tree
(N-D neighbour search).  Nothing is computed that the chosen scheme and the
queried points do not require.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray
from scipy import sparse
from scipy.spatial import cKDTree

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

GRID_RTOL = 1e-9
"""A 1-D particle set is a uniform grid when every ``|x_i - (x_0 + i dx)|`` is at
most ``GRID_RTOL * dx`` (plus a few ulps of ``|x|``)."""


@dataclass(frozen=True)
class UniformGrid:
    """A uniform 1-D grid, ``x_i = start + i * step`` for ``i = 0 .. size - 1``.

    Parameters
    ----------
    start : float
        First node.
    step : float
        Spacing ``dx`` (positive).
    size : int
        Number of nodes.
    """

    start: float
    step: float
    size: int

    def tolerance(self, at: FloatArray | float) -> FloatArray | float:
        """Absolute tolerance for matching a coordinate to a node of this grid.

        Parameters
        ----------
        at : float or ndarray
            Coordinates to be matched.

        Returns
        -------
        float or ndarray
            ``GRID_RTOL * step + 4 eps |at|``, the shape of ``at``.
        """
        return GRID_RTOL * self.step + 4 * np.finfo(float).eps * np.abs(at)


def grid_deviation(values: FloatArray, start: float, step: float, first: int) -> float:
    """``max_i |values[i] - (start + (first + i) step)|``, in cache-sized blocks.

    Parameters
    ----------
    values : ndarray (m,)
        Coordinates to compare with the grid.
    start, step : float
        The grid ``start + i * step``.
    first : int
        Grid index of ``values[0]``.

    Returns
    -------
    float
        The largest deviation; NaN if ``values`` holds a NaN.

    Examples
    --------
    >>> grid_deviation(np.array([0.0, 0.5, 1.0]), 0.0, 0.5, 0)
    0.0
    """
    block = 1 << 16
    worst = 0.0
    buffer = np.empty(min(block, len(values)))
    for lo in range(0, len(values), block):
        chunk = values[lo : lo + block]
        ideal = buffer[: len(chunk)]
        ideal[:] = np.arange(first + lo, first + lo + len(chunk), dtype=np.float64)
        ideal *= step
        ideal += start
        ideal -= chunk
        worst = max(worst, float(np.abs(ideal, out=ideal).max()))
        if not worst <= worst:  # NaN
            return float("nan")
    return worst


def _average(values: FloatArray | None, group: IntArray, counts: FloatArray) -> FloatArray | None:
    """Mean of ``values`` over the rows of each group (``group[i]`` is row ``i``'s group)."""
    if values is None:
        return None
    flat = values.reshape(len(group), -1)
    sums = np.zeros((len(counts), flat.shape[1]))
    np.add.at(sums, group, flat)
    return (sums / counts[:, None]).reshape((len(counts),) + values.shape[1:])


def merge_duplicates(x: FloatArray) -> tuple[IntArray | None, IntArray | None, FloatArray | None]:
    """The one duplicate merge of every face: ``(order, group, counts)`` for points ``x (n, d)``.

    Parameters
    ----------
    x : ndarray (n, d)
        Finite positions.

    Returns
    -------
    order : ndarray (n,) of int or None
        Sorting permutation (1-D only).
    group : ndarray (n,) of int or None
        Merged particle of each point after ``order``.
    counts : ndarray of float or None
        Multiplicity of each merged particle.

    Notes
    -----
    ``order`` sorts 1-D points (``None`` when they already are, or in N-D, where
    the input order is kept unless points repeat); ``group[i]`` is the merged
    particle of the ``i``-th point *after* ``order``; ``counts`` the multiplicity
    of each merged particle.  ``group`` and ``counts`` are ``None`` when every
    point is distinct.  Merged samples are averaged, which is the least-squares
    value of replicated measurements, and the corrected scheme weights a merged
    particle by its count, so the merge changes nothing but the rounding.
    """
    if x.shape[1] == 1:
        xs = x[:, 0]
        if len(xs) < 2 or bool(np.all(xs[1:] > xs[:-1])):  # sorted and distinct
            return None, None, None
        order = None if bool(np.all(xs[1:] >= xs[:-1])) else np.argsort(xs, kind="stable")
        if order is not None:
            xs = xs[order]
        new = np.empty(len(xs), dtype=bool)
        new[0] = True
        np.not_equal(xs[1:], xs[:-1], out=new[1:])
        if new.all():
            return order, None, None
        group = np.cumsum(new) - 1
        return order, group, np.bincount(group).astype(np.float64)
    _, inverse, counts = np.unique(x, axis=0, return_inverse=True, return_counts=True)
    if len(counts) == len(x):
        return None, None, None
    return None, inverse.ravel(), counts.astype(np.float64)


class ParticleSet:
    """Particles ``(x_j, f_j)``: sorted along x in 1-D, duplicates merged, extras built lazily.

    Parameters
    ----------
    x : ndarray of shape (n, d)
        Finite positions.
    f : ndarray of shape (n,) or (n, k)
        Finite samples (stored as ``(n, k)``; ``single_output`` records a 1-D ``f``).
    df, d2f : ndarray of shape like ``f``, optional
        Supplied f' and f'' (1-D only), used as given by the CSPM scheme.

    Notes
    -----
    Exact duplicate positions are merged once, here, for every ``d`` and every
    face (:func:`merge_duplicates`): their samples are averaged and ``counts``
    holds each particle's multiplicity (``None`` without duplicates).
    :meth:`row_matrix` maps samples given per input row to the particles, so
    that a weight matrix over the particles becomes one over the input rows.
    The positions are copied: a fitted model owns its data.
    """

    def __init__(
        self,
        x: FloatArray,
        f: FloatArray,
        df: FloatArray | None = None,
        d2f: FloatArray | None = None,
    ) -> None:
        self.dim = x.shape[1]
        self.n_rows = len(x)
        self.single_output = f.ndim == 1
        cols = lambda v: None if v is None else v.reshape(len(x), -1)  # noqa: E731
        extras: list[FloatArray | None] = [cols(f), cols(df), cols(d2f)]
        self.order, self.group, self.counts = merge_duplicates(x)
        if self.order is not None:
            x = x[self.order]
            extras = [None if v is None else v[self.order] for v in extras]
        if self.group is not None:
            assert self.counts is not None
            starts = np.zeros(len(self.counts), dtype=np.intp)
            starts[self.group[::-1]] = np.arange(len(x))[::-1]  # first row of each group
            x = x[starts]
            extras = [_average(v, self.group, self.counts) for v in extras]
        else:
            x = np.array(x, copy=True)
            extras = [None if v is None else np.array(v, copy=True) for v in extras]
        self.x = x
        self.f, self.df, self.d2f = extras
        self.n = len(self.x)
        self.n_merged = self.n_rows - self.n
        if self.dim == 1:  # sorted: the ends are the bounds
            self.lower, self.upper = self.x[0].copy(), self.x[-1].copy()
        else:
            self.lower = self.x.min(axis=0)
            self.upper = self.x.max(axis=0)

    def with_columns(self, columns: IntArray) -> ParticleSet:
        """The same particles with only the sample columns ``columns`` (positions shared).

        Parameters
        ----------
        columns : ndarray of int
            Column indices of ``f`` (and ``df``, ``d2f``).

        Returns
        -------
        ParticleSet
        """
        out = copy.copy(self)  # shares x, counts and any tree already built
        out.f = self.f[:, columns]
        out.df = None if self.df is None else self.df[:, columns]
        out.d2f = None if self.d2f is None else self.d2f[:, columns]
        out.single_output = False
        return out

    def with_samples(self, f: FloatArray) -> ParticleSet:
        """The same particles with samples ``f (n, k)`` (e.g. outliers clipped).

        Parameters
        ----------
        f : ndarray (n, k)
            New samples, one row per particle.

        Returns
        -------
        ParticleSet
        """
        out = copy.copy(self)
        out.f = f
        return out

    def with_positions(self, x1: FloatArray) -> ParticleSet:
        """The same samples at 1-D positions ``x1 (n,)`` (sorted; e.g. rounding undone).

        The bounds stay those of both position sets together, so a query at a
        given end is still inside the data.

        Parameters
        ----------
        x1 : ndarray (n,)
            New sorted distinct positions, one per particle.

        Returns
        -------
        ParticleSet
        """
        out = copy.copy(self)
        for cached in ("grid", "volumes", "tree", "mean_spacing"):
            out.__dict__.pop(cached, None)
        out.x = np.asarray(x1, dtype=np.float64).reshape(-1, 1).copy()
        out.lower = np.minimum(self.lower, out.x[0])
        out.upper = np.maximum(self.upper, out.x[-1])
        return out

    def row_matrix(self) -> sparse.csr_array | None:
        """Sparse ``A (n, n_rows)`` with ``A @ f_rows`` the particles' (merged, sorted) samples.

        Returns
        -------
        scipy.sparse.csr_array or None
            ``None`` when the particles are the rows in their order (nothing to map).
        """
        if self.order is None and self.group is None:
            return None
        rows = np.arange(self.n_rows) if self.order is None else self.order
        group = np.arange(self.n_rows) if self.group is None else self.group
        weight = np.ones(self.n_rows) if self.counts is None else 1.0 / self.counts[group]
        return sparse.csr_array((weight, (group, rows)), shape=(self.n, self.n_rows))

    @property
    def x1(self) -> FloatArray:
        """Sorted 1-D positions, shape ``(n,)``."""
        return self.x[:, 0]

    @cached_property
    def grid(self) -> UniformGrid | None:
        """The uniform grid the 1-D particles lie on, or ``None``; an O(n) check."""
        if self.dim != 1 or self.n < 3:
            return None
        xs = self.x1
        step = (xs[-1] - xs[0]) / (self.n - 1)
        if step <= 0:
            return None
        # one scalar tolerance (the largest |x| bounds every ulp term)
        tol = GRID_RTOL * step + 4 * np.finfo(float).eps * max(abs(xs[0]), abs(xs[-1]))
        if grid_deviation(xs, float(xs[0]), float(step), 0) <= tol:
            return UniformGrid(float(xs[0]), float(step), self.n)
        return None

    @cached_property
    def volumes(self) -> FloatArray:
        """1-D Voronoi cell lengths ``dx_j``, the ``Delta x_j`` of CSPM eqs. (16)-(17).

        Interior cells span the midpoints to both neighbours,
        ``dx_j = (x_{j+1} - x_{j-1}) / 2``; the end cells stop at the end
        particles, ``dx_0 = (x_1 - x_0)/2``, so the cells tile ``[x_0, x_{n-1}]``.

        Raises
        ------
        ValueError
            For a particle set of more than one dimension.
        """
        if self.dim != 1:
            raise ValueError("particle volumes are defined for 1-D particle sets only")
        xs = self.x1
        mid = 0.5 * (xs[1:] + xs[:-1])
        edges = np.concatenate(([xs[0]], mid, [xs[-1]]))
        return np.diff(edges)

    @cached_property
    def tree(self) -> cKDTree:
        """A ``scipy.spatial.cKDTree`` over the particles, built on first use."""
        return cKDTree(self.x)

    @cached_property
    def f_scale(self) -> FloatArray:
        """``max_j |f_j|`` per column, computed on first use (the rounding of exact samples)."""
        return np.max(np.abs(self.f), axis=0)

    @cached_property
    def mean_spacing(self) -> float:
        """Mean inter-particle spacing ``(volume / (n - 1))^(1/d)`` of the bounding box.

        Axes of zero extent count as length 1; in 1-D this is ``span / (n - 1)``.
        """
        span = np.where(self.upper > self.lower, self.upper - self.lower, 1.0)
        return float(np.prod(span) ** (1.0 / self.dim) / max(self.n - 1, 1) ** (1.0 / self.dim))
