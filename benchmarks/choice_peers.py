"""Peers of the automatic choice (issue 26): each gives f''' of sorted samples ``(x, f)``.

* :func:`nprobust_d3`: nprobust's ``lprobust(p=4, deriv=3, bwselect="mse-dpi")`` at a
  few points (it costs seconds per 60 points at n = 1e3);
* :func:`pspline_d3`: an Eilers-Marx quintic P-spline, third-order difference
  penalty, ``lambda`` by GCV;
* :func:`savgol_d3` / :func:`savgol_ladder`: Savitzky-Golay on uniform grids;
* :func:`sph_fixed` / :func:`sph_ladder`: sph3learn at a fixed ``(h, degree)``;
* :func:`run_defaults`: sph3learn's defaults, timed, with their warnings.
"""

from __future__ import annotations

import re
import time
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy import linalg
from scipy.interpolate import BSpline
from scipy.signal import savgol_filter

from sph3learn import ThirdDerivativeEstimator

FloatArray = NDArray[np.float64]

H_STEPS = 12
DEGREES = (4, 6, 8, 10)
SAVGOL_ORDERS = (3, 4, 5, 6, 7, 8)
SAVGOL_WINDOWS = 14
MAX_SEGMENTS = 250
"""P-spline segments: ``min(n // 4, MAX_SEGMENTS)``."""

WARNING_KEYS = (
    ("ends' zone", "ends zone"),
    ("residuals of the noise estimate are correlated", "residuals correlated"),
    ("holds too few particles", "too few particles (resolution)"),
    ("was widened", "h widened"),
    ("noise-dominated", "noise-dominated"),
    ("regular design rounded", "rounded design"),
    ("x is rounded", "rounded x"),
    ("clipped as outliers", "outliers clipped"),
    ("gap(s) that the local fits", "gaps bridged"),
    ("reaches across the whole data", "global polynomial"),
    ("distinct x values", "few distinct x"),
)
"""Message substring -> short key, for the doubt warnings known today."""


def nprobust_d3(x: FloatArray, f: FloatArray, points: FloatArray) -> tuple[FloatArray, FloatArray]:
    """nprobust's local-polynomial f''' at ``points`` (p = 4, MSE-optimal DPI bandwidth).

    Parameters
    ----------
    x, f : ndarray of shape (n,)
        Samples.
    points : ndarray of shape (m,)
        Evaluation points (keep ``m`` small: the bandwidth is chosen at each).

    Returns
    -------
    tuple of ndarray
        ``(tau_us, tau_bc)``: the conventional estimate and the bias-corrected one.
    """
    from nprobust import lprobust

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = lprobust(f, x, eval=points, p=4, deriv=3, bwselect="mse-dpi")
    table = np.asarray(res.Estimate, dtype=float)
    return table[:, 4], table[:, 5]


@dataclass
class SplineFit:
    """A P-spline fit: ``d3`` at the samples, ``lam`` chosen, ``edf``, ``segments``."""

    d3: FloatArray
    lam: float
    edf: float
    segments: int


def pspline_fit(x: FloatArray, f: FloatArray, degree: int = 5, order: int = 3) -> SplineFit:
    """Eilers-Marx P-spline: equally spaced knots, difference penalty, ``lambda`` by GCV.

    ``min(n // 4, MAX_SEGMENTS)`` segments on ``[x_0, x_{n-1}]``; ``lambda`` over a
    log grid of 41 values (1e-12 .. 1e8, half decades) times
    ``trace(B'B) / trace(D'D)``; GCV ``n RSS / (n - edf)^2``.

    Parameters
    ----------
    x, f : ndarray of shape (n,)
        Sorted samples.
    degree : int
        B-spline degree (5: quintic).
    order : int
        Order of the difference penalty.

    Returns
    -------
    SplineFit
    """
    lo, hi = float(x[0]), float(x[-1])
    segments = max(4, min(len(x) // 4, MAX_SEGMENTS))
    step = (hi - lo) / segments
    t = lo + step * np.arange(-degree, segments + degree + 1)
    t[degree], t[segments + degree] = lo, hi
    basis = BSpline.design_matrix(np.clip(x, lo, hi), t, degree).tocsc()
    m = basis.shape[1]
    d = np.diff(np.eye(m), n=order, axis=0)
    btb = (basis.T @ basis).toarray()
    dtd = d.T @ d
    bty = basis.T @ f
    scale = np.trace(btb) / np.trace(dtd)
    best = (np.inf, 0.0, 0.0, np.zeros(m))
    n = len(x)
    for lam in scale * 10.0 ** np.arange(-12, 8.01, 0.5):
        try:
            cho = linalg.cho_factor(btb + lam * dtd)
        except linalg.LinAlgError:
            continue
        coef = linalg.cho_solve(cho, bty)
        edf = float(np.trace(linalg.cho_solve(cho, btb)))
        rss = float(np.sum((f - basis @ coef) ** 2))
        gcv = n * rss / max(n - edf, 1e-9) ** 2
        if gcv < best[0]:
            best = (gcv, lam, edf, coef)
    _, lam, edf, coef = best
    d3 = BSpline(t, coef, degree).derivative(3)(x)
    return SplineFit(np.asarray(d3, dtype=float), float(lam), edf, segments)


def pspline_d3(x: FloatArray, f: FloatArray) -> FloatArray:
    """f''' at ``x`` of the quintic P-spline with GCV (:func:`pspline_fit`).

    Parameters
    ----------
    x, f : ndarray of shape (n,)
        Sorted samples.

    Returns
    -------
    ndarray of shape (n,)
    """
    return pspline_fit(x, f).d3


def savgol_d3(x: FloatArray, f: FloatArray, window: int = 9, polyorder: int = 4) -> FloatArray:
    """Savitzky-Golay f''' on a uniform grid (``mode="interp"``: the ends by the edge fit).

    Parameters
    ----------
    x, f : ndarray of shape (n,)
        Uniform grid and samples.
    window, polyorder : int
        Odd window length and polynomial order (``polyorder < window``).

    Returns
    -------
    ndarray of shape (n,)
    """
    dx = (x[-1] - x[0]) / (len(x) - 1)
    return savgol_filter(f, window, polyorder, deriv=3, delta=dx, mode="interp")


def savgol_ladder(x: FloatArray, f: FloatArray) -> Iterator[tuple[tuple[int, int], FloatArray]]:
    """Every ``((window, polyorder), f''')`` of a hindsight scan (uniform grids only).

    Windows: :data:`SAVGOL_WINDOWS` odd lengths, geometric from 5 to about
    ``min(n / 2, 2001)``; orders :data:`SAVGOL_ORDERS` below the window.

    Parameters
    ----------
    x, f : ndarray of shape (n,)
        Uniform grid and samples.

    Yields
    ------
    tuple
        ``((window, polyorder), d3)``.
    """
    top = max(5, min(len(x) // 2, 2001))
    windows = np.unique(2 * np.round(np.geomspace(5, top, SAVGOL_WINDOWS) / 2).astype(int) + 1)
    for w in windows[windows <= len(x)]:
        for p in SAVGOL_ORDERS:
            if p < w:
                yield (int(w), p), savgol_d3(x, f, int(w), p)


def sph_fixed(
    x: FloatArray, f: FloatArray, h: float, degree: int, queries: FloatArray | None = None
) -> FloatArray:
    """sph3learn's corrected scheme at a fixed ``(h, degree)``, warnings silenced.

    Parameters
    ----------
    x, f : ndarray of shape (n,)
        Samples.
    h : float
        Window half-width.
    degree : int
        Local polynomial degree.
    queries : ndarray or None
        Where to predict (``x`` if ``None``).

    Returns
    -------
    ndarray
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        est = ThirdDerivativeEstimator(h=float(h), degree=int(degree)).fit(x, f)
        return np.asarray(est.predict(x if queries is None else queries), dtype=float)


def h_ladder(x: FloatArray, steps: int = H_STEPS) -> FloatArray:
    """Geometric ``h`` from 4 mean spacings to a quarter of the span.

    Parameters
    ----------
    x : ndarray of shape (n,)
        Sorted positions.
    steps : int
        Number of rungs.

    Returns
    -------
    ndarray of shape (steps,)
    """
    span = float(x[-1] - x[0])
    return np.geomspace(4 * span / (len(x) - 1), span / 4, steps)


def sph_ladder(
    x: FloatArray, f: FloatArray, queries: FloatArray
) -> Iterator[tuple[tuple[float, int], FloatArray]]:
    """Every ``((h, degree), f''' at queries)`` of :func:`h_ladder` x :data:`DEGREES`.

    Parameters
    ----------
    x, f : ndarray of shape (n,)
        Samples.
    queries : ndarray
        Scored positions.

    Yields
    ------
    tuple
        ``((h, degree), d3)``; a setting that raises yields NaN.
    """
    for p in DEGREES:
        for h in h_ladder(x):
            try:
                d3 = sph_fixed(x, f, float(h), p, queries)
            except (ValueError, np.linalg.LinAlgError):
                d3 = np.full(len(queries), np.nan)
            yield (float(h), p), d3


def warning_key(message: str) -> str:
    """Short key of a warning message: a known doubt, or its digit-free prefix.

    Parameters
    ----------
    message : str
        The warning's text.

    Returns
    -------
    str
    """
    for needle, key in WARNING_KEYS:
        if needle in message:
            return key
    return re.sub(r"[-+]?\d[\d.e+-]*", "#", message)[:40]


@dataclass
class DefaultsRun:
    """The defaults on one record.

    Attributes
    ----------
    d3 : ndarray
        f''' at every sample.
    seconds, fixed_seconds : float
        Fit + predict at all samples: the defaults, and a fixed fit at the
        defaults' own ``(median h_, median degree_)``; ``fixed_extrapolated``
        when the latter was timed on a subsample of queries and scaled.
    h, degree, noise_std : float
        Medians of ``h_``, ``degree_`` and ``noise_std_``.
    end_zone : tuple or None
        ``end_zone_``.
    warnings : list of dict
        ``category``, ``message`` (first 100 characters) and ``key``, deduplicated.
    """

    d3: FloatArray
    seconds: float
    fixed_seconds: float
    fixed_extrapolated: bool
    h: float
    degree: float
    noise_std: float
    end_zone: tuple[float, float] | None
    warnings: list[dict[str, str]] = field(default_factory=list)


def _median(value: object) -> float:
    return float("nan") if value is None else float(np.median(np.asarray(value, dtype=float)))


def run_defaults(
    x: FloatArray,
    f: FloatArray,
    repeats: int = 1,
    subsample_above: int = 20_000,
    subsample: int = 2_000,
) -> DefaultsRun:
    """``ThirdDerivativeEstimator().fit(x, f).predict(x)``, timed, and one fixed fit timed.

    Parameters
    ----------
    x, f : ndarray of shape (n,)
        Samples.
    repeats : int
        Timings are the minimum of this many runs (the first run's output and
        warnings are kept).
    subsample_above, subsample : int
        Above ``subsample_above`` samples the fixed fit predicts at ``subsample``
        evenly spaced samples and its predict time is scaled by ``n / subsample``
        (a fixed fit with a wide window costs about 1 ms per query at n = 1e5).

    Returns
    -------
    DefaultsRun
    """
    seconds, d3, caught, est = np.inf, None, [], None
    for r in range(repeats):
        with warnings.catch_warnings(record=True) as got:
            warnings.simplefilter("always")
            start = time.perf_counter()
            fitted = ThirdDerivativeEstimator().fit(x, f)
            out = fitted.predict(x)
            seconds = min(seconds, time.perf_counter() - start)
        if r == 0:
            d3, caught, est = np.asarray(out, dtype=float), got, fitted
    seen: dict[tuple[str, str], dict[str, str]] = {}
    for w in caught:
        text = str(w.message)
        seen.setdefault(
            (w.category.__name__, warning_key(text)),
            {"category": w.category.__name__, "message": text[:100], "key": warning_key(text)},
        )
    h, degree = _median(est.h_), _median(est.degree_)
    fixed, scaled = np.inf, False
    if np.isfinite(h) and np.isfinite(degree):
        few = len(x) > subsample_above
        q = x[np.linspace(0, len(x) - 1, subsample).astype(int)] if few else x
        for _ in range(repeats):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                start = time.perf_counter()
                fixed_est = ThirdDerivativeEstimator(h=h, degree=int(degree)).fit(x, f)
                mid = time.perf_counter()
                fixed_est.predict(q)
                stop = time.perf_counter()
            cost = (mid - start) + (stop - mid) * (len(x) / len(q))
            fixed, scaled = min(fixed, cost), few
    zone = est.end_zone_
    return DefaultsRun(
        d3=d3,
        seconds=float(seconds),
        fixed_seconds=float(fixed),
        fixed_extrapolated=scaled,
        h=h,
        degree=degree,
        noise_std=_median(est.noise_std_),
        end_zone=None if zone is None else (float(zone[0]), float(zone[1])),
        warnings=list(seen.values()),
    )
