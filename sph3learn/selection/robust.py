"""Gross outliers clipped before the automatic choice (1-D noisy data).

One outlier of 50 noise standard deviations makes every window that holds it
disagree with its neighbours, so Lepskii's rule stops early everywhere near it
and ``h`` collapses.  Before choosing, the residuals of a local pilot fit are
winsorized (Huber's clipping, as robust LOWESS iterations do with weights):

.. math::
    r_i = f_i - \\tilde f(x_i), \\qquad \\hat\\sigma = 1.4826\\,\\mathrm{median}|r_i|,
    \\qquad f_i \\leftarrow \\tilde f(x_i) + \\mathrm{clip}(r_i, -c\\hat\\sigma, c\\hat\\sigma),

with ``c`` = :data:`CLIP` by default.  The pilot ``\\tilde f`` is a degree-4 fit
over :data:`PILOT_PARTICLES` particles, refitted after a first clip so that
an outlier no longer drags it.  Samples inside ``c \\hat\\sigma`` are left as
they are: on Gaussian noise 0.05 % of the samples move, each by the excess
over ``c \\hat\\sigma`` only.  ``robust=True`` repeats the clip with ``c`` =
:data:`ROBUST_CLIP` after the fit, with the fit itself as the pilot.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..local.estimate import FitSettings
from ..local.window1d import corrected_1d
from .noise import MAD_TO_SIGMA

FloatArray = NDArray[np.float64]

CLIP = 3.5
"""Clip level of the default pre-fit clip, in robust standard deviations."""

ROBUST_CLIP = 2.5
"""Clip level of ``robust=True``'s iterations."""

PILOT_PARTICLES = 32
PILOT_DEGREE = 4


def clip_residuals(
    f: FloatArray, fitted: FloatArray, level: float
) -> tuple[FloatArray, int, FloatArray]:
    """``fitted + clip(f - fitted, +-level sigma)`` per column, what moved, the tail factor.

    Parameters
    ----------
    f, fitted : ndarray (n, k)
        Samples and a smooth fit at the same points.
    level : float
        Clip level ``c`` in robust standard deviations of the residuals.

    Returns
    -------
    clipped : ndarray (n, k)
    moved : int
    tails : ndarray (k,)
        RMS of the clipped residuals over their robust ``sigma``, at least 1: how
        much heavier than Gaussian the noise left after clipping is (about 1 for
        Gaussian noise, 1.5 for Student-t(3)).

    Examples
    --------
    >>> f = np.array([[0.0], [1.0], [-1.0], [0.5], [100.0]])
    >>> out, moved, _ = clip_residuals(f, np.zeros_like(f), 3.5)
    >>> moved, bool(out[-1, 0] < 10)
    (1, True)
    """
    r = f - fitted
    scale = MAD_TO_SIGMA * np.median(np.abs(r), axis=0)
    bound = level * scale[None, :]
    clipped = np.clip(r, -bound, bound)
    rms = np.sqrt(np.mean(clipped**2, axis=0))
    tails = np.where(scale > 0, rms / np.where(scale > 0, scale, 1.0), 1.0)
    outside = np.abs(r) > bound
    if not outside.any():
        return f, 0, np.maximum(tails, 1.0)
    moved = int(outside.sum())
    return np.where(outside, fitted + clipped, f), moved, np.maximum(tails, 1.0)


def prefit_clip(
    x: FloatArray, f: FloatArray, window: str = "triweight", counts: FloatArray | None = None
) -> tuple[FloatArray, int, FloatArray]:
    """The default clip before the choice (module docstring): two pilot passes.

    Parameters
    ----------
    x, f : ndarray (n,), (n, k)
        Sorted distinct positions and samples.
    window : str
        Window of the pilot fits.
    counts : ndarray (n,), optional
        Multiplicities of merged duplicates.

    Returns
    -------
    f : ndarray (n, k)
        The samples, gross outliers clipped (the input itself when none are).
    moved : int
        Samples clipped.
    tails : ndarray (k,)
        Tail factor of :func:`clip_residuals` (the noise level to use is
        ``sigma * tails``: a median-based ``sigma`` misses heavy tails).
    """
    n = len(x)
    if n < 4 * PILOT_PARTICLES:
        return f, 0, np.ones(f.shape[1])
    h = 0.5 * PILOT_PARTICLES * float(x[-1] - x[0]) / (n - 1)
    fit = FitSettings(PILOT_DEGREE, window, counts=counts)
    out, moved, tails = f, 0, np.ones(f.shape[1])
    for _ in range(2):
        pilot = corrected_1d(x, out, x, h, fit, (0,), need_norm=False).values[:, 0, :]
        out, moved, tails = clip_residuals(f, pilot, CLIP)
        if moved == 0:
            break
    return out, moved, tails
