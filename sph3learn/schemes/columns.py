"""Several columns, each with its own automatic choice: one corrected scheme per group.

With ``h="auto"`` every column of a multi-column ``y`` gets the choice it would
get alone (:func:`sph3learn.selection.local.select_local_lepskii`).  Columns
whose choices agree share one :class:`~sph3learn.schemes.corrected.CorrectedScheme`
(and so one set of weights); :class:`ColumnGroups` evaluates each group on its
columns and puts the results back in column order.

The parts are typed by what this module asks of them (:class:`LocalPart`), not
by :class:`~sph3learn.schemes.corrected.CorrectedScheme`: ``corrected`` builds
these containers, so this module sits below it and never imports it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from ..local.profile import HProfile
from ..particles import ParticleSet
from .base import Estimate, QueryFrame, SparseWeights

if TYPE_CHECKING:
    from ..selection.local import ColumnChoice
    from ..selection.noise import NoiseProfile
    from ..selection.plan import Plan

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


class LocalPart(Protocol):
    """What a group or a part asks of its fitted corrected scheme.

    :class:`~sph3learn.schemes.corrected.CorrectedScheme` is one, and so is a
    :class:`DegreeBlend` (a group of :class:`ColumnGroups` may be either).
    """

    @property
    def h(self) -> float:
        """Typical smoothing length."""
        ...

    @property
    def degree(self) -> int:
        """Local degree."""
        ...

    @property
    def window(self) -> str:
        """Window weight of the fits."""
        ...

    @property
    def choice(self) -> object:
        """Diagnostics of the automatic choice (``None`` for a fixed setting)."""
        ...

    def evaluate(
        self, queries: FloatArray, orders: IntArray, need_norm: bool, direct: bool = False
    ) -> Estimate:
        """Estimates at ``queries (Q, d)`` of the multi-indices ``orders (T, d)``."""
        ...

    def weights(self, queries: FloatArray, order: IntArray) -> SparseWeights:
        """``W (Q, n)`` over the particles, with ``W.apply(f)`` equal to :meth:`evaluate`."""
        ...


@dataclass
class ColumnGroups:
    """Corrected schemes, each fitted to a group of columns.

    Attributes
    ----------
    particles : ParticleSet
        The fitted particles (all columns).
    groups : list of (ndarray of int, LocalPart)
        Column indices and the scheme fitted to them (a ``CorrectedScheme`` or
        a :class:`DegreeBlend`).
    noise : ndarray (k,)
        Noise standard deviation per column.
    frame : QueryFrame or None
        How the estimator reads queries (set by the estimator).
    noise_profile : NoiseProfile or None
        ``sigma(x)`` per column, used by ``return_std``.
    plan : Plan or None
        ``h="auto"``: the choice this fit applies (:mod:`sph3learn.selection.plan`).
    """

    particles: ParticleSet
    groups: list[tuple[IntArray, LocalPart]]
    noise: FloatArray = field(repr=False)
    frame: QueryFrame | None = field(default=None, repr=False)
    neighbours: None = None
    noise_profile: NoiseProfile | None = field(default=None, repr=False)
    plan: Plan | None = field(default=None, repr=False, compare=False)

    def _per_column(self, attribute: str) -> FloatArray:
        out = np.empty(self.particles.f.shape[1])
        for cols, scheme in self.groups:
            out[cols] = getattr(scheme, attribute)
        return out

    @property
    def h(self) -> FloatArray:
        """Typical ``h`` per column (:attr:`CorrectedScheme.h`)."""
        return self._per_column("h")

    @property
    def degree(self) -> NDArray[np.int64]:
        """Degree per column."""
        return self._per_column("degree").astype(np.int64)

    @property
    def window(self) -> str:
        """The window weight shared by every group."""
        return self.groups[0][1].window

    @property
    def choice(self) -> list[object]:
        """Per column, its group's diagnostics of the automatic choice."""
        out: list[object] = [None] * self.particles.f.shape[1]
        for cols, scheme in self.groups:
            for c in cols:
                out[c] = scheme.choice
        return out

    def noise_std(self) -> FloatArray:
        """Noise standard deviation per column.

        Returns
        -------
        ndarray (k,)
        """
        return self.noise

    def evaluate(
        self, queries: FloatArray, orders: IntArray, need_norm: bool, direct: bool = False
    ) -> Estimate:
        """Each group's estimates, in column order; ``weight_norm`` is per column ``(Q, T, k)``.

        Parameters
        ----------
        queries : ndarray (Q, d)
            Query positions.
        orders : ndarray (T, d) of int
            Derivative multi-indices.
        need_norm : bool
            Also return the weight norms.
        direct : bool
            One fit per query (:meth:`CorrectedScheme.evaluate`).

        Returns
        -------
        Estimate
        """
        Q, T, k = len(queries), len(orders), self.particles.f.shape[1]
        values = np.empty((Q, T, k))
        norm = np.empty((Q, T, k)) if need_norm else None
        for cols, scheme in self.groups:
            est = scheme.evaluate(queries, orders, need_norm, direct)
            values[:, :, cols] = est.values
            if norm is not None and est.weight_norm is not None:
                norm[:, :, cols] = est.weight_norm[:, :, None]
        return Estimate(values, norm)

    def weights(self, queries: FloatArray, order: IntArray) -> SparseWeights:
        """Not available: the columns' weights differ.

        Raises
        ------
        ValueError
            Always.
        """
        raise ValueError(
            f"the {len(self.groups)} column groups chose different settings, so no one weight "
            "matrix serves every column; fit the columns separately, or pass a fixed h"
        )


@dataclass
class DegreeBlend:
    """Corrected schemes of different degrees, blended along x (1-D).

    Each knot of the choice uses one part (a degree with its ``h(x)``); between
    knots the parts' estimates are blended linearly
    (:meth:`sph3learn.selection.local.ColumnChoice.shares`), so the estimate
    stays continuous where the degree changes.

    Attributes
    ----------
    particles : ParticleSet
        The fitted particles.
    parts : list of LocalPart
        One ``CorrectedScheme`` per degree in use.
    choice : ColumnChoice
        The automatic choice (knots, parts, which part each knot uses).
    noise : ndarray (k,)
        Noise standard deviation per column.
    frame : QueryFrame or None
        How the estimator reads queries (set by the estimator).
    noise_profile : NoiseProfile or None
        ``sigma(x)`` per column, used by ``return_std``.
    plan : Plan or None
        ``h="auto"``: the choice this fit applies (:mod:`sph3learn.selection.plan`).
    """

    particles: ParticleSet
    parts: list[LocalPart]
    choice: ColumnChoice
    noise: FloatArray = field(repr=False)
    frame: QueryFrame | None = field(default=None, repr=False)
    neighbours: None = None
    noise_profile: NoiseProfile | None = field(default=None, repr=False)
    plan: Plan | None = field(default=None, repr=False, compare=False)

    @property
    def h(self) -> float:
        """Typical ``h`` (median over the knots)."""
        return self.choice.as_bandwidth().h

    @property
    def degree(self) -> int:
        """The degree most knots use."""
        return self.choice.degree

    @property
    def window(self) -> str:
        """The window weight shared by every part."""
        return self.parts[0].window

    @property
    def profile(self) -> HProfile | None:
        """``h`` at the knots as one profile (each knot's own part)."""
        return self.choice.as_bandwidth().profile

    def noise_std(self) -> FloatArray:
        """Noise standard deviation per column.

        Returns
        -------
        ndarray (k,)
        """
        return self.noise

    def evaluate(
        self, queries: FloatArray, orders: IntArray, need_norm: bool, direct: bool = False
    ) -> Estimate:
        """The parts' estimates, blended (weight norms blended as an upper bound).

        Parameters
        ----------
        queries : ndarray (Q, 1)
            Query positions.
        orders : ndarray (T, 1) of int
            Derivative orders.
        need_norm : bool
            Also return the weight norms.
        direct : bool
            One fit per query (:meth:`CorrectedScheme.evaluate`).

        Returns
        -------
        Estimate
        """
        share = self.choice.shares(queries[:, 0])
        Q, T, k = len(queries), len(orders), self.particles.f.shape[1]
        values = np.zeros((Q, T, k))
        norm = np.zeros((Q, T)) if need_norm else None
        for d, part in enumerate(self.parts):
            rows = np.flatnonzero(share[:, d] > 0)
            if len(rows) == 0:
                continue
            est = part.evaluate(queries[rows], orders, need_norm, direct)
            w = share[rows, d]
            values[rows] += w[:, None, None] * est.values
            if norm is not None and est.weight_norm is not None:
                norm[rows] += w[:, None] * est.weight_norm
        return Estimate(values, norm)

    def weights(self, queries: FloatArray, order: IntArray) -> SparseWeights:
        """``W = sum_d diag(share_d) W_d``, with ``W.apply(f)`` equal to :meth:`evaluate`.

        Parameters
        ----------
        queries : ndarray (Q, 1)
            Query positions.
        order : ndarray (1,) of int
            The derivative order.

        Returns
        -------
        SparseWeights
        """
        share = self.choice.shares(queries[:, 0])
        Q = len(queries)
        total = sparse.csr_array((Q, self.particles.n))
        for d, part in enumerate(self.parts):
            rows = np.flatnonzero(share[:, d] > 0)  # as evaluate: only where the part counts
            if len(rows) == 0:
                continue
            W = part.weights(queries[rows], order).matrix()
            place = sparse.csr_array(
                (share[rows, d], (rows, np.arange(len(rows)))), shape=(Q, len(rows))
            )
            total = total + place @ W
        return SparseWeights((sparse.csr_array(total),))
