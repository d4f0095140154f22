"""Gross outliers removed before the automatic choice (1-D noisy data).

One outlier of 50 noise standard deviations makes every window that holds it
disagree with its neighbours, so Lepskii's rule stops early everywhere near it
and ``h`` collapses.  Before choosing, a sample whose residual from a local
pilot fit stands out is replaced by the pilot (a hard rejection, as robust
LOWESS gives such points zero weight):

.. math::
    z_i = \\sqrt{c_i}\\,(f_i - \\tilde f(x_i)), \\qquad
    \\hat\\sigma_i = 1.4826\\,\\mathrm{median}_{j \\sim i}|z_j|, \\qquad
    f_i \\leftarrow \\tilde f(x_i) \\ \\text{where}\\ |z_i| > c\\,\\hat\\sigma_i
    \\ \\text{and}\\ |z_i| > 2 \\cdot 1.4826\\,\\mathrm{median}_{|j - i| \\le 3}|z_j|,

with ``c`` = :data:`CLIP`, ``c_i`` the multiplicity of a merged duplicate and
``sigma_i`` local (:data:`SCALE_WINDOW` residuals), so that growing noise is not
read as outliers (:func:`clip_residuals`).  The pilot ``\\tilde f`` is a degree-6
fit over :data:`PILOT_PARTICLES` particles, refitted once after the first pass
so that an outlier no longer drags it.  On Gaussian noise a few samples in a
thousand move.  With 1% gross outliers the default's error stays near the
outlier-free fit's (measured: docs/measurements.md).  The same pilot gives ``sigma(x)``
(:meth:`~sph3learn.selection.noise.NoiseProfile.from_residuals`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import median_filter

from ..local.estimate import FitSettings
from ..local.window1d import corrected_1d, window_bounds
from .noise import MAD_TO_SIGMA, NoiseProfile

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

CLIP = 3.5
"""Clip level of the default pre-fit clip, in robust standard deviations."""

PILOT_PARTICLES = 32
SMALL_PILOT = 2
"""Below ``4 PILOT_PARTICLES`` particles the pilot window holds a quarter of them, down to
``SMALL_PILOT (PILOT_DEGREE + 1)``: small sets need the clip most (one heavy-tailed sample
in a window of a few particles sets the third derivative there)."""
PILOT_DEGREE = 6
ISOLATION = 2.0
"""A clipped residual exceeds the robust scale of its neighbourhood by this factor."""
NEIGHBOURHOOD = 7
"""Residuals (the one tested among them) in the running median of :data:`ISOLATION`."""
STRUCTURE = 3.0
"""A neighbourhood's robust residual scale above this many local ones is the pilot's bias:
left out of the tails factor (white noise: 1e-4 of the samples)."""
SCALE_WINDOW = 101
"""Residuals in the running median that gives the local noise scale ``sigma_i``."""


@dataclass(frozen=True)
class Cleaned:
    """Samples after the clip, and what the residuals told about the noise.

    Attributes
    ----------
    f : ndarray (n, k)
        The samples, outliers replaced by the pilot (the input itself when none were).
    moved : int
        Samples replaced.
    tails : ndarray (k,)
        RMS of the clipped residuals over their local robust scale, at least 1:
        how much heavier than Gaussian the noise is (about 1 for Gaussian noise,
        1.2 for Student-t(3)).
    scale : ndarray (n, k)
        Local robust scale of one sample's residual.
    noise : NoiseProfile or None
        ``sigma(x)`` from ``scale`` (set by :func:`prefit_clip`).
    """

    f: FloatArray
    moved: int
    tails: FloatArray
    scale: FloatArray
    noise: NoiseProfile | None = None


def clip_residuals(
    f: FloatArray, fitted: FloatArray, level: float, counts: FloatArray | None = None
) -> Cleaned:
    """``fitted + clip(f - fitted, +-level sigma_i)`` where a residual stands out alone.

    A merged particle of multiplicity ``c_i`` is a mean of ``c_i`` samples, so
    its residual is compared with ``sigma / sqrt(c_i)``.  ``sigma_i`` is local: the
    robust scale of the :data:`SCALE_WINDOW` residuals around ``i``, so that
    noise that grows along x is not read as outliers.  Only residuals that
    stand out from their neighbours are clipped: beyond ``level sigma_i`` and
    beyond :data:`ISOLATION` times the robust scale of the
    :data:`NEIGHBOURHOOD` residuals around it.  Bias of the pilot at a feature
    it cannot follow moves neighbouring residuals together; an outlier (or a
    pair of them) does not.

    Parameters
    ----------
    f, fitted : ndarray (n, k)
        Samples and a smooth fit at the same (sorted) points.
    level : float
        Clip level ``c`` in robust standard deviations of the residuals.
    counts : ndarray (n,), optional
        Multiplicities of merged duplicates.

    Returns
    -------
    Cleaned

    Examples
    --------
    >>> f = np.array([[0.0], [1.0], [-1.0], [0.5], [100.0], [0.2], [-0.4], [0.3]])
    >>> out = clip_residuals(f, np.zeros_like(f), 3.5)
    >>> out.moved, float(out.f[4, 0])
    (1, 0.0)
    """
    root = np.ones((len(f), 1)) if counts is None else np.sqrt(counts)[:, None]
    z = (f - fitted) * root  # residuals in units of one sample's noise
    size = np.abs(z)
    window = min(len(f), SCALE_WINDOW)
    local = MAD_TO_SIGMA * median_filter(size, size=(window, 1), mode="mirror")
    bound = level * local  # sigma(x): heteroscedastic noise is not an outlier
    clipped = np.clip(z, -bound, bound)
    ratio = np.where(local > 0, clipped / np.where(local > 0, local, 1.0), 0.0)
    around = median_filter(size, size=(NEIGHBOURHOOD, 1), mode="mirror")
    # the tails are the noise's: residuals that rise together over a neighbourhood are
    # the pilot's bias at a feature it cannot follow (a pulse of a few samples), not noise
    noise_like = MAD_TO_SIGMA * around <= STRUCTURE * local
    kept = np.maximum(noise_like.sum(axis=0), 1)
    tails = np.maximum(np.sqrt(np.where(noise_like, ratio**2, 0.0).sum(axis=0) / kept), 1.0)
    outside = (size > bound) & (size > ISOLATION * MAD_TO_SIGMA * around)
    if not outside.any():
        return Cleaned(f, 0, tails, local)
    return Cleaned(np.where(outside, fitted, f), int(outside.sum()), tails, local)


def pilot_particles(n: int) -> int | None:
    """Particles in the clip's pilot window for ``n`` particles; ``None``: too few to clip.

    :data:`PILOT_PARTICLES` from ``4 PILOT_PARTICLES`` particles on, else ``n // 4``
    down to ``SMALL_PILOT (PILOT_DEGREE + 1)``.
    """
    count = min(PILOT_PARTICLES, n // 4)
    return count if count >= SMALL_PILOT * (PILOT_DEGREE + 1) else None


def prefit_clip(
    x: FloatArray,
    f: FloatArray,
    window: str = "triweight",
    counts: FloatArray | None = None,
    clip: bool = True,
    share_grid: bool = False,
) -> Cleaned | None:
    """The default clip before the choice (module docstring): two pilot passes.

    Parameters
    ----------
    x, f : ndarray (n,), (n, k)
        Sorted distinct positions and samples.
    window : str
        Window of the pilot fits.
    counts : ndarray (n,), optional
        Multiplicities of merged duplicates.
    clip : bool
        ``False`` (``outliers="keep"``): nothing is replaced, and ``sigma(x)`` and
        the tail factor describe the samples as given, outliers included.
    share_grid : bool
        Interior nodes of a uniform grid share one pilot filter
        (:func:`~sph3learn.local.window1d.corrected_1d`): equal to their own fits
        to rounding, for data whose every column is noisy far above it.

    Returns
    -------
    Cleaned or None
        ``None`` with too few particles for a pilot (:func:`pilot_particles`).
    """
    n = len(x)
    count = pilot_particles(n)
    if count is None:
        return None
    h = 0.5 * count * float(x[-1] - x[0]) / (n - 1)
    fit = FitSettings(PILOT_DEGREE, window, counts=counts)
    first = corrected_1d(x, f, x, h, fit, (0,), need_norm=False, share_grid=share_grid)
    pilot = first.values[:, 0, :]
    cleaned = clip_residuals(f, pilot, CLIP, counts)
    if cleaned.moved:  # the second pass refits only the windows that hold a replaced sample
        assert first.reach is not None
        rows = _windows_holding(x, first.reach, np.any(cleaned.f != f, axis=1))
        again = corrected_1d(
            x, cleaned.f, x[rows], first.reach[rows], fit, (0,), need_norm=False,
            share_grid=share_grid,
        )  # fmt: skip
        pilot = pilot.copy()
        pilot[rows] = again.values[:, 0, :]
        cleaned = clip_residuals(f, pilot, CLIP, counts)
    if not clip:  # the samples as given: the tails of the unclipped residuals
        z = (f - pilot) * (1.0 if counts is None else np.sqrt(counts)[:, None])
        local = np.where(cleaned.scale > 0, cleaned.scale, 1.0)
        tails = np.maximum(np.sqrt(np.mean((z / local) ** 2, axis=0)), 1.0)
        cleaned = Cleaned(f, 0, tails, cleaned.scale)
    profile = NoiseProfile.from_residuals(x, cleaned.f, h, fit, cleaned.tails)
    return replace(cleaned, noise=profile)


def _windows_holding(x: FloatArray, reach: FloatArray, changed: NDArray[np.bool_]) -> IntArray:
    """The particles whose fit's window (:func:`~sph3learn.local.window1d.window_bounds`)
    holds a changed sample.

    Every other particle's fit sees the same samples as before: refitting only
    these equals refitting all (to the rounding of a grid's shared filter).
    """
    lo, hi, _ = window_bounds(x, x, reach)
    before = np.r_[0, np.cumsum(changed)]
    return np.flatnonzero(before[hi] > before[lo])
