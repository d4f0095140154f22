"""A smoothing length that varies along x: ``h(x)``, blended between knots.

A local choice of ``h`` (:mod:`sph3learn.selection.local`) is made at a few
knots ``x_i`` (the probes).  Between them ``log h`` is interpolated linearly,
so ``h(x)`` is continuous and positive, and beyond the outermost knots it is
held constant:

.. math:: \\log h(x) = (1 - t) \\log h_i + t \\log h_{i+1},
   \\qquad t = (x - x_i) / (x_{i+1} - x_i).

Capping each knot by its neighbours' windows (``h_i <= h_j + |x_i - x_j| /
TAPER``, so that no window reaches past a knot that found bias) was tried and
dropped: one end knot's small ``h`` then shrank the windows over half the data
(measured: docs/measurements.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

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
