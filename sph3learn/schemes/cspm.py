"""Scheme 3 of the paper: the CSPM correction of the kernel sums, eqs. (14)-(17).

For a kernel ``K`` that estimates the ``k``-th derivative (``psi`` for
``k = 3``; ``delta'``, ``delta''`` or the derivatives of the cubic spline and
Gaussian for ``k = 1, 2``), the Taylor expansion of eq. (14) gives

.. math::
    f^{(k)}(x_i) = k!\\, \\frac{\\langle f^{(k)}(x_i) \\rangle
        - \\sum_{m<k} M_m f^{(m)}(x_i)/m!}{M_k},

eq. (15) for ``k = 3``, with the particle sums (16)-(17)

.. math::
    \\langle f^{(k)}(x_i)\\rangle = \\sum_j f_j K(x_i - x_j) \\Delta x_j,\\qquad
    M_m = \\sum_j (x_j - x_i)^m K(x_i - x_j) \\Delta x_j

over the particles in the kernel's support.  The numerator is evaluated in the
equivalent, better-conditioned form ``sum_j [f_j - T_{k-1}(x_j)] K_ij dx_j``,
with ``T_{k-1}`` the Taylor polynomial of degree ``k - 1`` about ``x_i``, in
scaled offsets ``(x_j - x_i)/h``.  The same function serves ``k = 1, 2`` (the
CSPM estimates of f' and f'' of Chen et al., 1999) and ``k = 3``.
"""

from __future__ import annotations

from math import factorial

import numpy as np
from numpy.typing import NDArray

from ..kernels import Kernel
from ..local.neighbourhoods import DEFAULT_BLOCK, chunks, interval_bounds, padded_windows

FloatArray = NDArray[np.float64]

MOMENT_RTOL = 1e-8
"""A query whose ``|M_k|`` falls below this fraction of ``sum_j |x_j - x_i|^k
|K_ij| dx_j`` has a degenerate discrete moment: the correction is undefined."""


def cspm_derivative(
    order: int,
    kernel: Kernel,
    h: float,
    x: FloatArray,
    f: FloatArray,
    volumes: FloatArray,
    queries: FloatArray,
    lower: list[FloatArray],
    block: int = DEFAULT_BLOCK,
) -> FloatArray:
    """CSPM estimate of ``f^(order)`` at ``queries``, eq. (15) generalised.

    Parameters
    ----------
    order : int
        Derivative order ``k`` (1, 2 or 3).
    kernel : Kernel
        A kernel estimating the ``k``-th derivative.
    h : float
        Its smoothing length; the sums run over ``|x_j - x_i| <= support * h``.
    x, f, volumes : ndarray (n,), (n, c), (n,)
        Sorted particles, samples and volumes ``dx_j``.
    queries : ndarray (Q,)
        Query positions.
    lower : list of ndarray (Q, c)
        ``f, f', ..., f^(k-1)`` at the queries.

    Returns
    -------
    ndarray (Q, c)

    Raises
    ------
    ValueError
        Where the discrete moment ``M_k`` of a query vanishes.
    """
    radius = kernel.support * h
    lo, hi = interval_bounds(x, queries - radius, queries + radius)
    out = np.empty((len(queries), f.shape[1]))
    width = int((hi - lo).max()) if len(lo) else 1
    for part in chunks(len(queries), max(width, 1) * (order + 2), block):
        index, valid = padded_windows(lo[part], hi[part], len(x))
        q = queries[part]
        r = x[index] - q[:, None]
        kw = kernel(-r, h) * volumes[index] * valid  # K(x_i - x_j) dx_j
        u = r / h
        taylor = np.zeros(index.shape + (f.shape[1],))
        for m, fm in enumerate(lower):
            taylor += (fm[part][:, None, :] * h**m / factorial(m)) * (u**m)[:, :, None]
        num = np.einsum("qj,qjc->qc", kw, f[index] - taylor)
        moment = np.einsum("qj,qj->q", kw, u**order)
        scale = np.einsum("qj,qj->q", np.abs(kw), np.abs(u) ** order)
        bad = ~(np.abs(moment) > MOMENT_RTOL * scale)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"CSPM: the discrete moment M{order} vanishes at query x={q[i]!r} "
                f"({int(valid[i].sum())} particles within {radius:g}); use a larger h or "
                "scheme='corrected'"
            )
        out[part] = factorial(order) * num / (moment[:, None] * h**order)
    return out
