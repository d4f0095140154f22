"""The moment-corrected scheme: discrete weights that satisfy the paper's moments exactly.

The paper builds ``psi`` so that its *continuous* moments are ``M0 = M1 = M2 =
M4 = 0`` and ``M3 = 6`` (eqs. 5-6).  On scattered particles the *discrete*
moments drift far from those values, which is why scheme 3 does not converge.
This scheme instead constructs, for every query ``x``, weights ``w_j`` over its
neighbours such that

.. math:: \\sum_j w_j (x_j - x)^k = k!\\,\\delta_{k3}, \\qquad k = 0, \\dots, p,

which makes the estimate ``sum_j w_j f_j`` exact for every polynomial of degree
``p`` (a reproducing-kernel / finite-particle / moving-least-squares estimate).
Among all weights with these moments we take the ones of a window-weighted
least-squares polynomial fit: with scaled local coordinates
``u_j = (x_j - c)/h``, window weights ``W_j = W(|u_j|)`` and a basis
``phi_a(u)`` of polynomials of degree ``<= p``,

.. math::
    G = \\Phi^T \\mathrm{diag}(W) \\Phi, \\qquad
    w_j = W_j\\, \\phi(u_j)^T G^{-1} D^{(3)}\\phi(u_0)\\, h^{-3},

where ``D^(r) phi(u_0)`` is the ``r``-th derivative of the basis at the query
``u_0 = (x - c)/h``.  The same solve gives f, f' and f'' (orders 0-2) at no
extra cost, and in N-D any mixed partial ``d^alpha``.

Numerical care
--------------
* Coordinates are local and scaled, ``|u_j| <= 1``; the basis is the tensor
  Legendre basis in ``u``, never raw monomials of ``x``.
* ``G`` is symmetrically equilibrated to unit diagonal and factored by a
  batched Cholesky decomposition.  The ratio of its smallest to largest pivot,
  ``rcond``, is reported for every query; for an equilibrated SPD matrix
  ``1/rcond`` is a lower bound on ``cond(G)``.  One step of iterative
  refinement on the moment conditions follows (residual ``Phi^T w - D`` from
  the weights themselves), which removes the error of squaring the condition
  in forming ``G`` (measured: docs/measurements.md).  The normal equations
  suffice because the Legendre basis on ``[-1, 1]`` keeps ``cond(G)``
  moderate, so the weights carry a relative error ``<~ eps * cond(G)``; a
  query whose ``rcond`` falls below :data:`RCOND_MIN` is treated as singular.
* Singular or degenerate neighbourhoods are widened by the drivers
  (:func:`sph3learn.local.windows.widen_until_solvable`) or reported with a
  ``ValueError``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

RCOND_MIN = 1e-6
"""Smallest acceptable pivot ratio of the equilibrated Gram matrix; a fit below it is
widened.  Windows of a uniform grid sit at 0.04 or above (degrees 4-12, the smallest
windows); scattered windows of a few particles beyond ``p + 1`` fall below 1e-6, and there
f''' was off by up to 9 times its size (degree 12) with no warning, while every window at
or above 1e-6 stayed within 1e-3 of it (measured: docs/measurements.md).  Was 1e-10, the
bound ``eps / rcond`` of the weights' own rounding."""

RCOND_FLOOR = 1e-10
"""Smallest pivot ratio a fit at its widest window is kept at (no wider one exists):
the bound ``eps / rcond`` of the weights' own rounding is then 2e-6."""


@lru_cache(maxsize=64)
def multi_indices(dim: int, degree: int) -> NDArray[np.intp]:
    """Exponents ``a`` with ``|a| <= degree`` in ``dim`` variables, by total degree.

    Parameters
    ----------
    dim : int
        Number of variables ``d``.
    degree : int
        Largest total degree ``p``.

    Returns
    -------
    ndarray (C(p + d, d), d) of int
        One multi-index per row, by total degree, then in reverse lexicographic order.

    Examples
    --------
    >>> multi_indices(2, 1).tolist()
    [[0, 0], [1, 0], [0, 1]]
    """
    rows = [
        a
        for total in range(degree + 1)
        for a in itertools.product(range(total + 1), repeat=dim)
        if sum(a) == total
    ]
    rows.sort(key=lambda a: (sum(a), tuple(-v for v in a)))
    return np.array(rows, dtype=np.intp).reshape(-1, dim)


def legendre_table(u: FloatArray, degree: int, max_deriv: int = 0) -> FloatArray:
    """Legendre polynomials and their derivatives at ``u``.

    From the three-term recurrence ``(k+1) P_{k+1} = (2k+1) u P_k - k P_{k-1}``
    differentiated ``r`` times:
    ``(k+1) P_{k+1}^{(r)} = (2k+1)(u P_k^{(r)} + r P_k^{(r-1)}) - k P_{k-1}^{(r)}``.
    The table is filled degree-major (each ``P_k^{(r)}`` contiguous) and returned
    as a view with the degree last, which keeps the writes contiguous
    (measured: docs/measurements.md).

    Parameters
    ----------
    u : array_like
        Evaluation points.
    degree : int
        Highest polynomial degree.
    max_deriv : int
        Highest derivative order.

    Returns
    -------
    ndarray
        ``T`` of shape ``(max_deriv + 1,) + u.shape + (degree + 1,)`` with
        ``T[r, ..., k] = P_k^{(r)}(u)``.
    """
    u = np.asarray(u, dtype=np.float64)
    out = np.zeros((max_deriv + 1, degree + 1) + u.shape)
    out[0, 0] = 1.0
    if degree >= 1:
        out[0, 1] = u
        if max_deriv >= 1:
            out[1, 1] = 1.0
    for k in range(1, degree):
        for r in range(max_deriv + 1):
            term = out[r, k + 1]
            np.multiply(u, out[r, k], out=term)
            if r:
                term += r * out[r - 1, k]
            term *= (2 * k + 1) / (k + 1)
            term -= (k / (k + 1)) * out[r, k - 1]
    return np.moveaxis(out, 1, -1)


def basis_matrix(U: FloatArray, degree: int) -> FloatArray:
    """Tensor Legendre basis ``Phi[..., a] = prod_i P_{a_i}(U[..., i])``, ``|a| <= degree``.

    Parameters
    ----------
    U : ndarray (..., d)
        Scaled coordinates.
    degree : int
        Total degree ``p``.

    Returns
    -------
    ndarray (..., C(p + d, d))
        The basis, columns in the order of :func:`multi_indices`.
    """
    exps = multi_indices(U.shape[-1], degree)
    table = legendre_table(U, degree)[0]  # (..., d, degree+1)
    phi = table[..., 0, exps[:, 0]]
    for i in range(1, U.shape[-1]):
        phi = phi * table[..., i, exps[:, i]]
    return phi


def basis_derivatives(u0: FloatArray, degree: int, orders: NDArray[np.intp]) -> FloatArray:
    """``D[q, a, t] = d^{orders[t]} phi_a (u0[q])`` for multi-indices ``orders`` (T, d).

    Parameters
    ----------
    u0 : ndarray (Q, d)
        Scaled query positions.
    degree : int
        Total degree ``p``.
    orders : ndarray (T, d) of int
        Derivative multi-indices.

    Returns
    -------
    ndarray (Q, C(p + d, d), T)
        The derivatives of the basis at the queries.
    """
    exps = multi_indices(u0.shape[-1], degree)
    table = legendre_table(u0, degree, int(orders.max()))  # (R, Q, d, degree+1)
    out = np.ones((u0.shape[0], len(exps), len(orders)))
    for t, alpha in enumerate(orders):
        for i in range(u0.shape[-1]):
            out[:, :, t] *= table[alpha[i], :, i, :][:, exps[:, i]]
    return out


def batched_cholesky(G: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Cholesky factors of a stack of SPD matrices, tolerant of singular members.

    A non-positive pivot gives ``rcond = 0``; its factor is continued with a
    unit pivot so that the other members stay usable, and callers must discard
    members with ``rcond < RCOND_MIN``.

    Parameters
    ----------
    G : ndarray (Q, nb, nb)
        Symmetric matrices.

    Returns
    -------
    L : ndarray (Q, nb, nb)
        Lower triangular factors, ``G = L L^T`` where ``rcond > 0``.
    rcond : ndarray (Q,)
        Smallest pivot ``L_ii^2`` over the largest.
    """
    Q, nb, _ = G.shape
    L = np.zeros_like(G)
    piv = np.empty((Q, nb))
    for j in range(nb):
        d = G[:, j, j] - np.einsum("qk,qk->q", L[:, j, :j], L[:, j, :j])
        piv[:, j] = d
        good = d > 0
        root = np.sqrt(np.where(good, d, 1.0))
        L[:, j, j] = root
        if j + 1 < nb:
            rest = G[:, j + 1 :, j] - np.einsum("qik,qk->qi", L[:, j + 1 :, :j], L[:, j, :j])
            L[:, j + 1 :, j] = rest / root[:, None]
    big = piv.max(axis=1)
    small = piv.min(axis=1)
    rcond = np.where((small > 0) & (big > 0), small / np.where(big > 0, big, 1.0), 0.0)
    return L, rcond


def cholesky_solve(L: FloatArray, B: FloatArray) -> FloatArray:
    """Solve ``L L^T X = B`` for stacks ``L (Q, nb, nb)`` and ``B (Q, nb, T)``.

    Parameters
    ----------
    L : ndarray (Q, nb, nb)
        Factors from :func:`batched_cholesky`.
    B : ndarray (Q, nb, T)
        Right-hand sides.

    Returns
    -------
    ndarray (Q, nb, T)
        ``X``.
    """
    nb = L.shape[1]
    Y = np.empty_like(B)
    for i in range(nb):
        Y[:, i] = (B[:, i] - np.einsum("qk,qkt->qt", L[:, i, :i], Y[:, :i])) / L[:, i, i, None]
    X = np.empty_like(B)
    for i in range(nb - 1, -1, -1):
        back = np.einsum("qk,qkt->qt", L[:, i + 1 :, i], X[:, i + 1 :])
        X[:, i] = (Y[:, i] - back) / L[:, i, i, None]
    return X


@dataclass(frozen=True)
class LocalWeights:
    """Weights of a batch of local fits.

    Attributes
    ----------
    weights : ndarray (Q, m, T)
        ``weights[q, j, t]`` multiplies ``f`` at neighbour ``j`` of query ``q``
        to give the derivative ``orders[t]`` with respect to the *scaled*
        coordinate ``u`` (divide by ``h^|alpha|`` for ``x``).
    rcond : ndarray (Q,)
        Pivot ratio of the equilibrated Gram matrix (see module notes).
    """

    weights: FloatArray
    rcond: FloatArray


def local_polynomial_weights(
    U: FloatArray,
    W: FloatArray,
    u0: FloatArray,
    degree: int,
    orders: NDArray[np.intp],
    window: NDArray[np.intp] | None = None,
) -> LocalWeights:
    """Weights of the window-weighted degree-``degree`` local polynomial fit.

    The discrete form of the paper's moment conditions, eqs. (5)-(6), for every
    order in ``orders`` (module docstring).

    Parameters
    ----------
    U : ndarray (Q, m, d), or (V, m, d) with ``window``
        Scaled neighbour offsets ``(x_j - c)/h`` (padding rows may hold anything).
    W : ndarray (Q, m), or (V, m) with ``window``
        Non-negative window weights; 0 on padding.
    u0 : ndarray (Q, d)
        Scaled query position ``(x - c)/h``.
    degree : int
        Total polynomial degree ``p``.
    orders : ndarray (T, d) of int
        Derivative multi-indices to return.
    window : ndarray (Q,) of int, optional
        Query ``q`` uses window ``window[q]`` of ``U, W``: the basis, Gram matrix
        and factor are formed once per window (queries within ``h`` of an end
        share the clipped centre's), and every other step per query exactly as
        with the window repeated, so the weights are the same bits either way.

    Returns
    -------
    LocalWeights
        With ``sum_j weights[q, j, t] * (u_j - u0)^a = a! delta_{a, orders[t]}``
        for every ``|a| <= p`` wherever ``rcond >= RCOND_MIN``.
    """
    phi = basis_matrix(U, degree)  # (U, m, nb)
    wphi = phi * W[:, :, None]
    G = np.matmul(wphi.transpose(0, 2, 1), phi)
    diag = np.einsum("qii->qi", G)
    scale = 1.0 / np.sqrt(np.where(diag > 0, diag, np.inf))
    G *= scale[:, :, None] * scale[:, None, :]
    L, rcond = batched_cholesky(G)
    if window is not None:  # each query the same products as with its own copy of the window
        phi, wphi, L, scale, diag, rcond = (a[window] for a in (phi, wphi, L, scale, diag, rcond))
    D = basis_derivatives(u0, degree, orders)
    Z = cholesky_solve(L, D * scale[:, :, None]) * scale[:, :, None]
    weights = np.matmul(wphi, Z)
    # one step of iterative refinement on the moment conditions themselves:
    # the residual Phi^T w - D is formed from the weights, not from G, so the
    # step removes the error that forming G (squaring the condition) caused
    residual = D - np.matmul(phi.transpose(0, 2, 1), weights)
    weights += np.matmul(wphi, cholesky_solve(L, residual * scale[:, :, None]) * scale[:, :, None])
    rcond = np.where(np.all(diag > 0, axis=1), rcond, 0.0)
    return LocalWeights(weights=weights, rcond=rcond)
