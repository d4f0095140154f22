"""Many 1-D queries from few local fits: the fitted polynomials, evaluated off-centre.

A local fit of degree ``p`` at a point ``a`` estimates the whole Taylor
polynomial of f there, ``D_r = f^{(r)}(a)`` for ``r <= p``, not only f'''.
Inside the data (where the window is not clipped against an end) the
corrected scheme's estimate at ``x`` changes on the scale of ``h``, so
:func:`anchored_1d` fits only at anchors ``a_i`` spaced
``ANCHOR_SPACING * h`` apart and evaluates

.. math::
    \\hat f^{(o)}(x) = (1 - \\lambda) P_i^{(o)}(x) + \\lambda P_{i+1}^{(o)}(x),
    \\qquad P_i^{(o)}(x) = \\sum_{r=o}^{p} D_{r}(a_i) \\frac{(x - a_i)^{r-o}}{(r-o)!},

with ``lambda = (x - a_i) / (a_{i+1} - a_i)``: a partition of unity of the two
neighbouring anchors' polynomials, continuous in ``x``.  It reproduces every
polynomial of degree ``<= p`` exactly (each ``P_i`` does), and the anchor
grid is symmetric about the middle of the data, so reflecting ``x`` only
reflects it.  The cost is one local fit per anchor plus ``O(p)`` per query:
measured on 1e6 i.i.d. particles, sin(2 pi x), degree 8, the corrected
scheme's interior predictions fell from 8.4 s to 0.55 s with the relative MAE
unchanged (1.32e-10 either way; max 2.0e-9 centred, 8.4e-10 anchored).  With
spacing ``0.1 h`` the MAE moved by less than 10% on n = 1e3 and 1e5 as well;
at ``0.5 h`` it grew by 50%.

The anchors cover the whole data, ends included.  Within ``h`` of an end every
query and every anchor has the same clipped window, so the two anchors'
polynomials are one and the blend *is* the centred estimate there; the
anchors only keep the Taylor steps short (``|x - a_i| <= 0.1 h``; evaluating
the end window's polynomial from its centre, up to ``h`` away, lost up to 5x
to rounding in the monomial form).  However wide the windows, ``10 span / h``
fits serve all queries: noisy data whose best ``h`` covers thousands of
particles cost a few dozen wide fits, not one per query.  Every query is
evaluated this way whatever the batch, so predictions do not depend on which
other points are predicted with them.

Where ``h`` is under about ten mean spacings the anchors would outnumber the
particles, and each query is fitted where it is instead (the choice depends on
``h`` and the data, not on the queries).

Standard errors: with ``M_i`` the Gram matrix of anchor ``i``'s weight vectors
(one per Taylor order), ``||w_i(x)|| = sqrt(c^T M_i c)`` exactly, with ``c``
the Taylor factors above, and the blend is bounded by the triangle inequality,
``||w(x)|| <= (1 - lambda) ||w_i(x)|| + lambda ||w_{i+1}(x)||`` (exact at the
ends; the two anchors' weights nearly coincide, so the bound is tight).
"""

from __future__ import annotations

from dataclasses import dataclass
from math import factorial
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from .neighbourhoods import DEFAULT_BLOCK
from .window1d import TAPER, corrected_1d, corrected_weights_1d

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

ANCHOR_SPACING = 0.1
"""Anchor spacing over ``h`` (see the module docstring for the measurement)."""

QUERY_BLOCK = 1 << 16
"""Queries per chunk of the Taylor evaluation (bounds memory)."""


@dataclass(frozen=True)
class AnchoredEstimate:
    """``values (Q, T, k)``; ``weight_norm (Q, T)`` (``None`` unless asked for)."""

    values: FloatArray
    weight_norm: FloatArray | None


def anchor_grid(lo: float, hi: float, h: float) -> tuple[float, int]:
    """Spacing ``d <= ANCHOR_SPACING h`` and number ``N`` of intervals of a grid on ``[lo, hi]``.

    Examples
    --------
    >>> anchor_grid(0.0, 1.0, 0.5)
    (0.05, 20)
    """
    count = max(1, int(np.ceil((hi - lo) / (ANCHOR_SPACING * h) - 1e-9)))
    return (hi - lo) / count, count


@dataclass(frozen=True)
class AnchorGrid:
    """Anchors on ``[x_0, x_{n-1}]``: grid index ``i`` sits at ``lo + i step``, ``i <= count``.

    ``h`` is the smoothing length capped at half the span, as the fits cap it.
    """

    lo: float
    hi: float
    step: float
    count: int
    h: float

    @classmethod
    def for_data(cls, x: FloatArray, h: float) -> AnchorGrid:
        """The grid with spacing at most ``ANCHOR_SPACING h`` over the data."""
        h = min(float(h), 0.5 * float(x[-1] - x[0]))
        step, count = anchor_grid(float(x[0]), float(x[-1]), h)
        return cls(float(x[0]), float(x[-1]), step, count, h)

    def locate(self, queries: FloatArray) -> tuple[IntArray, FloatArray]:
        """Each query's left grid index and its blend weight ``lambda`` toward the right one."""
        pos = np.clip((queries - self.lo) / self.step, 0.0, self.count)
        left = np.minimum(pos.astype(np.intp), self.count - 1)
        return left, pos - left

    def finer_than_data(self, n: int) -> bool:
        """Whether anchors would outnumber the particles (``h`` under ~10 spacings).

        Then anchoring saves nothing: each query is fitted where it is, as by
        :func:`sph3learn.schemes.local1d.corrected_1d` (the choice depends on
        ``h`` and the data only, never on the queries).
        """
        return self.count + 1 > n

    def position(self, index: IntArray) -> FloatArray:
        """Positions of grid indices (the last one exactly at ``hi``)."""
        return np.where(index == self.count, self.hi, self.lo + index * self.step)


def needed_anchors(grid: AnchorGrid, queries: FloatArray) -> IntArray:
    """Sorted grid indices that some query weights positively.

    Built block by block from the queries alone (never ``O(count)``), so that
    a few queries cost a few anchors however fine the grid.
    """
    needed = np.zeros(0, dtype=np.intp)
    for start in range(0, len(queries), QUERY_BLOCK):
        left, lam = grid.locate(queries[start : start + QUERY_BLOCK])
        needed = np.union1d(needed, np.concatenate([left[lam < 1], left[lam > 0] + 1]))
    return needed


def anchored_1d(
    x: FloatArray,
    f: FloatArray,
    queries: FloatArray,
    h: float,
    degree: int,
    orders: tuple[int, ...],
    window: str = "triweight",
    max_neighbours: int | None = None,
    counts: FloatArray | None = None,
    need_norm: bool = False,
    block: int = DEFAULT_BLOCK,
) -> AnchoredEstimate:
    """Corrected-scheme derivatives at 1-D queries from anchored fits.

    Parameters
    ----------
    x : ndarray (n,)
        Sorted, distinct particle positions.
    f : ndarray (n, k)
        Samples.
    queries : ndarray (Q,)
        Query positions inside ``[x[0], x[-1]]``.
    h : float
        Smoothing length (as for :func:`sph3learn.schemes.local1d.corrected_1d`).
    degree : int
        Local polynomial degree ``p``.
    orders : tuple of int
        Derivative orders to return, each ``<= p``.
    window, max_neighbours, counts
        As for :func:`sph3learn.schemes.local1d.corrected_1d`.
    need_norm : bool
        Also return the (bounded) weight norms, the standard error per unit noise.
    block : int
        Bound on (anchor, neighbour) pairs per chunk of fits.

    Returns
    -------
    AnchoredEstimate

    Raises
    ------
    ValueError
        If an anchor's window stays singular when widened to the whole data.
    """
    grid = AnchorGrid.for_data(x, h)
    if grid.finer_than_data(len(x)):  # an anchor per particle or more: fit at the queries
        est = corrected_1d(
            x, f, queries, h, degree, orders, window, max_neighbours,
            counts=counts, need_norm=need_norm,
        )  # fmt: skip
        return AnchoredEstimate(est.values, est.weight_norm if need_norm else None)
    h = grid.h
    needed = needed_anchors(grid, queries)
    anchors = grid.position(needed)
    taylor = tuple(range(min(orders), degree + 1))
    fit = (degree, taylor, window, max_neighbours, counts, need_norm, block)
    E, M = _anchor_fits(x, f, anchors, h, *fit)
    Q, T, k = len(queries), len(orders), f.shape[1]
    values = np.zeros((Q, T, k))
    norm = np.zeros((Q, T)) if need_norm else None
    for start in range(0, Q, QUERY_BLOCK):
        sl = slice(start, start + QUERY_BLOCK)
        left, lam = grid.locate(queries[sl])
        for side, weight in ((left, 1.0 - lam), (left + 1, lam)):
            keep = weight > 0
            a = np.searchsorted(needed, side[keep])
            u = (queries[sl][keep] - anchors[a]) / h
            c = taylor_factors(u, taylor, orders)  # (q, T, R)
            rows = np.flatnonzero(keep) + start
            w = weight[keep]
            values[rows] += w[:, None, None] * np.einsum("qtr,qrk->qtk", c, E[a])
            if norm is not None:
                quad = np.einsum("qtr,qrs,qts->qt", c, M[a], c)
                norm[rows] += w[:, None] * np.sqrt(np.maximum(quad, 0.0))
    scale = h ** -np.array(orders, dtype=np.float64)
    values *= scale[None, :, None]
    if norm is not None:
        norm *= scale[None, :]
    return AnchoredEstimate(values, norm)


def taylor_factors(u: FloatArray, taylor: tuple[int, ...], orders: tuple[int, ...]) -> FloatArray:
    """``c[q, t, r] = u_q^(r - o_t) / (r - o_t)!`` for ``r >= o_t`` (else 0), shape ``(Q, T, R)``.

    Examples
    --------
    >>> taylor_factors(np.array([0.5]), (3, 4, 5), (3,)).tolist()
    [[[1.0, 0.5, 0.125]]]
    """
    rs = np.array(taylor)
    out = np.zeros((len(u), len(orders), len(taylor)))
    for t, o in enumerate(orders):
        for j, r in enumerate(rs):
            if r >= o:
                out[:, t, j] = u ** (r - o) / factorial(int(r - o))
    return out


def _anchor_fits(
    x: FloatArray,
    f: FloatArray,
    anchors: FloatArray,
    h: float,
    degree: int,
    taylor: tuple[int, ...],
    window: str,
    max_neighbours: int | None,
    counts: FloatArray | None,
    need_norm: bool,
    block: int,
) -> tuple[FloatArray, FloatArray | None]:
    """Taylor coefficients ``E[a, r] = h^r D_r(a)`` ``(A, R, k)``, weight Grams ``(A, R, R)``."""
    R = len(taylor)
    lo = np.searchsorted(x, anchors - TAPER * h)
    hi = np.searchsorted(x, anchors + TAPER * h, "right")
    width = int((hi - lo).max()) + 1
    if max_neighbours is not None:
        width = min(width, max_neighbours + 1)
    per = max(1, block // (width * (R + f.shape[1])))
    E = np.empty((len(anchors), R, f.shape[1]))
    M = np.empty((len(anchors), R, R)) if need_norm else None
    hr = h ** np.array(taylor, dtype=np.float64)
    for start in range(0, len(anchors), per):
        sl = slice(start, start + per)
        ww = corrected_weights_1d(x, anchors[sl], h, degree, taylor, window, max_neighbours, counts)
        w = ww.weights * hr[None, None, :]
        E[sl] = np.einsum("amr,amk->ark", w, f[ww.index])
        if M is not None:
            inv = 1.0 if counts is None else 1.0 / counts[ww.index][:, :, None]
            M[sl] = np.einsum("amr,ams->ars", w, w * inv)
    return E, M


def anchored_weight_matrix(
    x: FloatArray,
    queries: FloatArray,
    h: float,
    degree: int,
    order: int = 3,
    window: str = "triweight",
    max_neighbours: int | None = None,
    counts: FloatArray | None = None,
    factors: bool = False,
) -> Any:
    """The linear map of :func:`anchored_1d` as a sparse ``(Q, n)`` matrix: ``W @ f``.

    ``W = C A``: ``A`` holds the anchors' weight vectors, one row per (anchor,
    Taylor order), and ``C`` each query's blend of Taylor factors, at most
    ``2 (p - order + 1)`` non-zeros per row.  ``max_neighbours`` and ``counts``
    are those of :func:`anchored_1d`, so ``W @ f`` is its estimate to rounding.
    """
    grid = AnchorGrid.for_data(x, h)
    if grid.finer_than_data(len(x)):
        ww = corrected_weights_1d(x, queries, h, degree, (order,), window, max_neighbours, counts)
        rows = np.repeat(np.arange(len(queries)), ww.index.shape[1])
        shape = (len(queries), len(x))
        out = sparse.csr_array((ww.weights[:, :, 0].ravel(), (rows, ww.index.ravel())), shape)
        out.eliminate_zeros()
        return out
    h = grid.h
    needed = needed_anchors(grid, queries)
    anchors = grid.position(needed)
    taylor = tuple(range(order, degree + 1))
    R = len(taylor)
    ww = corrected_weights_1d(x, anchors, h, degree, taylor, window, max_neighbours, counts)
    m = ww.index.shape[1]
    hr = h ** np.array(taylor, dtype=np.float64)
    rows = np.repeat(np.arange(len(anchors) * R), m)
    vals = (ww.weights * hr[None, None, :]).transpose(0, 2, 1).ravel()
    cols = np.repeat(ww.index, R, axis=0).ravel()
    A = sparse.csr_array((vals, (rows, cols)), (len(anchors) * R, len(x)))
    left, lam = grid.locate(queries)
    data, rows_c, cols_c = [], [], []
    for side, weight in ((left, 1.0 - lam), (left + 1, lam)):
        keep = np.flatnonzero(weight > 0)
        a = np.searchsorted(needed, side[keep])
        c = taylor_factors((queries[keep] - anchors[a]) / h, taylor, (order,))[:, 0, :]
        data.append((c * weight[keep, None]).ravel() / h**order)
        rows_c.append(np.repeat(keep, R))
        cols_c.append((a[:, None] * R + np.arange(R)[None, :]).ravel())
    shape = (len(queries), len(anchors) * R)
    C = sparse.csr_array(
        (np.concatenate(data), (np.concatenate(rows_c), np.concatenate(cols_c))), shape
    )
    if factors:
        return C, A
    out = sparse.csr_array(C @ A)
    out.eliminate_zeros()
    return out
