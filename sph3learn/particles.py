"""The fitted particle set: sorted positions, merged duplicates, lazy extras.

A :class:`ParticleSet` holds what every scheme shares.  What only some schemes
need is built on first use and cached: the particle volumes (CSPM), the
uniform-grid description (gridded schemes) and the ``scipy.spatial`` KD-tree
(N-D neighbour search).  Nothing is computed that the chosen scheme and the
queried points do not require.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

FloatArray = NDArray[np.float64]

GRID_RTOL = 1e-9
"""A 1-D particle set is a uniform grid when every ``|x_i - (x_0 + i dx)|`` is at
most ``GRID_RTOL * dx`` (plus a few ulps of ``|x|``)."""


@dataclass(frozen=True)
class UniformGrid:
    """``x_i = start + i * step`` for ``i = 0 .. size - 1``."""

    start: float
    step: float
    size: int

    def tolerance(self, at: FloatArray | float) -> FloatArray | float:
        """Absolute tolerance for matching a coordinate to a node of this grid."""
        return GRID_RTOL * self.step + 4 * np.finfo(float).eps * np.abs(at)


def grid_deviation(values: FloatArray, start: float, step: float, first: int) -> float:
    """``max_i |values[i] - (start + (first + i) step)|``, in cache-sized blocks.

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


def _merge_duplicates(
    x: FloatArray, values: list[FloatArray | None]
) -> tuple[FloatArray, list[FloatArray | None], FloatArray | None]:
    """Average the values of particles with identical sorted 1-D positions.

    Returns the distinct positions, the averaged values and the multiplicity of
    each merged particle (``None`` when nothing was merged).
    """
    new = np.empty(len(x), dtype=bool)
    new[0] = True
    np.not_equal(x[1:], x[:-1], out=new[1:])
    n_unique = int(new.sum())
    if n_unique == len(x):
        return x, values, None
    group = np.cumsum(new) - 1
    counts = np.bincount(group, minlength=n_unique).astype(np.float64)
    merged: list[FloatArray | None] = []
    for v in values:
        if v is None:
            merged.append(None)
            continue
        flat = v.reshape(len(x), -1)
        sums = np.zeros((n_unique, flat.shape[1]))
        np.add.at(sums, group, flat)
        merged.append((sums / counts[:, None]).reshape((n_unique,) + v.shape[1:]))
    return x[new], merged, counts


class ParticleSet:
    """Particles ``(x_j, f_j)`` sorted along x (1-D), with lazily built extras.

    Parameters
    ----------
    x : ndarray of shape (n, d)
        Finite positions.
    f : ndarray of shape (n,) or (n, k)
        Finite samples.
    df, d2f : ndarray of shape like ``f``, optional
        Supplied f' and f'' (1-D only), used as given by the CSPM scheme.

    Notes
    -----
    In 1-D the particles are sorted (a sort is skipped when the input already
    is) and exact duplicate positions are merged by averaging their samples,
    which is the least-squares value for replicated measurements.  In N-D exact
    duplicate points are merged the same way.  ``n_merged`` records how many
    particles were folded into others and ``counts`` the multiplicity of each
    (``None`` without duplicates): the corrected scheme weights a merged
    particle by its count, so merging changes nothing but the rounding.
    """

    def __init__(
        self,
        x: FloatArray,
        f: FloatArray,
        df: FloatArray | None = None,
        d2f: FloatArray | None = None,
    ) -> None:
        self.dim = x.shape[1]
        extras: list[FloatArray | None] = [f, df, d2f]
        if self.dim == 1:
            xs = x[:, 0]
            increasing = len(xs) < 2 or bool(np.all(xs[1:] > xs[:-1]))  # sorted, distinct
            if not increasing:
                if not bool(np.all(xs[1:] >= xs[:-1])):
                    order = np.argsort(xs, kind="stable")
                    xs = xs[order]
                    extras = [None if v is None else v[order] for v in extras]
                xs, extras, self.counts = _merge_duplicates(xs, extras)
            else:
                self.counts = None
            self.n_merged = 0 if self.counts is None else len(x) - len(xs)
            self.x = xs[:, None]
        else:
            uniq, inverse, counts = np.unique(x, axis=0, return_inverse=True, return_counts=True)
            self.n_merged = len(x) - len(uniq)
            self.counts = counts.astype(np.float64) if self.n_merged else None
            if self.n_merged:
                inverse = inverse.ravel()
                merged: list[FloatArray | None] = []
                for v in extras:
                    if v is None:
                        merged.append(None)
                        continue
                    flat = v.reshape(len(x), -1)
                    sums = np.zeros((len(uniq), flat.shape[1]))
                    np.add.at(sums, inverse, flat)
                    merged.append((sums / counts[:, None]).reshape((len(uniq),) + v.shape[1:]))
                extras = merged
                self.x = uniq
            else:
                self.x = x
        self.f, self.df, self.d2f = extras
        self.n = len(self.x)
        if self.dim == 1:  # sorted: the ends are the bounds
            self.lower, self.upper = self.x[0].copy(), self.x[-1].copy()
        else:
            self.lower = self.x.min(axis=0)
            self.upper = self.x.max(axis=0)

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
        """1-D Voronoi cell lengths ``dx_j``, used by CSPM eqs. (16)-(17).

        Interior cells span the midpoints to both neighbours,
        ``dx_j = (x_{j+1} - x_{j-1}) / 2``; the end cells stop at the end
        particles, ``dx_0 = (x_1 - x_0)/2``, so the cells tile ``[x_0, x_{n-1}]``.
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
    def mean_spacing(self) -> float:
        """Mean inter-particle spacing ``(volume / n)^(1/d)`` of the bounding box."""
        span = np.where(self.upper > self.lower, self.upper - self.lower, 1.0)
        return float(np.prod(span) ** (1.0 / self.dim) / max(self.n - 1, 1) ** (1.0 / self.dim))
