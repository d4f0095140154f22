"""The protocol every scheme implements, and the one result type they return.

A scheme is built by its ``fit_*`` function from a
:class:`~sph3learn.particles.ParticleSet` and the validated parameters; it then
answers three questions and holds no other state:

* :meth:`Scheme.evaluate` -- derivative estimates at query points, for the
  requested orders (multi-indices), with the weight norms for standard errors;
* :meth:`Scheme.weights` -- the same linear map as a sparse matrix over the
  particles, so that every face (transformer, pandas, CLI) applies exactly the
  numbers that ``predict`` computes;
* the setting it resolved (``h``, ``degree``, ...) for the estimator to report.

No scheme fits anything at ``evaluate`` time: whatever a query can need is
resolved when the scheme is built.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from ..local.estimate import LocalEstimate
from ..particles import ParticleSet

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


Estimate = LocalEstimate
"""The one result type: schemes return the engine's :class:`~sph3learn.local.estimate.LocalEstimate`
(``weight_norm`` is ``None`` unless asked for, or where the weights are
data-dependent, as in CSPM)."""


@dataclass(frozen=True)
class QueryFrame:
    """How a fitted model reads its queries (set by the estimator, kept on the scheme).

    Attributes
    ----------
    derivative : ndarray (d,) of int
        The partial ``predict`` returns (``(3, 0, ...)`` by default).
    time_kind : {"M", "m"} or None
        Datetime (``"M"``) or timedelta (``"m"``) positions, read in ``time_unit``.
    time_origin : object
        The earliest datetime of the fit (seconds are counted from it).
    diagnostics : FitDiagnostics or None
        What the fit's probe fits found (:mod:`sph3learn.schemes.diagnostics`).
    warned : dict
        Warnings already given for this fit (the end zone warns once).
    cache : dict
        Diagnostics computed on first use (``bandwidth_``'s measured error).
    time_unit : str or None
        The unit of time positions (``None``: seconds).
    gaps : ndarray of int or None
        1-D: indices ``i`` of the gaps ``x[i]`` to ``x[i + 1]`` of the sorted
        positions (:func:`sph3learn.local.gaps.wide_gaps`); queries with no
        particle within ``h`` inside one are refused.
    """

    derivative: IntArray
    time_kind: str | None = None
    time_origin: Any = None
    diagnostics: Any = None
    warned: dict[str, bool] = field(default_factory=dict, compare=False)
    cache: dict[str, Any] = field(default_factory=dict, compare=False)
    time_unit: str | None = None
    gaps: Any = field(default=None, compare=False)


class Scheme(Protocol):
    """What the estimator and the faces ask of a fitted scheme.

    Attributes
    ----------
    particles : ParticleSet
        The fitted particles.
    h : float
        The resolved smoothing length.
    degree : int or None
        The resolved local degree (``None`` for the paper's schemes).
    """

    particles: ParticleSet
    h: float
    degree: int | None
    frame: QueryFrame | None

    def evaluate(self, queries: FloatArray, orders: IntArray, need_norm: bool) -> Estimate:
        """Estimates at ``queries (Q, d)`` of the multi-indices ``orders (T, d)``.

        Parameters
        ----------
        queries : ndarray (Q, d)
            Query positions.
        orders : ndarray (T, d) of int
            Derivative multi-indices.
        need_norm : bool
            Also return the weight norms.

        Returns
        -------
        Estimate
        """
        ...

    def weights(self, queries: FloatArray, order: IntArray) -> SparseWeights:
        """``W (Q, n)`` over the particles: ``W.apply(particles.f)`` is ``evaluate``'s values.

        Parameters
        ----------
        queries : ndarray (Q, d)
            Query positions.
        order : ndarray (d,) of int
            The one multi-index.

        Returns
        -------
        SparseWeights
        """
        ...

    def noise_std(self) -> FloatArray:
        """Noise standard deviation per output column (0 for exact data).

        Returns
        -------
        ndarray (k,)
        """
        ...


@dataclass(frozen=True)
class SparseWeights:
    """A linear map ``W = F_0 @ F_1 @ ... @ F_m`` kept as its sparse factors.

    :meth:`apply` multiplies right to left, ``F_0 @ (F_1 @ (... @ y))``, which is
    the order in which ``evaluate`` computes (anchored fits: the Taylor blend
    after the anchors' coefficients), so the faces agree with ``predict`` far
    below the estimate's own rounding.  :meth:`matrix` is the product (one
    sparse matrix, equal to the map up to the rounding of forming it).

    Parameters
    ----------
    factors : tuple of scipy.sparse.csr_array
        ``F_0, ..., F_m``, applied last to first.
    """

    factors: tuple[sparse.csr_array, ...]

    @property
    def shape(self) -> tuple[int, int]:
        """``(n_queries, n_inputs)``."""
        return (self.factors[0].shape[0], self.factors[-1].shape[1])

    def apply(self, values: Any) -> Any:
        """``W @ values`` for ``values`` of shape ``(n_inputs,)`` or ``(n_inputs, k)``.

        Parameters
        ----------
        values : array_like or sparse matrix
            Shape ``(n_inputs,)`` or ``(n_inputs, k)``.

        Returns
        -------
        ndarray or sparse matrix
            Shape ``(n_queries,)`` or ``(n_queries, k)``.
        """
        out = values
        for factor in reversed(self.factors):
            out = factor @ out
        return out

    def then(self, inner: sparse.csr_array | None) -> SparseWeights:
        """The map ``W @ inner`` (``inner`` applied first); ``None`` changes nothing.

        Parameters
        ----------
        inner : scipy.sparse.csr_array or None
            Map applied before ``W``.

        Returns
        -------
        SparseWeights
        """
        return self if inner is None else SparseWeights((*self.factors, inner))

    def matrix(self) -> sparse.csr_array:
        """The product of the factors as one CSR matrix.

        Returns
        -------
        scipy.sparse.csr_array
        """
        out = self.factors[-1]
        for factor in reversed(self.factors[:-1]):
            out = factor @ out
        out = sparse.csr_array(out)
        out.eliminate_zeros()
        return out


def rows_weight_matrix(scheme: Scheme, queries: FloatArray) -> SparseWeights:
    """``W (Q, n_rows)``: ``W.apply(y_rows)`` is the fitted ``scheme``'s f''' at ``queries``.

    The scheme's own weights over its (sorted, merged) particles, after the
    particles' row map, so duplicates count as the estimator counts them.

    Parameters
    ----------
    scheme : Scheme
        A fitted scheme.
    queries : ndarray (Q,)
        1-D query positions.

    Returns
    -------
    SparseWeights
    """
    return scheme.weights(queries[:, None], np.array([3], dtype=np.intp)).then(
        scheme.particles.row_matrix()
    )
