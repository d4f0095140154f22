"""Binned pseudo-particles for the noisy ladders' wide windows.

A local fit whose window holds ``m`` particles costs ``O(m p)``; the noisy
selectors score every probe on a ladder that reaches half the span, so at
``n = 1e5`` most of their work is windows of ``1e4 .. 1e5`` particles, and the
cost grows as ``n``.  A window that holds thousands of particles does not need
them one by one: ``b`` consecutive particles merged into one pseudo-particle at
their centroid, with their summed count and mean sample,

.. math::

    c_B = \\sum_{j \\in B} c_j, \\quad
    \\bar x_B = \\frac{\\sum_{j \\in B} c_j x_j}{c_B}, \\quad
    \\bar f_B = \\frac{\\sum_{j \\in B} c_j f_j}{c_B},

form a data set on which the count-weighted fit (weight ``W_j c_j``, variance
``\\sigma^2 / c_B``) is a local polynomial fit in its own right: the binned
local polynomial regression of Fan and Marron (1994).  Its estimate differs from
the full fit's by the bin's smoothing, ``\\bar f_B - f(\\bar x_B) \\approx
f'' \\operatorname{var}_B / 2``, which a resolved fit turns into
``\\operatorname{var}_B f^{(5)} / 2``: with at least :data:`BIN_POINTS`
pseudo-particles per window the two agree to about 1e-2 of the estimate's
standard error at the levels Lepskii's rule can accept (measured:
docs/measurements.md), and the stochastic errors to 0.5%.

Only the noisy ladders use it (their comparisons are in units of the standard
error); exact data and every fitted model use the particles themselves.  The
first and last particles stay alone, so the binned data keep the span, the ends
and the cap ``h <= span / 2`` of the particles.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from .estimate import FitSettings, LocalEstimate
from .window1d import corrected_1d, window_bounds

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

BIN_POINTS = 512
"""Fewest pseudo-particles a binned window holds: a window of ``m`` particles is
binned by the largest power of two ``b`` with ``m / b >= BIN_POINTS``."""


def bin_consecutive(
    x: FloatArray, f: FloatArray, counts: FloatArray | None, factor: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Merge runs of ``factor`` consecutive particles; the first and last stay alone.

    Parameters
    ----------
    x, f : ndarray (n,), (n, k)
        Sorted distinct positions and samples.
    counts : ndarray (n,) or None
        Multiplicities (``None``: all 1).
    factor : int
        Particles per pseudo-particle (the last run may be shorter).

    Returns
    -------
    x_b, f_b, c_b : ndarray (m,), (m, k), (m,)
        Centroids (in local coordinates from each run's first particle, so no
        large offset is summed), count-weighted mean samples and summed counts.
    """
    n = len(x)
    c = np.ones(n) if counts is None else np.asarray(counts, dtype=np.float64)
    starts = np.r_[0, np.arange(1, n - 1, factor), n - 1] if n > 2 else np.arange(n)
    run = np.repeat(np.arange(len(starts)), np.diff(np.r_[starts, n]))
    c_b = np.add.reduceat(c, starts)
    offset = np.add.reduceat(c * (x - x[starts][run]), starts) / c_b
    x_b = x[starts] + offset
    f_b = np.add.reduceat(c[:, None] * f, starts, axis=0) / c_b[:, None]
    x_b[0], x_b[-1] = x[0], x[-1]
    return x_b, f_b, c_b


@dataclass
class BinnedLadder:
    """The particles and their binned levels, built on demand and kept for reuse.

    Attributes
    ----------
    x, f : ndarray (n,), (n, k)
        Sorted distinct positions and samples.
    counts : ndarray (n,) or None
        Multiplicities of merged duplicates.
    """

    x: FloatArray
    f: FloatArray
    counts: FloatArray | None = None
    _levels: dict[int, tuple[FloatArray, FloatArray, FloatArray]] = field(
        default_factory=dict, repr=False
    )

    def level(self, factor: int) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The data binned by ``factor`` (cached)."""
        if factor not in self._levels:
            self._levels[factor] = bin_consecutive(self.x, self.f, self.counts, factor)
        return self._levels[factor]

    def factors(self, queries: FloatArray, h: FloatArray) -> IntArray:
        """Per query, the binning factor of its window (1: the particles themselves)."""
        lo, hi, _ = window_bounds(self.x, queries, np.minimum(h, 0.5 * (self.x[-1] - self.x[0])))
        ratio = np.maximum((hi - lo) / BIN_POINTS, 1.0)
        return (2 ** np.floor(np.log2(ratio))).astype(np.intp)

    def fit(
        self,
        queries: FloatArray,
        h: float | FloatArray,
        fit: FitSettings,
        orders: tuple[int, ...] = (3,),
        need_norm: bool = True,
        share_grid: bool = False,
    ) -> LocalEstimate:
        """:func:`~sph3learn.local.window1d.corrected_1d`, each window on its binned level.

        Queries whose windows hold fewer than ``2 BIN_POINTS`` particles are
        fitted on the particles (with ``share_grid`` as asked); the others on
        the level of :meth:`factors`, count-weighted.
        """
        hq = np.broadcast_to(np.asarray(h, dtype=np.float64), (len(queries),))
        factor = self.factors(queries, hq)
        levels = np.unique(factor)
        if len(levels) == 1 and levels[0] == 1:
            return corrected_1d(
                self.x, self.f, queries, hq, self._with(fit, self.counts), orders,
                need_norm, share_grid,
            )  # fmt: skip
        Q, T, k = len(queries), len(orders), self.f.shape[1]
        values = np.empty((Q, T, k))
        norm = np.empty((Q, T))
        rounding = np.empty((Q, T, k))
        reach = np.empty(Q)
        rcond = np.empty(Q)
        for b in levels:
            rows = np.flatnonzero(factor == b)
            if b == 1:
                xb, fb, cb = self.x, self.f, self.counts
            else:
                xb, fb, cb = self.level(int(b))
            r = corrected_1d(
                xb, fb, queries[rows], hq[rows], self._with(fit, cb), orders, need_norm,
                share_grid and b == 1,
            )  # fmt: skip
            values[rows] = r.values
            if need_norm:
                assert r.weight_norm is not None and r.rounding is not None
                norm[rows], rounding[rows] = r.weight_norm, r.rounding
            assert r.reach is not None and r.rcond is not None
            reach[rows], rcond[rows] = r.reach, r.rcond
        if not need_norm:
            norm.fill(np.nan)
            rounding.fill(np.nan)
        return LocalEstimate(values, norm, rounding, reach, rcond)

    @staticmethod
    def _with(fit: FitSettings, counts: FloatArray | None) -> FitSettings:
        return fit if counts is fit.counts else replace(fit, counts=counts)
