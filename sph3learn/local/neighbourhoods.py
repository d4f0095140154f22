"""Neighbourhoods behind one interface: the 1-D window, ``K`` nearest, and the ball.

Each neighbourhood knows how to fit at points (:meth:`Neighbourhood.estimate`
for values, :meth:`Neighbourhood.fit_weights` for the weights themselves), the
length ``scale`` that sets the anchor lattice, and whether anchoring pays
(:mod:`sph3learn.local.anchored`).  All three widen a singular neighbourhood
with :func:`sph3learn.local.windows.widen_until_solvable`.  The 1-D window on
sorted particles is the fast special case (``searchsorted``, no tree).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from .estimate import FitSettings, LocalEstimate
from .knn import Store, ball_fits, corrected_nd, knn_fits
from .profile import HProfile
from .window1d import WindowWeights, corrected_1d, corrected_weights_1d
from .windows import TAPER

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

MAX_ANCHOR_SHARE_ND = 0.25
"""N-D: the anchor lattice is used only with at most this many nodes per particle
(exact data, whose ``K`` is a few dozen, keep one fit per query)."""


class Neighbourhood(Protocol):
    """What the anchored evaluation and the schemes ask of a neighbourhood.

    Attributes
    ----------
    fit : FitSettings
        Settings of every fit.
    scale : float
        Length that sets the anchor lattice's spacing.
    lower, upper : ndarray (d,)
        The data's bounding box.
    """

    fit: FitSettings
    scale: float
    lower: FloatArray
    upper: FloatArray

    def estimate(
        self, f: FloatArray, queries: FloatArray, orders: IntArray, need_norm: bool
    ) -> LocalEstimate:
        """Fits at ``queries (Q, d)`` for the multi-indices ``orders (T, d)``.

        Parameters
        ----------
        f : ndarray (n, k)
            Samples.
        queries : ndarray (Q, d)
            Query positions.
        orders : ndarray (T, d) of int
            Derivative multi-indices.
        need_norm : bool
            Also compute the weight norms.

        Returns
        -------
        LocalEstimate
        """
        ...

    def fit_weights(self, points: FloatArray, orders: IntArray, columns: int, store: Store) -> None:
        """Fit at ``points`` in chunks; ``store(rows, index, weights)`` gets x-unit weights.

        A point may be stored more than once (widened); the last store wins.

        Parameters
        ----------
        points : ndarray (P, d)
            Fit positions.
        orders : ndarray (T, d) of int
            Derivative multi-indices.
        columns : int
            Output columns the caller will apply the weights to (sizes the chunks).
        store : callable
            ``store(rows, index (p, m), weights (p, m, T))``.
        """
        ...

    def anchors_pay(self, nodes: int) -> bool:
        """Whether a lattice of ``nodes`` anchors costs less than fitting at each query.

        Parameters
        ----------
        nodes : int
            Size of the anchor lattice.

        Returns
        -------
        bool
        """
        ...


@dataclass(frozen=True)
class SortedWindows:
    """1-D windows of half-width ``h`` on sorted ``x`` (support ``TAPER h``).

    Parameters
    ----------
    x : ndarray (n,)
        Sorted distinct positions.
    h : float
        Half-width (the typical one with a ``profile``).
    fit : FitSettings
        Settings of every fit.
    profile : HProfile, optional
        A half-width that varies along x (:mod:`sph3learn.local.profile`).
    """

    x: FloatArray
    h: float
    fit: FitSettings
    profile: HProfile | None = None

    @property
    def span(self) -> float:
        """The extent the half-widths are capped by (half of it): the data's span."""
        return float(self.x[-1] - self.x[0])

    @property
    def scale(self) -> float:
        """``h`` (the smallest, with a profile) capped at half the span, as the fits cap it."""
        h = self.h if self.profile is None else self.profile.smallest
        return min(float(h), 0.5 * self.span)

    def half_widths(self, points: FloatArray) -> float | FloatArray:
        """The half-width at ``points (Q,)``: ``h``, or the profile's ``h(x)``."""
        return self.h if self.profile is None else self.profile.at(points)

    @property
    def lower(self) -> FloatArray:
        """Lower corner of the data's bounding box."""
        return self.x[:1]

    @property
    def upper(self) -> FloatArray:
        """Upper corner of the data's bounding box."""
        return self.x[-1:]

    def estimate(
        self, f: FloatArray, queries: FloatArray, orders: IntArray, need_norm: bool
    ) -> LocalEstimate:
        """:meth:`Neighbourhood.estimate` on the sorted windows."""
        orders_1d = tuple(int(o) for o in orders[:, 0])
        q = queries[:, 0]
        return corrected_1d(self.x, f, q, self.half_widths(q), self.fit, orders_1d, need_norm)

    def fit_weights(self, points: FloatArray, orders: IntArray, columns: int, store: Store) -> None:
        """:meth:`Neighbourhood.fit_weights` for this neighbourhood."""
        for rows, ww in self._weight_chunks(points, orders, columns):
            store(rows, ww.index, ww.weights)

    def estimate_by_weights(
        self, f: FloatArray, queries: FloatArray, orders: IntArray, need_norm: bool
    ) -> LocalEstimate:
        """:meth:`estimate` from the explicit weights of :meth:`fit_weights`.

        The numbers :func:`~sph3learn.local.anchored.direct_weights` gives as a
        map (the same chunks for one order and one column), where the moment
        path of :meth:`estimate` rounds differently (one-sided windows at a high
        degree: up to ``eps sum |w_j||f_j|`` apart).
        """
        Q, T, k = len(queries), len(orders), f.shape[1]
        values = np.empty((Q, T, k))
        norm = np.empty((Q, T)) if need_norm else None
        reach = np.empty(Q)
        for rows, ww in self._weight_chunks(queries, orders, k):
            values[rows] = np.einsum("qmt,qmk->qtk", ww.weights, f[ww.index])
            if norm is not None:
                norm[rows] = np.sqrt(np.sum(ww.weights**2, axis=1))
            reach[rows] = ww.h
        return LocalEstimate(values, norm, reach=reach)

    def _weight_chunks(
        self, points: FloatArray, orders: IntArray, columns: int
    ) -> Iterator[tuple[IntArray, WindowWeights]]:
        """The fits at ``points`` in chunks bounded by ``fit.block``: ``(rows, weights)``."""
        if not len(points):  # a chunk of queries may need no anchor of its own
            return
        x, p = self.x, points[:, 0]
        h = np.minimum(self.half_widths(p), 0.5 * self.span)
        lo = np.searchsorted(x, p - TAPER * h)
        hi = np.searchsorted(x, p + TAPER * h, "right")
        width = int((hi - lo).max()) + 1
        if self.fit.max_neighbours is not None:
            width = min(width, self.fit.max_neighbours + 1)
        per = max(1, self.fit.block // (width * (len(orders) + columns)))
        orders_1d = tuple(int(o) for o in orders[:, 0])
        for start in range(0, len(p), per):
            rows = np.arange(start, min(start + per, len(p)))
            hr = h if np.ndim(h) == 0 else h[rows]
            ww = corrected_weights_1d(x, p[rows], hr, self.fit, orders_1d)
            self.check_reach(p[rows], np.asarray(ww.h, dtype=np.float64))
            yield rows, ww

    def check_reach(self, points: FloatArray, reach: FloatArray) -> None:
        """Called with every fit's points and the half-widths it used (after widening);
        a subclass holding part of the data refuses reaches beyond it (``sph3learn.dask``)."""

    def anchors_pay(self, nodes: int) -> bool:
        """:meth:`Neighbourhood.anchors_pay` for this neighbourhood."""
        # anchors outnumbering the particles (h under ~10 spacings) save nothing
        return nodes <= len(self.x)


class _PointCloud:
    """The bounding box of ``x (n, d)``, computed once (shared by the KD-tree neighbourhoods)."""

    x: FloatArray

    @cached_property
    def lower(self) -> FloatArray:
        """Lower corner of the data's bounding box."""
        return self.x.min(axis=0)

    @cached_property
    def upper(self) -> FloatArray:
        """Upper corner of the data's bounding box."""
        return self.x.max(axis=0)


@dataclass(frozen=True)
class NearestNeighbours(_PointCloud):
    """The ``k`` nearest particles of each point; ``scale`` is their typical radius.

    Parameters
    ----------
    tree : cKDTree
        Tree over ``x``.
    x : ndarray (n, d)
        Distinct positions.
    k : int
        Neighbours per fit.
    scale : float
        Typical distance to the ``k``-th neighbour (sets the anchor lattice).
    fit : FitSettings
        Settings of every fit.
    """

    tree: cKDTree
    x: FloatArray
    k: int
    scale: float
    fit: FitSettings

    def estimate(
        self, f: FloatArray, queries: FloatArray, orders: IntArray, need_norm: bool
    ) -> LocalEstimate:
        """:meth:`Neighbourhood.estimate` on the ``k`` nearest particles."""
        return corrected_nd(self.tree, self.x, f, queries, self.fit, orders, neighbours=self.k)

    def fit_weights(self, points: FloatArray, orders: IntArray, columns: int, store: Store) -> None:
        """:meth:`Neighbourhood.fit_weights` for this neighbourhood."""
        knn_fits(self.tree, self.x, points, self.k, self.fit, orders, columns, store, "anchor")

    def anchors_pay(self, nodes: int) -> bool:
        """:meth:`Neighbourhood.anchors_pay` for this neighbourhood."""
        return nodes <= MAX_ANCHOR_SHARE_ND * len(self.x)


@dataclass(frozen=True)
class Ball(_PointCloud):
    """Every particle within ``radius`` of each point.

    Parameters
    ----------
    tree : cKDTree
        Tree over ``x``.
    x : ndarray (n, d)
        Distinct positions.
    radius : float
        Ball radius.
    fit : FitSettings
        Settings of every fit.
    """

    tree: cKDTree
    x: FloatArray
    radius: float
    fit: FitSettings

    @property
    def scale(self) -> float:
        """The ball radius."""
        return self.radius

    def estimate(
        self, f: FloatArray, queries: FloatArray, orders: IntArray, need_norm: bool
    ) -> LocalEstimate:
        """:meth:`Neighbourhood.estimate` on the balls."""
        return corrected_nd(self.tree, self.x, f, queries, self.fit, orders, radius=self.radius)

    def fit_weights(self, points: FloatArray, orders: IntArray, columns: int, store: Store) -> None:
        """:meth:`Neighbourhood.fit_weights` for this neighbourhood."""
        ball_fits(self.tree, self.x, points, self.radius, self.fit, orders, columns, store)

    def anchors_pay(self, nodes: int) -> bool:
        """:meth:`Neighbourhood.anchors_pay` for this neighbourhood."""
        return False  # a fixed radius keeps one fit per query
