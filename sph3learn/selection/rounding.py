"""Rounded data: x or f written with few decimals, or stored in float32.

**Positions.** A sample ``f_i = f(t_i)`` taken at a true position ``t_i`` but
recorded at ``x_i = t_i + d_i``, with ``d_i`` the rounding of ``t_i`` to a lattice
of quantum ``q_i`` (``10^-D`` for ``D`` decimals; the float32 spacing of ``x_i``),
carries the error

.. math:: f(t_i) - f(x_i) \\approx -f'(x_i)\\, d_i, \\qquad
    \\mathrm{sd} \\approx |f'(x_i)|\\, q_i / \\sqrt{12}.

It is not white: on a regular design the rounding pattern repeats along x, so
the pilot fits of :mod:`sph3learn.selection.noise` partly follow it and read a
noise level far below its size, while a third derivative amplifies it by
``h^-3``.  :func:`position_quantum` recognises such positions;
:func:`position_noise` gives the floor ``|f'| q / sqrt(12)`` that the noise level
``sigma(x)`` may not fall below, and :func:`restore_positions` the regular
design behind a rounded one.  Positions on an exactly uniform grid are a
design, not rounding (the grid itself lies on the lattice), and are not reported.

**Samples.** Samples on a lattice (:func:`lattice_quantum`: float32 values,
integer counts, a CSV with a few decimals) carry at least the rounding error
``q_i / sqrt(12)`` (the spacing of float32 grows with ``|f|``: heteroscedastic).
It, too, is not white on a regular design, and the pilots read less;
:func:`apply_sample_floor` keeps ``sigma(x)`` at or above it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..particles import grid_deviation
from .noise import NoiseProfile

FloatArray = NDArray[np.float64]

EPS = np.finfo(np.float64).eps
MAX_DECIMALS = 12
"""Most decimals :func:`position_quantum` tests."""

LATTICE_TOL = 1e-6
"""Decimal lattices are tested while the float64 rounding of ``v 10^D`` stays below
this many lattice units (a value counts as on the lattice when ``v 10^D`` is an
integer to 16 ulps: a float32 value is about 1e-8 relative off its decimal)."""

QUANTUM_SHARE = 0.1
"""A lattice coarser than this share of the mean spacing is the sampling design
(integer days, clock ticks), not the rounding of continuous positions."""

LATTICE_SAMPLE = 1024
"""Values :func:`lattice_quantum` tests first, before all of them."""

SLOPE_STRIDE = 8
"""Particles each side of the central difference that estimates ``|f'|``."""

UNIFORM_RTOL = 1e-13
"""Deviation from ``x_0 + i dx``, per ``dx``, below which x is a uniform grid (a design)."""


def _uniform(x: FloatArray) -> bool:
    dx = (x[-1] - x[0]) / (len(x) - 1)
    bound = UNIFORM_RTOL * dx + 8 * EPS * max(abs(x[0]), abs(x[-1]))
    return bool(grid_deviation(x, float(x[0]), float(dx), 0) <= bound)


def lattice_quantum(values: FloatArray) -> FloatArray | None:
    """Rounding quantum of each value: its coarsest lattice, or ``None``.

    The coarsest decimal lattice ``10^-D``, ``D <= MAX_DECIMALS``, that every
    value lies on (to the float64 rounding of ``v 10^D``), else the float32
    spacing of each value if all are exactly representable in float32, else
    ``None`` (full precision, or constant: a constant lies on every lattice and
    its rounding error is that of no sample, 0).

    Parameters
    ----------
    values : ndarray (n,)

    Returns
    -------
    ndarray (n,) or None

    Examples
    --------
    >>> float(lattice_quantum(np.array([0.25, 1.5, 3.0]))[0])  # every value on 0.01
    0.01
    >>> lattice_quantum(np.array([1.0, 2.0, 7.0])).tolist()  # integer counts
    [1.0, 1.0, 1.0]
    >>> lattice_quantum(np.sqrt(np.array([2.0, 3.0]))) is None
    True
    >>> lattice_quantum(np.full(4, 2.0)) is None  # a constant: no rounding noise
    True
    """
    big = float(np.abs(values).max()) if len(values) else 0.0
    if not big > 0 or float(values.max()) == float(values.min()):
        return None
    # every test runs first on an evenly strided sample (a necessary condition), so
    # full-precision data cost a few small passes, not one pass over all values per D
    sample = values[:: max(1, len(values) // LATTICE_SAMPLE)]

    def on_lattice(v: FloatArray, quantum: float) -> bool:
        scaled = v / quantum
        return bool(
            np.all(np.abs(scaled - np.rint(scaled)) <= 16 * EPS * np.maximum(np.abs(scaled), 1.0))
        )

    def in_float32(v: FloatArray) -> bool:
        return bool(np.all(v.astype(np.float32).astype(np.float64) == v))

    for decimals in range(MAX_DECIMALS + 1):  # the coarsest decimal lattice
        quantum = 10.0**-decimals
        if 8 * EPS * big / quantum > LATTICE_TOL:
            break  # the product itself is no longer resolved to the tolerance
        if on_lattice(sample, quantum) and on_lattice(values, quantum):
            return np.full(len(values), quantum)
    if in_float32(sample) and in_float32(values):
        return np.spacing(np.abs(values.astype(np.float32))).astype(np.float64)
    return None


def position_quantum(x: FloatArray) -> FloatArray | None:
    """Rounding quantum ``q_i`` of each position, or ``None`` when x is not rounded.

    ``x`` is *rounded* when it lies on a lattice (:func:`lattice_quantum`)
    finer than :data:`QUANTUM_SHARE` of the typical spacing (the smaller of
    the mean and the median spacing, so that a gap in a grid does not make
    its own lattice look fine; coarser lattices are the design) and is not an
    exactly uniform grid.

    Parameters
    ----------
    x : ndarray (n,)
        Sorted distinct positions.

    Returns
    -------
    ndarray (n,) or None
        ``q_i``: ``10^-D`` for decimals, the float32 spacing at ``x_i`` for
        float32 positions.

    Examples
    --------
    >>> t = np.linspace(0.0, 1.0, 5000)
    >>> float(position_quantum(np.round(t, 6))[0])
    1e-06
    >>> days = np.array([0.0, 1, 2, 4, 5, 7, 8, 9])  # a lattice coarser than the spacing
    >>> log = np.r_[np.arange(0.0, 1800, 5), np.arange(5400.0, 7200, 5)]  # a 5 s log, a gap
    >>> position_quantum(t) is None, position_quantum(days) is None, position_quantum(log) is None
    (True, True, True)
    """
    n = len(x)
    if n < 4:
        return None
    spacing = float(x[-1] - x[0]) / (n - 1)
    if not spacing > 0 or _uniform(x):
        return None
    spacing = min(spacing, float(np.median(np.diff(x))))  # a gap must not inflate it
    quantum = lattice_quantum(x)
    if quantum is None or not np.median(quantum) <= QUANTUM_SHARE * spacing:
        return None
    return quantum


def position_noise(
    x: FloatArray, f: FloatArray, quantum: FloatArray, rows: NDArray[np.intp]
) -> FloatArray:
    """The noise floor ``|f'(x_i)| q_i / sqrt(12)`` at particles ``rows``, per column.

    ``f'`` is a central difference over :data:`SLOPE_STRIDE` particles each
    side (one-sided at the ends): its error from the rounding itself is about
    ``q / (SLOPE_STRIDE dx)`` relative, and noise in ``f`` inflates it only
    where the floor is far below that noise anyway.

    Parameters
    ----------
    x : ndarray (n,)
        Sorted positions.
    f : ndarray (n, k)
        Samples.
    quantum : ndarray (n,)
        From :func:`position_quantum`.
    rows : ndarray (R,) of int
        Particles to evaluate at.

    Returns
    -------
    ndarray (R, k)
    """
    n = len(x)
    lo = np.clip(rows - SLOPE_STRIDE, 0, n - 1)
    hi = np.clip(rows + SLOPE_STRIDE, 0, n - 1)
    slope = (f[hi] - f[lo]) / (x[hi] - x[lo])[:, None]
    return np.abs(slope) * (quantum[rows] / np.sqrt(12.0))[:, None]


FLOOR_MATTERS = 2.0
"""The floor replaces ``sigma(x)`` of a column only where its median is this many
times the noise the residuals show: below, the residuals already carry it."""


def apply_sample_floor(
    quanta: list[FloatArray | None], noise: FloatArray, profile: NoiseProfile, x: FloatArray
) -> tuple[FloatArray, NoiseProfile]:
    """Keep ``sigma(x)`` at or above the samples' own rounding ``q_i / sqrt(12)``.

    Parameters
    ----------
    quanta : list of (ndarray (n,) or None)
        Per column, :func:`lattice_quantum` of the samples as given (before
        any outlier clip).
    noise : ndarray (k,)
        Noise level per column.
    profile : NoiseProfile
        ``sigma(x)``; its knots are particles.
    x : ndarray (n,)
        Sorted positions.

    Returns
    -------
    noise : ndarray (k,)
        At least the median floor of each rounded column.
    profile : NoiseProfile
    """
    if all(q is None for q in quanta):
        return noise, profile
    rows = np.clip(np.searchsorted(x, profile.knots), 0, len(x) - 1)
    sigma = profile.sigma.copy()
    noise = np.array(noise, dtype=np.float64, copy=True)
    for c, quantum in enumerate(quanta):
        if quantum is None:
            continue
        floor = quantum[rows] / np.sqrt(12.0)
        sigma[:, c] = np.maximum(sigma[:, c], floor)
        noise[c] = max(noise[c], float(np.median(floor)))
    return noise, profile.with_sigma(sigma)


def apply_position_floor(
    x: FloatArray, f: FloatArray, noise: FloatArray, profile: NoiseProfile
) -> tuple[FloatArray, NoiseProfile, FloatArray]:
    """Raise ``sigma(x)`` to the rounding floor of rounded positions, where it dominates.

    For each column whose floor (:func:`position_noise` at the profile's
    knots) has a median above :data:`FLOOR_MATTERS` times the profile's,
    ``sigma(x) = max(sigma(x), floor(x))`` and the column's noise level is at
    least the floor's median.

    Parameters
    ----------
    x, f : ndarray (n,), (n, k)
        Sorted positions and samples.
    noise : ndarray (k,)
        Noise level per column.
    profile : NoiseProfile
        ``sigma(x)``; its knots are particles.

    Returns
    -------
    noise : ndarray (k,)
    profile : NoiseProfile
    ratio : ndarray (k,)
        Median floor over median ``sigma(x)`` per column (0 when x is not rounded).
    """
    quantum = position_quantum(x)
    if quantum is None:
        return noise, profile, np.zeros(f.shape[1])
    rows = np.clip(np.searchsorted(x, profile.knots), 0, len(x) - 1)
    floor = position_noise(x, f, quantum, rows)
    typical = np.median(profile.sigma, axis=0)
    ratio = np.median(floor, axis=0) / np.where(typical > 0, typical, np.inf)
    ratio = np.where(typical > 0, ratio, np.where(np.median(floor, axis=0) > 0, np.inf, 0.0))
    raise_ = ratio > FLOOR_MATTERS
    if not np.any(raise_):
        return noise, profile, ratio
    sigma = np.where(raise_[None, :], np.maximum(profile.sigma, floor), profile.sigma)
    noise = np.where(raise_, np.maximum(noise, np.median(floor, axis=0)), noise)
    return noise, profile.with_sigma(sigma), ratio


GLOBAL_DEGREES = (1, 2, 3, 5, 8)
"""Degrees of the global fits of x against its rank that :func:`restore_positions` tries first."""

ROUNDING_SLACK = 1.05
"""How far beyond ``q / 2`` a residual of the rank fit may lie and still be rounding."""


def restore_positions(x: FloatArray, quantum: FloatArray) -> FloatArray | None:
    """The regular design behind rounded positions, or ``None`` if x is not one.

    A design that is smooth in the rank (``linspace``, or any design that a
    low-degree polynomial of the rank describes to within ``q / 2``) and then
    rounded to the lattice ``q`` is recovered by a least-squares fit of ``x_i``
    against ``i``: a global Legendre fit of the lowest degree in
    :data:`GLOBAL_DEGREES` that is accepted.  A fit is accepted
    when every residual is within ``q_i / 2`` (times :data:`ROUNDING_SLACK`,
    plus float64 rounding) and the fit is increasing.  Random designs leave
    residuals of the order of the spacing and are refused.  The fit's own
    error is a smooth function of the rank (a slightly different smooth
    design), which the local fits of ``f`` absorb; a local fit of x against
    rank was tried and left errors near ``0.4 q`` at the ends of a rounded
    geometric grid.

    Parameters
    ----------
    x : ndarray (n,)
        Sorted rounded positions.
    quantum : ndarray (n,)
        Their quantum (:func:`position_quantum`).

    Returns
    -------
    ndarray (n,) or None

    Examples
    --------
    >>> t = np.linspace(0.0, 1.0, 5000)
    >>> x = np.round(t, 6)
    >>> bool(np.abs(restore_positions(x, position_quantum(x)) - t).max() < 1e-7)
    True
    """
    n = len(x)
    bound = ROUNDING_SLACK * 0.5 * quantum + 64 * EPS * np.abs(x)

    def accepted(smooth: FloatArray) -> bool:
        return bool(np.all(np.abs(smooth - x) <= bound) and np.all(np.diff(smooth) > 0))

    u = np.linspace(-1.0, 1.0, n)
    centre, half = 0.5 * (x[0] + x[-1]), 0.5 * (x[-1] - x[0])
    for degree in GLOBAL_DEGREES:
        if n < 4 * (degree + 1):
            break
        coef = np.polynomial.legendre.legfit(u, (x - centre) / half, degree)
        smooth = centre + half * np.polynomial.legendre.legval(u, coef)
        if accepted(smooth):
            return smooth
    return None
