"""SPH kernels of the seed paper, evaluated on arrays.

Every kernel is a function of the signed separation ``r = x - x'`` and the
smoothing length ``h``; it vanishes for ``|r| > support * h``.  Conventions
follow the paper (Yaiche & Zaoui, 2021) with the errata applied:

* the moment of a kernel ``K`` about ``x`` is, as in eq. (6) first line and
  eq. (17),

  .. math:: M_i = \\int (x' - x)^i K(x - x')\\,dx' = \\int (-r)^i K(r)\\,dr,

* the new third-derivative kernel ``psi`` is the *odd* step function of the
  errata, giving ``M0..M5 = 0, 0, 0, 6, 0, 5 h^2``; the final display of the
  paper's section 2.2.3 prints ``+16/h^4`` on ``(h/2, h]``, a typo.

``delta``, ``delta1`` and ``delta2`` are the discontinuous kernels of section
2.1 (``delta'`` and ``delta''`` estimate f' and f'' with ``M1 = 1`` and
``M2 = 2``).  The cubic B-spline and the (truncated) Gaussian are the smooth
SPH kernels of section 2.1, with the 1-D normalisation ``alpha_1`` and their
first and second ``r``-derivatives, which the CSPM scheme uses for f' and f''.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "Kernel",
    "KERNELS",
    "psi",
    "delta",
    "delta1",
    "delta2",
    "cubic_spline",
    "cubic_spline_d1",
    "cubic_spline_d2",
    "gaussian",
    "gaussian_d1",
    "gaussian_d2",
    "window_weight",
    "WINDOWS",
    "kernel_moment",
]

FloatArray = NDArray[np.float64]


def _asr(r: ArrayLike, h: float) -> tuple[FloatArray, float]:
    h = float(h)
    if not np.isfinite(h) or h <= 0:
        raise ValueError(f"smoothing length h must be a positive finite number, got {h!r}")
    return np.asarray(r, dtype=np.float64), h


def psi(r: ArrayLike, h: float) -> FloatArray:
    """The paper's third-derivative kernel (errata, odd form).

    .. math::
        \\psi(r) = \\frac{1}{h^4}\\begin{cases}
            16 & -h \\le r \\le -h/2 \\\\
           -48 & -h/2 < r \\le 0 \\\\
            48 & 0 < r \\le h/2 \\\\
           -16 & h/2 < r \\le h \\\\
             0 & \\text{elsewhere}\\end{cases}

    With this kernel, eq. (3) ``<f'''>(x) = \\int f(x') psi(x - x') dx'`` has
    moments ``M0 = M1 = M2 = M4 = 0``, ``M3 = 6``, ``M5 = 5 h^2`` (eqs. (5)-(6);
    the constants solve eqs. (7)-(9) with ``a = h/2``) and bias
    ``(h^2/24) f^(5)(x)``.

    Parameters
    ----------
    r : array_like
        Signed separations ``r = x - x'``.
    h : float
        Smoothing length, positive and finite.

    Returns
    -------
    ndarray
        The kernel at ``r``, the shape of ``r``.

    Raises
    ------
    ValueError
        If ``h`` is not positive and finite.
    """
    r, h = _asr(r, h)
    c = 1.0 / h**4
    out = np.zeros_like(r)
    out[(r >= -h) & (r <= -h / 2)] = 16.0 * c
    out[(r > -h / 2) & (r <= 0)] = -48.0 * c
    out[(r > 0) & (r <= h / 2)] = 48.0 * c
    out[(r > h / 2) & (r <= h)] = -16.0 * c
    return out


def delta(r: ArrayLike, h: float) -> FloatArray:
    """Box kernel ``1/(2h)`` on ``[-h, h]`` (section 2.1); ``M0 = 1``.

    Parameters
    ----------
    r : array_like
        Signed separations ``r = x - x'``.
    h : float
        Smoothing length, positive and finite.

    Returns
    -------
    ndarray
        The kernel at ``r``, the shape of ``r``.

    Raises
    ------
    ValueError
        If ``h`` is not positive and finite.
    """
    r, h = _asr(r, h)
    return np.where(np.abs(r) <= h, 0.5 / h, 0.0)


def delta1(r: ArrayLike, h: float) -> FloatArray:
    """Step kernel delta' (section 2.1): ``1/h^2`` on ``[-h, 0]``, ``-1/h^2`` on ``(0, h]``.

    Its moments are ``M0 = 0, M1 = 1``, so it estimates f'.

    Parameters
    ----------
    r : array_like
        Signed separations ``r = x - x'``.
    h : float
        Smoothing length, positive and finite.

    Returns
    -------
    ndarray
        The kernel at ``r``, the shape of ``r``.

    Raises
    ------
    ValueError
        If ``h`` is not positive and finite.
    """
    r, h = _asr(r, h)
    out = np.zeros_like(r)
    out[(r >= -h) & (r <= 0)] = 1.0 / h**2
    out[(r > 0) & (r <= h)] = -1.0 / h**2
    return out


def delta2(r: ArrayLike, h: float) -> FloatArray:
    """Step kernel delta'' (section 2.1): ``4/h^3`` for ``h/2 < |r| <= h``, ``-4/h^3`` inside.

    Its moments are ``M0 = M1 = 0, M2 = 2``, so it estimates f''.  The paper
    leaves ``|r| = h/2`` and ``|r| = h`` open; here ``|r| = h/2`` belongs to the
    inner step and ``|r| = h`` to the outer one, matching ``psi``'s closed support.

    Parameters
    ----------
    r : array_like
        Signed separations ``r = x - x'``.
    h : float
        Smoothing length, positive and finite.

    Returns
    -------
    ndarray
        The kernel at ``r``, the shape of ``r``.

    Raises
    ------
    ValueError
        If ``h`` is not positive and finite.
    """
    r, h = _asr(r, h)
    a = np.abs(r)
    out = np.zeros_like(r)
    out[a <= h / 2] = -4.0 / h**3
    out[(a > h / 2) & (a <= h)] = 4.0 / h**3
    return out


def cubic_spline(r: ArrayLike, h: float) -> FloatArray:
    """Cubic B-spline ``W(R, h)``, ``R = |r|/h``, support ``2h``, ``alpha_1 = 1/h``.

    .. math::
        W = \\alpha_1 \\begin{cases} 2/3 - R^2 + R^3/2 & 0 \\le R < 1 \\\\
        (2 - R)^3/6 & 1 \\le R < 2 \\\\ 0 & R \\ge 2 \\end{cases}

    Parameters
    ----------
    r : array_like
        Signed separations ``r = x - x'``.
    h : float
        Smoothing length, positive and finite.

    Returns
    -------
    ndarray
        The kernel at ``r``, the shape of ``r``.

    Raises
    ------
    ValueError
        If ``h`` is not positive and finite.
    """
    r, h = _asr(r, h)
    R = np.abs(r) / h
    inner = 2.0 / 3.0 - R**2 + 0.5 * R**3
    outer = (2.0 - R) ** 3 / 6.0
    return np.where(R < 1, inner, np.where(R < 2, outer, 0.0)) / h


def cubic_spline_d1(r: ArrayLike, h: float) -> FloatArray:
    """``dW/dr`` of :func:`cubic_spline`; as a derivative kernel ``M1 = 1``.

    Parameters
    ----------
    r : array_like
        Signed separations ``r = x - x'``.
    h : float
        Smoothing length, positive and finite.

    Returns
    -------
    ndarray
        The kernel at ``r``, the shape of ``r``.

    Raises
    ------
    ValueError
        If ``h`` is not positive and finite.
    """
    r, h = _asr(r, h)
    R = np.abs(r) / h
    s = np.sign(r)
    inner = -2.0 * R + 1.5 * R**2
    outer = -0.5 * (2.0 - R) ** 2
    return s * np.where(R < 1, inner, np.where(R < 2, outer, 0.0)) / h**2


def cubic_spline_d2(r: ArrayLike, h: float) -> FloatArray:
    """``d^2W/dr^2`` of :func:`cubic_spline`; as a derivative kernel ``M2 = 2``.

    Parameters
    ----------
    r : array_like
        Signed separations ``r = x - x'``.
    h : float
        Smoothing length, positive and finite.

    Returns
    -------
    ndarray
        The kernel at ``r``, the shape of ``r``.

    Raises
    ------
    ValueError
        If ``h`` is not positive and finite.
    """
    r, h = _asr(r, h)
    R = np.abs(r) / h
    inner = -2.0 + 3.0 * R
    outer = 2.0 - R
    return np.where(R < 1, inner, np.where(R < 2, outer, 0.0)) / h**3


def gaussian(r: ArrayLike, h: float) -> FloatArray:
    """Gaussian ``alpha_1 exp(-R^2)`` truncated at ``R = 2``, ``alpha_1 = 1/(sqrt(pi) h)``.

    The truncation keeps the paper's support ``2h``; the lost mass is
    ``1 - erf(2) = 4.7e-3``, which the CSPM normalisation absorbs.

    Parameters
    ----------
    r : array_like
        Signed separations ``r = x - x'``.
    h : float
        Smoothing length, positive and finite.

    Returns
    -------
    ndarray
        The kernel at ``r``, the shape of ``r``.

    Raises
    ------
    ValueError
        If ``h`` is not positive and finite.
    """
    r, h = _asr(r, h)
    R = np.abs(r) / h
    return np.where(R <= 2, np.exp(-(R**2)), 0.0) / (np.sqrt(np.pi) * h)


def gaussian_d1(r: ArrayLike, h: float) -> FloatArray:
    """``dW/dr`` of :func:`gaussian` inside its support.

    Parameters
    ----------
    r : array_like
        Signed separations ``r = x - x'``.
    h : float
        Smoothing length, positive and finite.

    Returns
    -------
    ndarray
        The kernel at ``r``, the shape of ``r``.

    Raises
    ------
    ValueError
        If ``h`` is not positive and finite.
    """
    r, h = _asr(r, h)
    q = r / h
    return np.where(np.abs(q) <= 2, -2.0 * q * np.exp(-(q**2)), 0.0) / (np.sqrt(np.pi) * h**2)


def gaussian_d2(r: ArrayLike, h: float) -> FloatArray:
    """``d^2W/dr^2`` of :func:`gaussian` inside its support.

    Parameters
    ----------
    r : array_like
        Signed separations ``r = x - x'``.
    h : float
        Smoothing length, positive and finite.

    Returns
    -------
    ndarray
        The kernel at ``r``, the shape of ``r``.

    Raises
    ------
    ValueError
        If ``h`` is not positive and finite.
    """
    r, h = _asr(r, h)
    q = r / h
    return np.where(np.abs(q) <= 2, (4.0 * q**2 - 2.0) * np.exp(-(q**2)), 0.0) / (
        np.sqrt(np.pi) * h**3
    )


@dataclass(frozen=True)
class Kernel:
    """A kernel with its support radius in units of ``h``.

    Parameters
    ----------
    name : str
        Registry name.
    function : callable
        ``function(r, h)`` evaluated elementwise on ``r = x - x'``.
    support : float
        The kernel vanishes for ``|r| > support * h``.
    order : int
        Which derivative it estimates (0 for a smoothing kernel).
    """

    name: str
    function: Callable[[ArrayLike, float], FloatArray]
    support: float
    order: int

    def __call__(self, r: ArrayLike, h: float) -> FloatArray:
        return self.function(r, h)


KERNELS: dict[str, Kernel] = {
    k.name: k
    for k in (
        Kernel("psi", psi, 1.0, 3),
        Kernel("delta", delta, 1.0, 0),
        Kernel("delta1", delta1, 1.0, 1),
        Kernel("delta2", delta2, 1.0, 2),
        Kernel("cubic_spline", cubic_spline, 2.0, 0),
        Kernel("cubic_spline_d1", cubic_spline_d1, 2.0, 1),
        Kernel("cubic_spline_d2", cubic_spline_d2, 2.0, 2),
        Kernel("gaussian", gaussian, 2.0, 0),
        Kernel("gaussian_d1", gaussian_d1, 2.0, 1),
        Kernel("gaussian_d2", gaussian_d2, 2.0, 2),
    )
}


# Window weights for the moment-corrected scheme, as functions of the scaled
# distance q = |x_j - c| / h on the support [0, 1].  They only shape the local
# least-squares fit; the discrete moment conditions are enforced exactly.
WINDOWS: dict[str, Callable[[FloatArray], FloatArray]] = {
    "uniform": lambda q: np.where(q <= 1.0, 1.0, 0.0),
    "epanechnikov": lambda q: np.clip(1.0 - q * q, 0.0, None),
    "biweight": lambda q: np.clip(1.0 - q * q, 0.0, None) ** 2,
    "triweight": lambda q: np.clip(1.0 - q * q, 0.0, None) ** 3,
    "cubic_spline": lambda q: cubic_spline(2.0 * q, 1.0),
    "gaussian": lambda q: np.where(q <= 1.0, np.exp(-4.0 * q * q), 0.0),
}


def window_weight(q: ArrayLike, window: str = "triweight") -> FloatArray:
    """Weight of a neighbour at scaled distance ``q = |x_j - c|/h`` (``0`` beyond 1).

    Parameters
    ----------
    q : array_like
        Non-negative scaled distances.
    window : str
        One of :data:`WINDOWS`.

    Returns
    -------
    ndarray
        Weights in ``[0, 1]``, the shape of ``q``.

    Raises
    ------
    ValueError
        For an unknown ``window``.
    """
    try:
        fn = WINDOWS[window]
    except KeyError:
        raise ValueError(f"unknown window {window!r}; choose one of {sorted(WINDOWS)}") from None
    return fn(np.asarray(q, dtype=np.float64))


def kernel_moment(kernel: Kernel, i: int, h: float, pieces: int = 64) -> float:
    """Continuous moment ``M_i = \\int (-r)^i K(r) dr`` by composite Gauss-Legendre quadrature.

    The support is split at every multiple of ``h/2`` (the step kernels'
    breakpoints) and each piece into ``pieces`` panels of 12 Gauss nodes, so
    the piecewise-polynomial kernels integrate exactly up to rounding and the
    Gaussian to about 1e-15.

    Parameters
    ----------
    kernel : Kernel
        The kernel and its support.
    i : int
        Moment order, as in eq. (6) (first line) and eq. (17).
    h : float
        Smoothing length.
    pieces : int
        Panels per ``h/2`` piece of the support.

    Returns
    -------
    float
        ``M_i``.
    """
    breaks = np.arange(-2 * kernel.support, 2 * kernel.support + 1) * (h / 2)
    panel = np.linspace(0.0, 1.0, pieces + 1)
    lo = (breaks[:-1, None] + np.diff(breaks)[:, None] * panel[None, :-1]).ravel()
    width = float(np.diff(breaks)[0]) / pieces
    nodes, wts = np.polynomial.legendre.leggauss(12)
    r = lo[:, None] + 0.5 * width * (nodes[None, :] + 1.0)
    return float(0.5 * width * np.sum(wts[None, :] * (-r) ** i * kernel(r, h)))
