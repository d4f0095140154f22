"""What a fitted model learns about its own reliability, from a few probe fits.

After the setting is resolved, :func:`diagnose` evaluates the fitted scheme
at up to :data:`PROBES` particle positions (dense near the ends, where the
variance grows) -- never at every particle -- and reports:

* ``used_h``: the half-width (1-D) or radius (N-D) the fits really used,
  after any widening of a user's ``h`` that holds too few particles;
* ``end_zone``: 1-D, the range ``[left, right]`` outside which the
  variance-only standard error ``sigma(x) ||w(x)||`` exceeds
  :data:`END_VARIANCE` times the interior's median variance (the standard
  error ``se(x)`` of ``predict(return_std=True)``);
* ``end_doubt``: per column, how far the 95% interval reaches from ``predict``'s
  estimate in the end zone, per the typical ``|f'''|`` (:func:`end_doubt`); the
  ends' warning at ``predict`` fires only above :data:`END_DOUBT`;
* ``noise_dominated``: per column, whether ``|f'''| < NOISE_DOMINATED se`` at
  every probe (the estimate cannot be told from zero anywhere);
* ``structure``: 1-D noisy data with ``h="auto"``, per column, the lag-1
  correlation of the fit's own order-0 residuals ``r_i = f_i - \\hat f(x_i)``
  over consecutive interior particles, in standard errors of white noise
  (:func:`residual_structure`): a fit that smooths part of the signal away
  leaves that part in its residuals, which then follow each other;
* ``expected_error``: exact data with ``h="auto"``, the
  :data:`ERROR_QUANTILE` quantile over :data:`ERROR_PROBES` evenly spread
  particles of ``max(|theta_p - theta_{p+2}|, eps/sqrt(12) ||w|| max|f|)``:
  the disagreement with the bias-corrected fit of
  :mod:`sph3learn.schemes.intervals` (the error of ``theta_p`` where the
  higher degree is the more accurate) or the samples' rounding.  The
  selection's own score (``rho D + kappa S``, :mod:`sph3learn.selection.exact`)
  bounds the error of the lower candidate degree and runs far above the
  actual error; this one is what ``bandwidth_`` reports (:func:`exact_error`,
  computed on the first read of ``bandwidth_``, not at fit).

:func:`warn_fit` turns them into one
:class:`~sph3learn.exceptions.Sph3learnWarning` each; the estimator warns of the
end zone at ``predict`` (once per fit) when queries fall in it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..exceptions import Sph3learnWarning
from ..local.knn import basis_size
from ..local.window1d import min_particles
from ..local.windows import TAPER, interval_bounds
from ..selection.ladder import probe_indices
from .intervals import (
    ROUNDING_STD,
    bias_corrected,
    map_parts,
    noise_at,
    probes_dense_at_ends,
    standard_error,
)
from .parts import corrected_fits

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

PROBES = 96
"""Most probe positions: half spread evenly, a quarter packed geometrically
towards each end (:func:`~sph3learn.schemes.intervals.probes_dense_at_ends`)."""

END_VARIANCE = 10.0
"""Variance, per the interior's median, beyond which an estimate belongs to the end zone."""

END_DOUBT = 0.1
"""Reach of the 95% interval from ``predict`` in the end zone, per the typical ``|f'''|``,
above which ``predict`` warns where it is queried there (:func:`end_doubt`)."""

BAND_Z = 1.959963984540054
"""``z`` of the 95% interval whose reach :func:`end_doubt` measures."""

NOISE_DOMINATED = 2.0
"""``|f'''|`` below this many standard errors at every probe: noise-dominated."""

STRUCTURE_Z = 5.0
""":func:`residual_structure`'s ``z`` above which the fit warns that it leaves signal in its
residuals (white noise: ``|z|`` of order 1)."""

STRUCTURE_PAIRS = 1024
"""Most consecutive interior pairs :func:`residual_structure` evaluates."""

STRUCTURE_WORK = 4e6
"""Particle visits :func:`residual_structure` may spend: a window's sums cost its particle
count, so wide windows at large ``n`` get fewer pairs (and below
:data:`STRUCTURE_MIN_PAIRS`, no test)."""

STRUCTURE_REMEDY = 3.0
"""The structure warning suggests ``h_ / STRUCTURE_REMEDY`` at degree 10: on the five-pulse
train of ``benchmarks/choice_cases.py`` (three draws) it cut the interior error 2-7x
(docs/measurements.md)."""

STRUCTURE_MIN_PAIRS = 20
"""Fewest interior pairs for :func:`residual_structure`."""

STRUCTURE_ENDS = 0.1
"""Share of the span at each end left out of :func:`residual_structure`'s interior."""

ERROR_PROBES = 48
"""Evenly spread particles at which ``expected_error`` is measured."""

ERROR_QUANTILE = 0.9
"""Quantile over those probes that ``expected_error`` reports."""

PROBE_MOMENT_DEGREE = 14
"""Noisy data: the probes' wide windows take the moment path up to this degree
(:class:`~sph3learn.local.estimate.FitSettings`; the bias-corrected degree 12 of
degree 10 included)."""

INTERIOR = (0.25, 0.75)
"""Quantiles of the probes (by position) whose median variance is the interior's."""


@dataclass(frozen=True)
class FitDiagnostics:
    """The probe fits' findings (see the module docstring).

    Attributes
    ----------
    used_h : float or None
        Median reach actually used, when a user's ``h`` had to be widened.
    widened : tuple of (int, int, float, float) or None
        ``(widened probes, probes, smallest, largest reach)`` of that widening.
    end_zone : tuple of (float, float) or None
        1-D noisy data: ``(left, right)``; estimates outside carry over
        :data:`END_VARIANCE` times the interior variance.
    end_variance : float or None
        The largest variance at a probe, per the interior's median.
    noise_dominated : ndarray (k,) of bool or None
        Columns whose estimate is below :data:`NOISE_DOMINATED` standard errors
        at every probe.
    structure : ndarray (2, k) or None
        1-D noisy data with ``h="auto"``: the ``(rho, z)`` rows of
        :func:`residual_structure` (``None`` where it did not run: too few interior
        pairs, or windows so wide that :data:`STRUCTURE_WORK` allows too few).
    end_doubt : ndarray (k,) or None
        1-D noisy data: per column, the 95% interval's largest reach from
        ``predict`` at a probe in the end zone, per the column's typical
        ``|f'''|`` (:func:`end_doubt`; NaN for exact and noise-dominated columns).
    """

    used_h: float | None = None
    widened: tuple[int, int, float, float] | None = None
    end_zone: tuple[float, float] | None = None
    end_variance: float | None = None
    noise_dominated: NDArray[np.bool_] | None = None
    structure: FloatArray | None = None
    end_doubt: FloatArray | None = None


def end_zone(x: FloatArray, variance: FloatArray) -> tuple[tuple[float, float], float]:
    """``(left, right)`` beyond which the variance exceeds :data:`END_VARIANCE` x the interior's.

    Parameters
    ----------
    x : ndarray (P,)
        Sorted probe positions.
    variance : ndarray (P,)
        Variance of the estimate at each probe (the largest over columns).

    Returns
    -------
    (left, right), ratio
        ``left`` is the first probe from the left whose variance is at most the
        limit, ``right`` likewise from the right (the data's ends when none is
        over it); ``ratio`` the largest variance per the interior's median.

    Examples
    --------
    >>> x = np.linspace(0.0, 1.0, 11)
    >>> v = np.array([400.0, 30, 2, 1, 1, 1, 1, 1, 1, 1, 50])
    >>> end_zone(x, v)
    ((0.2, 0.9), 400.0)
    """
    lo, hi = np.quantile(x, INTERIOR)
    inner = variance[(x >= lo) & (x <= hi)]
    typical = float(np.median(inner)) if len(inner) else float(np.median(variance))
    if not typical > 0:
        return (float(x[0]), float(x[-1])), 1.0
    ratio = variance / typical
    ok = np.flatnonzero(ratio <= END_VARIANCE)
    if len(ok) == 0:
        return (float(x[0]), float(x[-1])), float(ratio.max())
    return (float(x[ok[0]]), float(x[ok[-1]])), float(ratio.max())


def exact_error(scheme: Any) -> tuple[float, float, float]:
    """``expected_error`` of an exact-data fit (module docstring), and what tells doubt.

    Parameters
    ----------
    scheme : CorrectedScheme, DegreeBlend or ColumnGroups
        A fitted corrected scheme.

    Returns
    -------
    error : float
        The 90% quantile over the probes of the disagreement (or rounding).
    unexplained : float
        The same quantile of the disagreement beyond the sum's rounding bound
        ``eps ||w||_2 sqrt(n) max|f|``: 0 at the rounding floor.
    scale : float
        The typical ``|f'''|``: the fit's mean ``|f'''|`` over the probes, at least
        the range of ``f`` over the span cubed (``f''' = 0`` has no size of its own).
    """
    p = scheme.particles
    idx = probe_indices(p.n, ERROR_PROBES)
    order = np.zeros((1, p.dim), dtype=np.intp)
    order[0, 0] = 3
    q = p.x[idx]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Sph3learnWarning)
        point = scheme.evaluate(q, order, need_norm=True, direct=True)
        raised = bias_corrected(scheme).evaluate(q, order, need_norm=False, direct=True)
    gap = np.abs(point.values[:, 0, :] - raised.values[:, 0, :])
    norm = point.weight_norm
    assert norm is not None
    norm = norm[:, 0, :] if norm.ndim == 3 else norm[:, 0][:, None]
    rounding = ROUNDING_STD * norm * p.f_scale[None, :]
    error = np.max(np.maximum(gap, rounding), axis=1)
    # the sum's rounding bound eps ||w||_2 ||f_window||_2, with ||f_window||_2 <= sqrt(n) max|f|
    bound = np.finfo(np.float64).eps * norm * p.f_scale[None, :] * np.sqrt(p.n)
    beyond = np.max(np.maximum(gap - bound, 0.0), axis=1)
    span = float(np.max(p.upper - p.lower))
    floor = float(np.max(np.ptp(p.f, axis=0))) / span**3 if span > 0 else 0.0
    scale = max(float(np.mean(np.abs(point.values[:, 0, :]))), floor)
    if floor == 0:  # constant samples: f''' = 0 exactly; any disagreement is the solves' rounding
        beyond = np.zeros_like(beyond)
    return (
        float(np.quantile(error, ERROR_QUANTILE, method="higher")),
        float(np.quantile(beyond, ERROR_QUANTILE, method="higher")),
        scale,
    )


EXACT_DOUBT = 0.05
"""Exact data: a measured error above this share of the typical ``|f'''|`` means no
setting resolved the samples (:func:`warn_exact_doubt`).  No lower level tells good from
bad fits on the automatic-choice benchmark (docs/measurements.md): good and bad exact fits
both measure about 2e-3 there."""


def warn_exact_doubt(error: float, unexplained: float, scale: float, degree: int) -> None:
    """Warn when the exact-data choice's measured error is a large share of ``|f'''|``.

    On exact data the error is measured, not guessed (:func:`exact_error`): on
    samples the automatic choice resolves it is 1e-5 of the typical ``|f'''|``
    or less; above :data:`EXACT_DOUBT`, and beyond rounding, the samples are too
    coarse, or too uneven for one ``h`` (a spacing that jumps 20-fold), for any
    setting tried.  Data whose ``f''' = 0`` (a quadratic) sit at the rounding
    floor and stay silent.
    """
    if not (scale > 0 and unexplained > EXACT_DOUBT * scale):
        return
    warnings.warn(
        f"h='auto' found no setting that resolves f''' on these exact samples: the fit and "
        f"its degree-{degree + 2} correction differ by {error:.3g}, {error / scale:.0%} of the "
        f"typical |f'''| ({scale:.3g}); the sampling is too coarse, or too uneven for one h. "
        "Sample more densely, fit the regions of different spacing separately, or pass x at "
        "full precision if it was rounded (float32)",
        Sph3learnWarning,
        stacklevel=5,
    )


def short_windows(scheme: Any, queries: FloatArray) -> bool:
    """Whether some window of a user's ``h`` at ``queries`` holds too few particles.

    A count, no fit: 1-D, fewer than ``p + 1`` particles within ``TAPER h``
    (the engine widens those, :mod:`sph3learn.local.window1d`); N-D, fewer
    than the degree's basis size within the ball.  A window with enough
    particles that is singular all the same (clustered particles) is widened
    at ``predict``, which warns there.
    """
    p = scheme.particles
    h = float(scheme.h)
    if p.dim == 1:
        lo, hi = interval_bounds(p.x1, queries[:, 0] - TAPER * h, queries[:, 0] + TAPER * h)
        return bool(np.any(hi - lo < min_particles(scheme.degree)))
    counts = p.tree.query_ball_point(queries, r=h, return_length=True)
    return bool(np.any(np.asarray(counts) < basis_size(p.dim, scheme.degree)))


def diagnose(scheme: Any, noisy: bool) -> FitDiagnostics:
    """Probe the fitted ``scheme`` (see the module docstring).

    Parameters
    ----------
    scheme : CorrectedScheme, DegreeBlend or ColumnGroups
        A fitted corrected scheme.
    noisy : bool
        Whether the noise level was estimated and is positive somewhere (the
        end zone and the noise test need it; a fixed ``h`` never estimates it).

    Returns
    -------
    FitDiagnostics
    """
    p = scheme.particles
    user_h = bool(getattr(scheme, "user_h", False))
    noisy = noisy and p.dim == 1
    q = p.x[probes_dense_at_ends(p.n, PROBES)]
    if user_h and not short_windows(scheme, q):
        user_h = False  # h holds enough particles at every probe: nothing to fit here
    if not (user_h or noisy):
        return FitDiagnostics()
    order = np.zeros((1, p.dim), dtype=np.intp)
    if p.dim == 1:
        order[0, 0] = 3
    if noisy:  # the noise lies far above the digits the monomial moments lose
        scheme = map_parts(scheme, lambda part: replace(part, moment_degree=PROBE_MOMENT_DEGREE))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Sph3learnWarning)  # the fit's own warning follows
            est = scheme.evaluate(q, order, need_norm=noisy, direct=True)
    except ValueError:  # a probe the fit cannot solve: predict names it where it is queried
        return FitDiagnostics()
    used_h = widened = None
    if user_h and est.reach is not None:
        wider = est.reach > scheme.h * (1 + 1e-9)
        if wider.any():
            used_h = float(np.median(np.maximum(est.reach, scheme.h)))
            widened = (int(wider.sum()), len(q), float(est.reach[wider].min()),
                       float(est.reach[wider].max()))  # fmt: skip
    if not noisy:
        return FitDiagnostics(used_h, widened)
    sigma = noise_at(scheme, q)
    se = standard_error(est, sigma)
    zone, ratio = end_zone(q[:, 0], np.max(se * se, axis=1))
    dominated = np.all(np.abs(est.values[:, 0, :]) < NOISE_DOMINATED * se, axis=0)
    structure = None if user_h else residual_structure(scheme)
    doubt = None
    outside = (q[:, 0] < zone[0]) | (q[:, 0] > zone[1])
    if outside.any():
        reach = np.zeros_like(se)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", Sph3learnWarning)
                raised = bias_corrected(scheme).evaluate(
                    q[outside], order, need_norm=True, direct=True
                )
            se_q = standard_error(raised, sigma[outside])
            gap = np.abs(est.values[outside, 0, :] - raised.values[:, 0, :])
            reach[outside] = gap + BAND_Z * se_q
        except ValueError:  # the raised fit cannot be solved there: its std is all we have
            reach[outside] = BAND_Z * se[outside]
        exact = np.all(sigma == 0, axis=0)
        doubt = end_doubt(q[:, 0], est.values[:, 0, :], reach, zone, exact | dominated)
    return FitDiagnostics(used_h, widened, zone, ratio, dominated, structure, doubt)


def end_doubt(
    x: FloatArray,
    values: FloatArray,
    reach: FloatArray,
    zone: tuple[float, float],
    skip: NDArray[np.bool_],
) -> FloatArray | None:
    """Per column, the band's largest reach from ``predict`` in the end zone, per the
    typical ``|f'''|``.

    ``max_{x_i outside zone} r_ic / s_c``, where ``r_ic = |theta_p - theta_q| + z
    se_q`` is how far the 95% interval of :mod:`~sph3learn.schemes.intervals`
    reaches from ``predict``'s estimate (the bias the degree-``q`` fit reveals plus
    its noise) and ``s_c`` the mean ``|f'''|`` of column ``c`` over the probes in
    the middle half of the span (:data:`INTERIOR`).  Above :data:`END_DOUBT` the
    estimates in the end zone are likely off by that share of the signal, and
    ``predict`` says so where it is queried there.

    Parameters
    ----------
    x : ndarray (P,)
        Sorted probe positions.
    values : ndarray (P, k)
        ``theta_p`` at the probes.
    reach : ndarray (P, k)
        ``r`` at the probes (used outside the zone only).
    zone : (float, float)
        The end zone's ``(left, right)``.
    skip : ndarray (k,) of bool
        Columns not to judge (exact: their own doubt warning; noise-dominated:
        warned as such): NaN.

    Returns
    -------
    ndarray (k,) or None
        ``None`` where no probe lies in the zone.
    """
    outside = (x < zone[0]) | (x > zone[1])
    if not outside.any():
        return None
    lo, hi = x[0] + np.array(INTERIOR) * (x[-1] - x[0])  # the probes crowd the ends
    inner = (x >= lo) & (x <= hi)
    typical = np.mean(np.abs(values[inner if inner.any() else slice(None)]), axis=0)
    worst = np.max(reach[outside], axis=0)
    ratio = np.divide(worst, typical, out=np.full_like(worst, np.inf), where=typical > 0)
    return np.where(skip, np.nan, ratio)


def residual_structure(scheme: Any) -> FloatArray | None:
    """Lag-1 correlation of the fit's order-0 residuals in the interior, and its z-score.

    With ``r_i = f_i - \\hat f(x_i)`` the residual of the fitted local polynomial
    (order 0, the same ``h(x)`` and degree) at the particles ``x_i`` in the
    interior (10% to 90% of the span), over ``N`` consecutive pairs
    ``(i, i + 1)`` (evenly spread; at most :data:`STRUCTURE_PAIRS`, and fewer where
    the windows are wide, :data:`STRUCTURE_WORK`), and the mean removed,

    .. math:: \\rho = \\frac{\\sum r_i r_{i+1}}{\\sqrt{\\sum r_i^2 \\sum r_{i+1}^2}},
       \\qquad z = \\rho \\sqrt N.

    White noise leaves ``rho`` near 0 (slightly negative: the fit shares
    neighbours), ``|z|`` of order 1; a signal the fit smoothed away stays in
    ``r`` and makes ``z`` large and positive.

    Returns
    -------
    ndarray (2, k) or None
        ``rho`` and ``z`` per column (NaN for an exact column, whose noise is 0);
        ``None`` with fewer than
        :data:`STRUCTURE_MIN_PAIRS` interior pairs or where the fit cannot be
        evaluated.
    """
    p = scheme.particles
    x = p.x1
    span = float(x[-1] - x[0])
    lo, hi = x[0] + STRUCTURE_ENDS * span, x[-1] - STRUCTURE_ENDS * span
    first = np.flatnonzero((x[:-1] >= lo) & (x[1:] <= hi))
    h = max(
        float(np.max(fit.profile.h)) if fit.profile is not None else float(fit.h)
        for fit in corrected_fits(scheme)
    )
    window = max(1.0, len(x) * min(1.0, 2 * TAPER * h / span))  # particles a window sums
    pairs = min(STRUCTURE_PAIRS, len(first), int(STRUCTURE_WORK / (2 * window)))
    if pairs < STRUCTURE_MIN_PAIRS:
        return None
    if len(first) > pairs:
        first = first[np.unique(np.linspace(0, len(first) - 1, pairs).round()).astype(np.intp)]
    rows = np.unique(np.concatenate([first, first + 1]))
    order = np.zeros((1, 1), dtype=np.intp)
    # noisy data: wide windows by their moments, as the probes of diagnose
    probe_scheme = map_parts(scheme, lambda part: replace(part, moment_degree=PROBE_MOMENT_DEGREE))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Sph3learnWarning)
            fitted = probe_scheme.evaluate(p.x[rows], order, need_norm=False, direct=True)
    except ValueError:
        return None
    r = p.f[rows] - fitted.values[:, 0, :]
    r = r - r.mean(axis=0)
    a, b = r[np.searchsorted(rows, first)], r[np.searchsorted(rows, first + 1)]
    denom = np.sqrt(np.sum(a * a, axis=0) * np.sum(b * b, axis=0))
    rho = np.where(denom > 0, np.sum(a * b, axis=0) / np.where(denom > 0, denom, 1.0), 0.0)
    # exact columns (noise 0) have no noise to tell structure from: their residuals are
    # the fit's rounding and smooth truncation, correlated by nature
    rho = np.where(np.asarray(scheme.noise_std()) > 0, rho, np.nan)
    return np.stack([rho, rho * np.sqrt(len(first))])


def warn_fit(diag: FitDiagnostics, h: float, chosen_h: float = float("nan")) -> None:
    """Warn of a widened user ``h``, of residual structure and of noise-dominated columns.

    ``h`` is the user's (NaN for ``h="auto"``), ``chosen_h`` the fit's typical one (the
    remedy the structure warning names: a third of it, degree 10).
    """
    if diag.widened is not None:
        count, total, low, high = diag.widened
        warnings.warn(
            f"h={h:.4g} holds too few particles for a solvable fit at {count} of {total} "
            f"probed positions: the fits there used {low:.4g} .. {high:.4g}, and h_ reports "
            f"the median half-width used, {diag.used_h:.4g}; pass a larger h",
            Sph3learnWarning,
            stacklevel=3,
        )
    structure = diag.structure
    if structure is not None and np.any(structure[1] > STRUCTURE_Z):
        bad = np.flatnonzero(structure[1] > STRUCTURE_Z)
        c = int(bad[np.argmax(structure[1, bad])])
        which = "" if structure.shape[1] == 1 else f" in {len(bad)} of {structure.shape[1]} columns"
        warnings.warn(
            f"the fit leaves structure in its residuals{which}: their lag-1 correlation over "
            f"the interior is {structure[0, c]:.2f} ({structure[1, c]:.1f} standard errors of "
            f"white noise), so the chosen h (h_ = {chosen_h:.4g}) smooths part of the signal "
            f"away and f''' may be biased; compare h={chosen_h / STRUCTURE_REMEDY:.3g}, "
            "degree=10 through predict_interval, or sample more densely",
            Sph3learnWarning,
            stacklevel=3,
        )
    dominated = diag.noise_dominated
    if dominated is not None and np.any(dominated):
        which = (
            "" if len(dominated) == 1 else f" in {int(dominated.sum())} of {len(dominated)} columns"
        )
        warnings.warn(
            f"the estimate is noise-dominated everywhere{which}: |f'''| is below "
            f"{NOISE_DOMINATED:g} standard errors at every probed position, so f''' cannot be "
            "told from zero; more samples or less noise are needed (predict_interval shows "
            "the range)",
            Sph3learnWarning,
            stacklevel=3,
        )


def ends_doubtful(diag: FitDiagnostics) -> NDArray[np.bool_]:
    """Per column ``(k,)``: whether the band's reach in the end zone exceeds
    :data:`END_DOUBT` of the signal (:func:`end_doubt`); all False without a zone."""
    if diag.end_doubt is None:
        return np.zeros(0, dtype=bool)
    return np.asarray(diag.end_doubt > END_DOUBT)  # NaN (exact, noise-dominated): False


def warn_end_queries(diag: FitDiagnostics, queries: FloatArray, stacklevel: int = 2) -> bool:
    """Warn when queries fall in the end zone and the ends are doubtful (:func:`ends_doubtful`);
    return whether it warned.

    ``stacklevel`` as :func:`warnings.warn`'s, counted from this function's caller.
    """
    doubtful = ends_doubtful(diag)
    if diag.end_zone is None or diag.end_variance is None or not doubtful.any():
        return False
    left, right = diag.end_zone
    outside = (queries[:, 0] < left) | (queries[:, 0] > right)
    if not outside.any():
        return False
    k = len(doubtful)
    which = "" if k == 1 else f" in {int(doubtful.sum())} of {k} columns"
    warnings.warn(
        f"{int(outside.sum())} of {len(queries)} queries lie within the ends' zone (x < "
        f"{left:.4g} or x > {right:.4g}), where the estimate's variance is over "
        f"{END_VARIANCE:g}x the interior's (up to {diag.end_variance:.3g}x) and the 95% "
        f"interval reaches {float(np.nanmax(diag.end_doubt)):.2g} of the typical |f'''| "
        f"from the estimate{which}; use "
        "predict(return_std=True) or predict_interval to weigh them, or drop them "
        "(end_zone_ gives the range). Warned once per fit",
        Sph3learnWarning,
        stacklevel=stacklevel + 1,
    )
    return True
