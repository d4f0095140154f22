"""A smoothing length that varies along x: ``h(x)``, blended between knots.

A local choice of ``h`` (:mod:`sph3learn.selection.local`) is made at a few
knots ``x_i`` (the probes).  Between them ``log h`` is interpolated linearly,
so ``h(x)`` is continuous and positive, and beyond the outermost knots it is
held constant:

.. math:: \\log h(x) = (1 - t) \\log h_i + t \\log h_{i+1},
   \\qquad t = (x - x_i) / (x_{i+1} - x_i).

A window of half-width ``h(x)`` centred at ``x`` must not reach past a knot
``x_j`` further than that knot's own window: a knot that chose a small ``h_j``
found bias beyond it.  :meth:`HProfile.from_knots` therefore caps each knot's
value by ``min_j (h_j + |x_i - x_j| / TAPER)`` before interpolating.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .windows import TAPER

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class HProfile:
    """``h(x)`` from knot positions and values (see the module docstring).

    Parameters
    ----------
    knots : ndarray (P,)
        Sorted, distinct knot positions.
    h : ndarray (P,)
        Positive half-widths at the knots.

    Examples
    --------
    >>> prof = HProfile(np.array([0.0, 1.0]), np.array([0.1, 0.4]))
    >>> prof.at(np.array([-1.0, 0.5, 2.0])).round(3).tolist()
    [0.1, 0.2, 0.4]
    """

    knots: FloatArray
    h: FloatArray

    @classmethod
    def from_knots(cls, knots: FloatArray, h: FloatArray) -> HProfile:
        """The profile with each knot capped by its neighbours' windows (module docstring).

        Parameters
        ----------
        knots : ndarray (P,)
            Sorted, distinct knot positions.
        h : ndarray (P,)
            Positive half-widths chosen at the knots.

        Returns
        -------
        HProfile

        Examples
        --------
        >>> HProfile.from_knots(np.array([0.0, 0.1, 1.0]), np.array([1.0, 0.01, 1.0])).h.round(3)
        array([0.088, 0.01 , 0.912])
        """
        knots = np.asarray(knots, dtype=np.float64)
        h = np.asarray(h, dtype=np.float64)
        reach = h[None, :] + np.abs(knots[:, None] - knots[None, :]) / TAPER
        return cls(knots, np.minimum(h, reach.min(axis=1)))

    def at(self, points: FloatArray) -> FloatArray:
        """``h`` at ``points`` (log-linear between knots, constant beyond them).

        Parameters
        ----------
        points : ndarray (Q,)
            Positions.

        Returns
        -------
        ndarray (Q,)
        """
        if len(self.knots) == 1:
            return np.full(np.shape(points), float(self.h[0]))
        return np.exp(np.interp(points, self.knots, np.log(self.h)))

    @property
    def smallest(self) -> float:
        """The smallest ``h`` anywhere (at a knot)."""
        return float(self.h.min())

    @property
    def typical(self) -> float:
        """The median knot value: the one number reported as ``h_``."""
        return float(np.median(self.h))

    @property
    def constant(self) -> bool:
        """Whether ``h`` is the same at every knot."""
        return bool(np.all(self.h == self.h[0]))
