"""Anchored evaluation of the N-D corrected scheme for wide neighbourhoods.

Noisy N-D data want large neighbourhoods (``K`` in the thousands), and one
``K``-point fit per query then costs ``O(K C(p+d, d)^2)``.  As in 1-D
(:mod:`sph3learn.schemes.anchored1d`), the fits are done only at the nodes
of a lattice over the data's bounding box, spaced at most
``ANCHOR_SPACING_ND`` times the typical neighbourhood radius ``r`` per axis.
Each anchor ``a`` fits its own ``K`` nearest particles and keeps every Taylor
coefficient ``D_beta f(a)`` with ``|beta| <= p`` that a requested partial
needs; a query ``x`` in the lattice cell with corners ``a_c`` gets

.. math:: \\widehat{\\partial^\\alpha f}(x) = \\sum_c \\lambda_c(x)
    \\sum_{\\beta \\ge \\alpha} D_\\beta f(a_c)\\, \\frac{(x - a_c)^{\\beta - \\alpha}}
    {(\\beta - \\alpha)!},

with multilinear weights ``lambda_c``: continuous, and exact for polynomials
of total degree ``<= p`` (each corner's Taylor polynomial is).  The lattice
depends on ``r`` and the data only, so predictions do not depend on which
other points are predicted (up to rounding).  Standard errors use each
anchor's weight Gram matrix and the triangle inequality over the corners, an
upper bound, as in 1-D (measured: median 1.00-1.03, at most 1.17 times the
per-query fit's).  Measured on 2-D sin(2x) cos(3y), n = 1.6e4, sigma = 1e-3,
K = 5190, degree 6, predicting at every particle: 88 s -> 4.9 s, relative MAE
0.0611 -> 0.0617, the estimates 0.07 (median) and 0.97 (max) standard errors
from the per-query fits.

It pays only where anchors are fewer than particles:
:func:`lattice_pays` asks for at most ``n / 4`` lattice nodes (so exact data,
whose ``K`` is a few dozen, keep one fit per query).
"""

from __future__ import annotations

from dataclasses import dataclass
from math import factorial

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from .anchored1d import AnchoredEstimate
from .basis import multi_indices
from .knn import knn_fits
from .neighbourhoods import DEFAULT_BLOCK

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

ANCHOR_SPACING_ND = 0.1
"""Lattice spacing over the typical neighbourhood radius (per axis)."""

QUERY_BLOCK = 1 << 15
"""Queries per chunk of the Taylor evaluation."""

MAX_ANCHOR_SHARE = 0.25
"""The lattice is used only with at most this many nodes per particle."""


@dataclass(frozen=True)
class Lattice:
    """Nodes ``lower + i * step`` (``0 <= i <= count`` per axis) over the bounding box."""

    lower: FloatArray
    step: FloatArray
    count: IntArray

    @classmethod
    def for_data(cls, x: FloatArray, radius: float) -> Lattice:
        """The lattice with spacing at most ``ANCHOR_SPACING_ND * radius`` per axis."""
        lower, upper = x.min(axis=0), x.max(axis=0)
        span = upper - lower
        count = np.maximum(1, np.ceil(span / (ANCHOR_SPACING_ND * radius) - 1e-9)).astype(np.intp)
        step = np.where(span > 0, span / count, 1.0)
        return cls(lower, step, count)

    @property
    def nodes(self) -> int:
        """Total number of lattice nodes."""
        return int(np.prod(self.count + 1))

    def cells(self, queries: FloatArray) -> tuple[IntArray, FloatArray]:
        """Each query's lower cell corner (per axis) and its position ``t`` in ``[0, 1]^d``."""
        pos = np.clip((queries - self.lower) / self.step, 0.0, self.count)
        corner = np.minimum(pos.astype(np.intp), self.count - 1)
        return corner, pos - corner

    def flat(self, corner: IntArray) -> IntArray:
        """Linear node index of per-axis indices ``corner`` (last axis)."""
        return np.ravel_multi_index(tuple(corner.T), tuple(self.count + 1))

    def position(self, flat: IntArray) -> FloatArray:
        """Coordinates of linear node indices."""
        idx = np.stack(np.unravel_index(flat, tuple(self.count + 1)), axis=1)
        return self.lower + idx * self.step


def lattice_pays(x: FloatArray, radius: float) -> bool:
    """Whether anchoring saves work: at most ``MAX_ANCHOR_SHARE * n`` lattice nodes."""
    return Lattice.for_data(x, radius).nodes <= MAX_ANCHOR_SHARE * len(x)


def taylor_indices(degree: int, orders: IntArray) -> IntArray:
    """Multi-indices ``beta`` with ``|beta| <= p`` and ``beta >= alpha`` for some ``alpha``.

    Examples
    --------
    >>> taylor_indices(4, np.array([[3, 0]])).tolist()
    [[3, 0], [4, 0], [3, 1]]
    """
    rows = multi_indices(orders.shape[1], degree)
    keep = np.any(np.all(rows[:, None, :] >= orders[None, :, :], axis=2), axis=1)
    return rows[keep]


def taylor_factors_nd(u: FloatArray, taylor: IntArray, orders: IntArray) -> FloatArray:
    """``c[q, t, r] = u^(beta_r - alpha_t) / (beta_r - alpha_t)!`` (0 unless ``beta_r >= alpha_t``).

    Examples
    --------
    >>> taylor_factors_nd(np.array([[0.5, 2.0]]), np.array([[3, 0], [3, 1]]), np.array([[3, 0]]))
    array([[[1., 2.]]])
    """
    out = np.zeros((len(u), len(orders), len(taylor)))
    for t, alpha in enumerate(orders):
        for r, beta in enumerate(taylor):
            gap = beta - alpha
            if np.all(gap >= 0):
                fact = float(np.prod([factorial(int(g)) for g in gap]))
                out[:, t, r] = np.prod(u**gap, axis=1) / fact
    return out


def _anchor_fits(
    tree: cKDTree,
    x: FloatArray,
    f: FloatArray,
    anchors: FloatArray,
    degree: int,
    taylor: IntArray,
    k: int,
    window: str,
    need_norm: bool,
    block: int,
) -> tuple[FloatArray, FloatArray | None]:
    """Taylor coefficients ``E (A, R, k)`` and weight Grams ``M (A, R, R)`` at the anchors."""
    A, R = len(anchors), len(taylor)
    E = np.empty((A, R, f.shape[1]))
    M = np.empty((A, R, R)) if need_norm else None

    def store(sel: IntArray, index: IntArray, w: FloatArray) -> None:
        E[sel] = np.einsum("amr,amk->ark", w, f[index])
        if M is not None:
            M[sel] = np.einsum("amr,ams->ars", w, w)

    knn_fits(tree, x, anchors, k, degree, taylor, window, block, f.shape[1], store, "anchor")
    return E, M


def anchored_nd(
    tree: cKDTree,
    x: FloatArray,
    f: FloatArray,
    queries: FloatArray,
    degree: int,
    orders: IntArray,
    neighbours: int,
    radius: float,
    window: str = "triweight",
    need_norm: bool = False,
    block: int = DEFAULT_BLOCK,
) -> AnchoredEstimate:
    """Partials ``d^alpha f`` at ``queries`` from anchored ``K``-nearest fits.

    Parameters
    ----------
    tree, x, f, queries, degree, orders, window, block
        As for :func:`sph3learn.schemes.localnd.corrected_nd`.
    neighbours : int
        ``K``, the particles per anchor fit.
    radius : float
        Typical distance to the ``K``-th neighbour; sets the lattice spacing.
    need_norm : bool
        Also return the (bounded) weight norms.

    Returns
    -------
    AnchoredEstimate
        As in 1-D: ``values (Q, T, k)``, ``weight_norm (Q, T)`` or ``None``.

    Raises
    ------
    ValueError
        If an anchor's neighbourhood stays singular with all particles.
    """
    lattice = Lattice.for_data(x, radius)
    taylor = taylor_indices(degree, orders)
    corner, t = lattice.cells(queries)
    dim = x.shape[1]
    offsets = np.array(np.meshgrid(*[[0, 1]] * dim, indexing="ij")).reshape(dim, -1).T
    flat = np.stack([lattice.flat(corner + o) for o in offsets], axis=1)  # (Q, 2^d)
    needed, where = np.unique(flat, return_inverse=True)
    where = where.reshape(flat.shape)
    anchors = lattice.position(needed)
    E, M = _anchor_fits(tree, x, f, anchors, degree, taylor, neighbours, window, need_norm, block)
    Q, T = len(queries), len(orders)
    values = np.zeros((Q, T, f.shape[1]))
    norm = np.zeros((Q, T)) if need_norm else None
    for start in range(0, Q, QUERY_BLOCK):  # bounded (q, T, R) temporaries
        rows = np.arange(start, min(Q, start + QUERY_BLOCK))
        for c, o in enumerate(offsets):
            lam = np.prod(np.where(o == 1, t[rows], 1.0 - t[rows]), axis=1)
            keep = rows[lam > 0]
            lam = lam[lam > 0]
            if not len(keep):
                continue
            a = where[keep, c]
            coef = taylor_factors_nd(queries[keep] - anchors[a], taylor, orders)  # (q, T, R)
            values[keep] += lam[:, None, None] * np.einsum("qtr,qrk->qtk", coef, E[a])
            if norm is not None and M is not None:
                quad = np.einsum("qtr,qrs,qts->qt", coef, M[a], coef)
                norm[keep] += lam[:, None] * np.sqrt(np.maximum(quad, 0.0))
    return AnchoredEstimate(values, norm)
