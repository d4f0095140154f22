"""Noise level from divided differences of every order 1-8: noise plateaus, signal decays.

A difference-based estimator (Rice 1984; Gasser, Sroka & Jennen-Steinmetz
1986; Hall, Kay & Titterington 1990) reads the noise from pseudo-residuals of
a few neighbours.  Here the pseudo-residual of order ``k`` at window ``i`` is
the normalised ``k``-th divided difference over particles ``i .. i + k``,

.. math::
    e^{(k)}_i = \\frac{\\sum_{j=0}^{k} c_{ij} f_{i+j}}
                      {\\sqrt{\\sum_j c_{ij}^2 / m_{i+j}}},
    \\qquad c_{ij} = \\prod_{l \\ne j} \\frac{1}{u_{i+j} - u_{i+l}},

in local scaled coordinates ``u = (x - x_i) / (x_{i+k} - x_i)`` (the scale
cancels in the ratio), ``m`` the multiplicity of a merged duplicate.  White
noise of standard deviation ``sigma`` gives ``Var e^{(k)} = sigma^2`` at every
order; a smooth signal gives ``f^{(k)}(xi) / k!`` times the normalisation,
which falls geometrically with ``k`` -- by about ``1 / sin(omega dx / 2)`` per
order for an oscillation of angular frequency ``omega`` -- however barely the
signal is resolved.  So

.. math:: \\hat\\sigma_k = 1.4826\\,\\mathrm{median}_i |e^{(k)}_i|

decays while the signal dominates and stays flat once the noise does.  The
estimate is the median of the :data:`TAIL` highest orders; still falling by
more than :data:`DECAY_RATIO` from the second-highest order to the highest,
the signal is not resolved down to its noise, and the smallest value is only
an upper bound (``resolved`` is ``False``).  The tail, not the smallest value,
is the level: a rounding pattern that is not white (float32 samples of a
smooth function) dips at one low order.  Pilot-fit estimates
(:mod:`sph3learn.selection.noise`) read leaked signal as noise where the
sampling barely resolves the signal (11 samples per period: 0.02 for exact
data); the differences read 1e-4 there and say it is a bound.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .noise import MAD_TO_SIGMA

FloatArray = NDArray[np.float64]

ORDERS = tuple(range(1, 9))
"""Difference orders read."""

MAX_WINDOWS = 20000
"""Windows per order, spread evenly by rank (the median's relative error is then
about 1%)."""

TAIL = 3
"""Highest orders whose median is the noise level."""

DECAY_RATIO = 1.5
"""Still falling by this factor from the second-highest order to the highest: no plateau."""

COLUMN_BLOCK = 4_000_000
"""Samples gathered at once (windows x particles x columns): 32 MB."""


@dataclass(frozen=True)
class DifferenceNoise:
    """What the differences say about each column's noise.

    Attributes
    ----------
    sigma : ndarray (k,)
        The level of the highest orders, or the smallest estimate where they still fall.
    resolved : ndarray (k,) of bool
        ``True`` where the estimates reach a plateau (``sigma`` is the noise);
        ``False`` where they still fall at the highest order (``sigma`` bounds it).
    by_order : ndarray (len(ORDERS), k)
        ``sigma_k`` per order and column.
    """

    sigma: FloatArray
    resolved: NDArray[np.bool_]
    by_order: FloatArray


def difference_sigmas(
    x: FloatArray,
    f: FloatArray,
    counts: FloatArray | None = None,
    orders: tuple[int, ...] = ORDERS,
) -> FloatArray:
    """Robust ``sigma_k`` from normalised ``k``-th divided differences, per order and column.

    Parameters
    ----------
    x : ndarray (n,)
        Sorted distinct positions.
    f : ndarray (n, c)
        Samples.
    counts : ndarray (n,), optional
        Multiplicities of merged duplicates (a merged sample has variance ``sigma^2 / m``).
    orders : tuple of int
        Difference orders.

    Returns
    -------
    ndarray (len(orders), c)
        ``nan`` for an order with fewer than 8 windows.

    Examples
    --------
    >>> x = np.linspace(0, 1, 2000)
    >>> noise = 1e-3 * np.random.default_rng(0).normal(size=2000)
    >>> s = difference_sigmas(x, (np.sin(3 * x) + noise)[:, None])[:, 0]
    >>> bool(np.all(np.abs(s[1:] / 1e-3 - 1) < 0.1))
    True
    """
    n = len(x)
    out = np.full((len(orders), f.shape[1]), np.nan)
    for row, k in enumerate(orders):
        windows = n - k
        if windows < 8:
            continue
        start = np.unique(np.linspace(0, windows - 1, min(windows, MAX_WINDOWS)).round())
        index = start.astype(np.intp)[:, None] + np.arange(k + 1)[None, :]  # (W, k + 1)
        xs = x[index]
        u = (xs - xs[:, :1]) / (xs[:, -1:] - xs[:, :1])  # local scaled coordinates in [0, 1]
        gaps = u[:, :, None] - u[:, None, :]
        diagonal = np.arange(k + 1)
        gaps[:, diagonal, diagonal] = 1.0
        c = 1.0 / np.prod(gaps, axis=2)
        spread = c**2 if counts is None else c**2 / counts[index]
        c = c / np.sqrt(spread.sum(axis=1, keepdims=True))
        step = max(1, COLUMN_BLOCK // (len(start) * (k + 1)))  # bounded (W, k + 1, cols)
        for lo in range(0, f.shape[1], step):
            e = np.einsum("wj,wjc->wc", c, f[index, lo : lo + step])
            out[row, lo : lo + step] = MAD_TO_SIGMA * np.median(np.abs(e), axis=0)
    return out


def difference_noise(
    x: FloatArray, f: FloatArray, counts: FloatArray | None = None
) -> DifferenceNoise:
    """Each column's noise level, and whether the differences resolve it (module docstring).

    Parameters
    ----------
    x : ndarray (n,)
        Sorted distinct positions.
    f : ndarray (n, c)
        Samples.
    counts : ndarray (n,), optional
        Multiplicities of merged duplicates.

    Returns
    -------
    DifferenceNoise

    Examples
    --------
    >>> x = np.arange(400.0)
    >>> signal = np.sin(2 * np.pi * x / 11)  # 11 samples per period
    >>> noisy = signal + 2e-3 * np.random.default_rng(0).normal(size=400)
    >>> d = difference_noise(x, np.column_stack([signal, noisy]))
    >>> d.resolved.tolist(), bool(d.sigma[0] < 2e-4), bool(abs(d.sigma[1] / 2e-3 - 1) < 0.2)
    ([False, True], True, True)
    """
    by_order = difference_sigmas(x, f, counts)
    usable = np.isfinite(by_order[:, 0])
    if usable.sum() < 2:
        k = f.shape[1]
        return DifferenceNoise(np.full(k, np.inf), np.zeros(k, dtype=bool), by_order)
    s = by_order[usable]
    level = np.median(s[-TAIL:], axis=0)
    falling = s[-2] > DECAY_RATIO * s[-1]
    return DifferenceNoise(np.where(falling, s.min(axis=0), level), ~falling, by_order)


LEAK_RATIO = 1.5
"""A pilot-fit ``sigma`` above this many times the differences' reads leaked signal."""


def cap_pilot_noise(
    pilot: FloatArray, differences: DifferenceNoise
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """The pilot fits' ``sigma``, unless it reads signal the differences do not.

    Where the pilot exceeds :data:`LEAK_RATIO` times the differences' level it
    has read a barely resolved signal as noise.  Then the differences' plateau
    is the noise where they reach one; where they do not, the noise is below
    what any estimate here can tell from the signal, and the data count as
    exact (``0``): the exact-data choice, which checks each window's misfit,
    follows the signal.

    Parameters
    ----------
    pilot : ndarray (k,)
        Pilot-fit ``sigma`` per column (:func:`~sph3learn.selection.noise.noise_std`).
    differences : DifferenceNoise
        The differences' reading (:func:`difference_noise`).

    Returns
    -------
    sigma : ndarray (k,)
    leaked : ndarray (k,) of bool
        Columns whose pilot ``sigma`` was replaced.

    Examples
    --------
    >>> d = DifferenceNoise(np.array([1e-4, 2e-3, 1e-3]), np.array([False, True, True]),
    ...                     np.zeros((8, 3)))
    >>> sigma, leaked = cap_pilot_noise(np.array([0.02, 0.02, 1.1e-3]), d)
    >>> sigma.tolist(), leaked.tolist()
    ([0.0, 0.002, 0.0011], [True, True, False])
    """
    leaked = pilot > LEAK_RATIO * differences.sigma
    replaced = np.where(differences.resolved, differences.sigma, 0.0)
    return np.where(leaked, replaced, pilot), leaked
