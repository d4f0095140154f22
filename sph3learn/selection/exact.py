"""Automatic smoothing length and degree for the corrected scheme.

The error of a degree-``p`` estimate of f''' with half-width ``h`` is the sum of

* a truncation term that grows with ``h`` (like ``h^(p-2)`` at the ends),
* a stochastic term ``s(h) = sqrt(sigma^2 ||w||_2^2 + r(h)^2)`` from the noise
  ``sigma`` (``noise_std_``) and from rounding, ``r(h) = eps * sum_j |w_j f_j|``,
  the rounding floor, which grows like ``eps |f| / h^3``,
* and a hard limit: a window needs at least ``p + 1`` distinct particles.

:func:`select_bandwidth` balances them on a geometric ladder of ``h`` at a set
of probe particles spread over the data, ends included.  At each ``h`` the
truncation error of a degree-``p`` fit is measured by its disagreement with the
previous candidate degree on the same window, scaled by the factor the previous
step in degree gained (:func:`_degree_errors`); the chosen ``h`` is then refined
by half ladder steps.  A function of limited smoothness makes all degrees
disagree early, so ``"auto"`` picks a smaller ``h`` and a lower degree there.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..local.estimate import FitSettings
from ..local.window1d import corrected_1d, exact_data_neighbours, min_particles
from ..local.windows import TAPER, interval_bounds

FloatArray = NDArray[np.float64]

DEGREES = (4, 6, 8, 10, 12)
"""Candidate degrees of ``degree="auto"``: ``p - 3`` odd, the choice local
polynomial theory favours for a third derivative (same interior order as
``p + 1``, better behaved at the ends)."""

LADDER_RATIO = 1.3
KAPPA = 2.0
ERROR_QUANTILE = 0.9
N_PROBES = 48
ROUNDING_RMS = 0.6
"""Max rounding error over the particles per ``eps ||w||_2 ||f||_2 / sqrt(m)``
(:func:`window_counts`), as :func:`select_bandwidth` scores it.  Scanned on 201
i.i.d. particles (exp, sin 4x, sin 2 pi x, Gaussian bump; seeds 0-3): with
1/sqrt(12) (the standard deviation) ``h="auto"`` lands up to 2.5x the error
minimum (exp), with 1.2 up to 13x (sin 2 pi x); 0.6 stays within 1.7x except
for sin 2 pi x (4.3x)."""

FIRST_STAGE_WINDOW = 2048
"""The ladder is first climbed to windows of about this many particles, then in
stages of 4x wider windows while some degree's error has not clearly risen
(:func:`_risen`); exact-data optima sit at a few hundred particles, so wide
windows of large data are usually never fitted.  Measured on 60 exact-data cases
(six functions, n = 51 to 2e4, grid and i.i.d.): the same (h, degree) in 59, the
same error in all 60; n = 1e4 fits 1.4 s -> 0.22 s (bump, Runge), 0.6-0.7 s
(sin); exp and cubics, whose optimum is the wide window, are unchanged."""

RISE_LEVELS = 3
"""Levels past a degree's error minimum before the climb may stop."""

RISE_FACTOR = 10.0
"""How far above its minimum a degree's error must be at the widest computed level."""

WIDENED_SHARE = 0.125
"""Largest share of probes whose window ``predict`` widens, for a level still to be scored."""


@dataclass(frozen=True)
class BandwidthChoice:
    """The outcome of :func:`select_bandwidth`.

    Attributes
    ----------
    h : float
        Chosen half-width.
    degree : int
        Chosen polynomial degree.
    expected_error : float
        Estimated absolute error of f''' at the chosen setting (largest over
        the probes; their 90th percentile with a fixed degree).
    ladders : dict
        Per scored degree: the ``h`` ladder and the estimated error on it.

    Examples
    --------
    >>> BandwidthChoice(h=0.2, degree=8, expected_error=1e-9)
    BandwidthChoice(h=0.2, degree=8, expected_error=1e-09)
    """

    h: float
    degree: int
    expected_error: float
    ladders: dict[int, dict[str, FloatArray]] = field(repr=False, default_factory=dict)


def probe_indices(n: int, n_probes: int = N_PROBES) -> NDArray[np.intp]:
    """Evenly spaced particle ranks, both ends included."""
    return np.unique(np.linspace(0, n - 1, min(n, n_probes)).round().astype(np.intp))


def h_ladder(
    x: FloatArray, degree: int, ratio: float = LADDER_RATIO, support: float = 1.0
) -> FloatArray:
    """Half-widths from about ``(p + 2) / (2 support)`` mean spacings up to half the span.

    With ``support=TAPER`` the first window's support ``2 TAPER h`` spans just
    ``p + 2`` mean spacings, the smallest that holds a degree-``p`` fit on a
    grid: an under-resolved signal is most accurate there (KdV soliton, 301
    points on [-20, 20]: degree 12 there errs 3.4e-7 of the largest f''',
    at the former start, 1.5x wider, 3e-4).  The noisy selectors keep
    ``support=1``.
    """
    span = float(x[-1] - x[0])
    spacing = span / max(len(x) - 1, 1)
    h0 = 0.5 * (min_particles(degree) + 1) * spacing
    top = 0.5 * span
    if h0 >= top:
        return np.array([top])
    # rungs below h0 continue the same geometric grid (the rungs above are unchanged)
    below = int(np.floor(np.log(support * (1 + 1e-9)) / np.log(ratio)))
    count = int(np.ceil(np.log(top / h0) / np.log(ratio))) + 1
    return np.minimum(h0 * ratio ** np.arange(-below, count), top)


def ladder_estimates(
    x: FloatArray,
    f: FloatArray,
    probes: FloatArray,
    hs: FloatArray,
    degree: int,
    sigma: FloatArray,
    window: str,
    max_neighbours: int | None | str,
    as_predicted: bool = False,
) -> tuple[FloatArray, FloatArray]:
    """Estimates and stochastic errors, each ``(L, P, k)``, of one degree on a ladder.

    Entries whose window is too small for the degree (it had to be widened)
    are ``inf``, so they never win.  The stochastic error is
    ``sqrt(sigma^2 ||w||^2 + r^2)`` with ``r`` the rounding bound
    ``eps ||w||_2 ||f||_2``.  With ``as_predicted`` the ladder scores what
    ``predict`` returns at each fixed ``h``: ``r`` is replaced by its typical
    size ``ROUNDING_RMS r / sqrt(m)`` (:func:`window_counts`), and a level
    keeps the widened estimates of up to :data:`WIDENED_SHARE` of its probes
    (only the rest of a level is then ``inf``).
    """
    est = np.full((len(hs), len(probes), f.shape[1]), np.inf)
    stoch = np.full_like(est, np.inf)
    spacing = float(x[-1] - x[0]) / max(len(x) - 1, 1)
    needs = (min_particles(degree) + 1) * spacing * (1 - 1e-9)
    levels = np.flatnonzero(2 * TAPER * hs >= needs)
    if len(levels) == 0:
        return est, stoch
    cap = exact_data_neighbours(degree, len(x)) if max_neighbours == "auto" else max_neighbours
    P = len(probes)
    h_all = np.repeat(hs[levels], P)
    fit = FitSettings(degree, window, cap)
    try:  # every (level, probe) pair in one batched call
        r = corrected_1d(x, f, np.tile(probes, len(levels)), h_all, fit)
    except ValueError:  # some level is singular even when widened: score level by level
        for i in levels:
            try:
                one = corrected_1d(x, f, probes, hs[i], fit)
            except ValueError:
                continue
            shrink = (
                ROUNDING_RMS / np.sqrt(window_counts(x, probes, hs[i], cap)) if as_predicted else 1
            )
            _store(est, stoch, np.array([i]), one, hs[i] * np.ones(P), sigma, shrink, as_predicted)
        return est, stoch
    shrink = 1.0
    if as_predicted:
        shrink = ROUNDING_RMS / np.sqrt(window_counts(x, np.tile(probes, len(levels)), h_all, cap))
    _store(est, stoch, levels, r, h_all, sigma, shrink, as_predicted)
    return est, stoch


def window_counts(
    x: FloatArray, queries: FloatArray, h: float | FloatArray, cap: int | None
) -> FloatArray:
    """Particles ``m`` in each query's window (after thinning to ``cap``), at least 1.

    The rounding bound ``r = eps ||w||_2 ||f||_2`` assumes every rounding error
    at its largest and aligned with ``w``.  Independent errors of at most
    ``eps/2`` relative (standard deviation ``eps / sqrt(12)``) in the ``f_j``
    give an error of standard deviation ``eps sqrt(sum_j w_j^2 f_j^2) / sqrt(12)``,
    about ``r / sqrt(12 m)`` for slowly varying ``f``.  Measured (sin 4x, 1000
    i.i.d. particles, degree 10, ``m`` ~ 100): the max error over the particles
    at small ``h`` is 1/30 of the largest ``r``; ``sqrt(12 m)`` = 35.
    """
    h = np.broadcast_to(np.asarray(h, dtype=np.float64), np.shape(queries))
    centre = np.clip(queries, x[0] + h, x[-1] - h)
    lo, hi = interval_bounds(x, centre - TAPER * h, centre + TAPER * h)
    m = (hi - lo).astype(np.float64)
    if cap is not None:
        m = np.ceil(m / np.maximum(1.0, np.ceil(m / cap)))
    return np.maximum(m, 1.0)


def _store(est, stoch, levels, r, h_asked, sigma, shrink=1.0, tolerate=False) -> None:  # type: ignore[no-untyped-def]
    """Write a batched ladder result into ``est``/``stoch``; widened windows stay ``inf``.

    ``shrink`` (scalar or per query) multiplies the rounding bound; with
    ``tolerate``, levels with at most :data:`WIDENED_SHARE` widened probes keep them."""
    P = est.shape[1]
    widened = (r.reach > h_asked * (1 + 1e-12)).reshape(len(levels), P)
    if tolerate:
        widened &= widened.mean(axis=1, keepdims=True) > WIDENED_SHARE
    values = r.values[:, 0, :].reshape(len(levels), P, -1)
    noise = sigma[None, :] * r.weight_norm[:, 0, None]
    rounding = r.rounding[:, 0, :] * np.reshape(shrink, (-1, 1))
    s = np.sqrt(noise**2 + rounding**2).reshape(len(levels), P, -1)
    est[levels] = np.where(widened[:, :, None], np.inf, values)
    stoch[levels] = np.where(widened[:, :, None], np.inf, s)


def _degree_errors(
    cache: dict[int, tuple[FloatArray, FloatArray]], degrees: list[int]
) -> list[tuple[int, FloatArray]]:
    """Estimated max error over the probes, ``(L,)`` per ladder level, of each degree but the first.

    With ``D_k = max_probes |f_k - f_{k-1}|`` the disagreement of consecutive
    degrees ``p_{k-1} < p_k`` (:math:`\\approx` the error of ``p_{k-1}``) and
    ``S_k = max_probes s_k`` the stochastic error, the truncation error of
    ``p_k`` is extrapolated from the convergence in degree,

    .. math:: T_k = \\rho_k D_k, \\qquad \\rho_k = \\min(1, D_k / D_{k-1}),

    (``rho_1 = 1``): consecutive degrees gain about the same factor where the
    truncation error dominates, and where rounding dominates ``rho -> 1`` (the
    plain disagreement).  The score is ``T_k + kappa S_k``.  The maximum over
    the probes, ends included, is what the max error over the particles sees:
    one-sided end windows have the largest truncation and rounding.

    Measured on 201 i.i.d. particles of [0, 1] (max error of ``h="auto"``,
    ``rtol=0``, over that of the best of 25 fixed ``h`` at the same degree;
    seeds 0-3): the plain disagreement at the 90th percentile (the error of
    degree ``p_{k-1}``, which at its best ``h`` overestimates that of degree
    12 13x for sin 2 pi x) gave exp 5.5/5.9/12/2.8, sin 4x 4.9/3.8/20/16,
    sin 2 pi x 87/5.1/3.3/4.5 and a Gaussian bump 7.2/1.1/4.0/11; this score
    (with :data:`ROUNDING_RMS`, :data:`WIDENED_SHARE` and :func:`_refine`)
    gives 1.4/1.2/1.2/1.1, 1.7/1.3/0.5/1.3, 4.3/1.7/1.4/3.2 and 2.7/1.0/1.0/2.1.
    """
    diffs = []
    for lo, hi in zip(degrees[:-1], degrees[1:]):
        with np.errstate(invalid="ignore"):  # inf - inf where both windows widened
            d = np.abs(cache[lo][0] - cache[hi][0]).max(axis=2)
        diffs.append(np.where(np.isnan(d), np.inf, d).max(axis=1))  # (L,)
    out = []
    for k, hi in enumerate(degrees[1:]):
        D = diffs[k]
        rho = np.ones_like(D)
        if k:
            prev = diffs[k - 1]
            usable = np.isfinite(prev) & (prev > 0) & np.isfinite(D)
            rho = np.where(usable, np.minimum(1.0, D / np.where(usable, prev, 1.0)), 1.0)
        s = cache[hi][1].max(axis=2)
        S = np.where(np.isnan(s), np.inf, s).max(axis=1)
        out.append((hi, rho * D + KAPPA * S))
    return out


def _refine(
    x: FloatArray,
    f: FloatArray,
    probes: FloatArray,
    best: BandwidthChoice,
    degrees: list[int],
    args: tuple[FloatArray, str, int | None | str, bool],
    cache: dict[int, tuple[FloatArray, FloatArray]],
    hs: FloatArray,
) -> BandwidthChoice:
    """``best`` moved to ``h r^(-1/2)`` or ``h r^(1/2)`` if its estimated error is lower there.

    Near its minimum the max error of degree 12 changes about ``r^8`` = 8x per
    ladder step ``r = 1.3`` (the end windows' truncation): half steps find
    the minimum of the error curve to within ``r^(1/4)``.  Only the (at most
    three) degrees that score ``best.degree`` are evaluated, at the two new
    ``h``: about 6 ladder levels of one degree, against the ladder's ~75.
    """
    j = degrees.index(best.degree)
    used = degrees[max(0, j - 2) : j + 1]
    k = int(np.flatnonzero(hs == best.h)[0])
    trial = best.h * LADDER_RATIO ** np.array([-0.5, 0.5])
    trial = trial[(trial >= hs[0]) & (trial <= hs[-1])]
    if len(trial) == 0:
        return best
    local = {}
    for d in used:
        est, stoch = ladder_estimates(x, f, probes, trial, d, *args)
        local[d] = (np.concatenate([cache[d][0][k : k + 1], est]),
                    np.concatenate([cache[d][1][k : k + 1], stoch]))  # fmt: skip
    err = _degree_errors(local, used)[-1][1]
    i = int(np.argmin(err))
    if i == 0 or not err[i] < best.expected_error:
        return best
    return BandwidthChoice(float(trial[i - 1]), best.degree, float(err[i]))


def _scores(
    cache: dict[int, tuple[FloatArray, FloatArray]],
    needed: list[int],
    degrees: tuple[int, ...],
    fixed_degree: bool,
) -> list[tuple[int, FloatArray]]:
    """Estimated error per ladder level of each scored degree (see :func:`select_bandwidth`)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        if fixed_degree:  # degree p scored by its disagreement with p + 2
            p = degrees[0]
            score = np.abs(cache[p][0] - cache[p + 2][0]) + KAPPA * cache[p][1]
            score = np.where(np.isnan(score), np.inf, score).max(axis=2)  # (L, P)
            return [(p, np.quantile(score, ERROR_QUANTILE, axis=1, method="higher"))]
        return _degree_errors(cache, needed)


def _risen(scored: list[tuple[int, FloatArray]]) -> bool:
    """Whether wider windows can no longer win: each degree's error is past its minimum.

    True when, for every scored degree, the minimum lies at least
    ``RISE_LEVELS`` levels below the widest computed one and the error there
    exceeds ``RISE_FACTOR`` times the minimum (truncation then grows like
    ``h^(p - 2)`` on smooth data).
    """
    for _, err in scored:
        finite = np.isfinite(err)
        if not finite.any():
            return False
        k = int(np.nanargmin(np.where(finite, err, np.nan)))
        if k > len(err) - 1 - RISE_LEVELS or not err[-1] >= RISE_FACTOR * err[k]:
            return False
    return True


def select_bandwidth(
    x: FloatArray,
    f: FloatArray,
    degrees: tuple[int, ...] = DEGREES,
    noise_std: float | FloatArray = 0.0,
    window: str = "triweight",
    max_neighbours: int | None | str = "auto",
    n_probes: int = N_PROBES,
    fixed_degree: bool = False,
    rtol: float = 0.0,
) -> BandwidthChoice:
    """Choose ``(h, degree)`` for the corrected scheme.

    For each ``h`` of the ladder and each candidate degree ``p_k`` but the
    first, the error of the degree-``p_k`` estimate is scored by

    .. math:: E(p_k, h) = \\rho_k D_k + \\kappa\\, S_k, \\qquad
        D_k = \\max_{probes} |\\hat f'''_{p_k}(h) - \\hat f'''_{p_{k-1}}(h)|,

    the disagreement with the previous degree on the same window scaled by
    ``rho_k = min(1, D_k / D_{k-1})``, the factor the previous step in degree
    gained, plus ``kappa = 2`` times the largest stochastic error ``S_k`` over
    the probes (noise and typical rounding, see :func:`ladder_estimates`;
    details in :func:`_degree_errors`).  The ``(h, p_k)`` with the smallest
    ``E`` wins, and its ``h`` is refined by half ladder steps
    (:func:`_refine`).  The ladder is climbed in stages (windows of up to
    :data:`FIRST_STAGE_WINDOW` particles, then 4x wider) and the climb stops
    once every degree's error is clearly past its minimum (:func:`_risen`).
    With ``fixed_degree`` the one degree ``p`` is scored
    against ``p + 2`` by the 90th percentile over the probes of
    ``|f'''_p - f'''_{p+2}| + kappa s_p`` (with the rounding bound).

    Parameters
    ----------
    x : ndarray (n,)
        Sorted distinct positions.
    f : ndarray (n, k)
        Samples.
    degrees : tuple of int
        Candidate degrees in increasing order; with ``fixed_degree``, one degree.
    noise_std : float or ndarray (k,)
        Noise standard deviation per output (0 for exact data).
    window, max_neighbours
        As for :func:`~sph3learn.schemes.local1d.corrected_1d`; ``"auto"``
        thins each degree to :func:`~sph3learn.schemes.local1d.exact_data_neighbours`.
    n_probes : int
        Number of probe particles.
    fixed_degree : bool
        Score the single degree in ``degrees`` rather than choose one.
    rtol : float
        Accuracy goal relative to the typical ``|f'''|``: the lowest degree
        whose estimated error is within ``max(2 * best, rtol * typical)`` is
        taken, since lower degrees are cheaper (``0``: the most accurate).

    Returns
    -------
    BandwidthChoice

    Raises
    ------
    ValueError
        When no candidate has a window with enough particles.

    Examples
    --------
    >>> import numpy as np
    >>> x = np.linspace(0.0, 1.0, 201)
    >>> choice = select_bandwidth(x, np.exp(x)[:, None], rtol=1e-8)
    >>> choice.degree in DEGREES, 0 < choice.h <= 0.5, choice.expected_error < 1e-6
    (True, True, True)
    """
    probes = x[probe_indices(len(x), n_probes)]
    sigma = np.broadcast_to(np.asarray(noise_std, dtype=np.float64), (f.shape[1],))
    needed = [degrees[0], degrees[0] + 2] if fixed_degree else list(degrees)
    ladder = h_ladder(x, needed[0], support=TAPER)
    args = (sigma, window, max_neighbours, not fixed_degree)
    spacing = float(x[-1] - x[0]) / max(len(x) - 1, 1)
    # typical window size per level (all levels at once if the data have no span)
    particles = 2 * TAPER * ladder / spacing if spacing > 0 else np.zeros_like(ladder)
    count = max(1, int(np.searchsorted(particles, FIRST_STAGE_WINDOW, "right")))
    cache: dict[int, tuple[FloatArray, FloatArray]] = {}
    done = 0  # ladder levels already scored
    while True:  # climb the ladder in stages until every degree's error has clearly risen
        hs = ladder[:count]
        for d in needed:
            est, stoch = ladder_estimates(x, f, probes, hs[done:], d, *args)
            old = cache.get(d, (est[:0], stoch[:0]))
            cache[d] = (np.concatenate([old[0], est]), np.concatenate([old[1], stoch]))
        done = count
        scored = _scores(cache, needed, degrees, fixed_degree)
        if count == len(ladder) or _risen(scored):
            break
        count = min(
            len(ladder),
            max(count + 1, int(np.searchsorted(particles, 4 * particles[count - 1], "right"))),
        )
    ladders: dict[int, dict[str, FloatArray]] = {}
    per_degree: list[BandwidthChoice] = []
    with np.errstate(invalid="ignore", divide="ignore"):
        for used, err in scored:
            ladders[used] = {"h": hs, "error": err}
            k = int(np.argmin(err))
            if np.isfinite(err[k]):
                per_degree.append(BandwidthChoice(float(hs[k]), used, float(err[k])))
    best = min(per_degree, key=lambda c: c.expected_error) if per_degree else None
    if best is not None and rtol > 0:
        # the cheapest (lowest) degree that is good enough: within 2x of the best,
        # or within rtol of the typical |f'''|
        finite = np.where(np.isfinite(cache[best.degree][0]), cache[best.degree][0], np.nan)
        typical = float(np.nanmedian(np.abs(finite))) if np.isfinite(finite).any() else 0.0
        goal = max(2.0 * best.expected_error, rtol * typical)
        best = min((c for c in per_degree if c.expected_error <= goal), key=lambda c: c.degree)
    if best is not None and not fixed_degree:
        best = _refine(x, f, probes, best, needed, args, cache, hs)
    if best is None and fixed_degree and len(x) >= min_particles(degrees[0]):
        # too few particles to score against degree p + 2: use the widest window
        return BandwidthChoice(float(hs[-1]), degrees[0], float("inf"), ladders)
    if best is None:
        raise ValueError(
            f"too few particles for the corrected scheme's automatic h: no window of the "
            f"{len(x)} distinct x values holds the {min_particles(needed[-1]) + 1} particles "
            f"that scoring degree {needed[-1]} needs (clustered or too few points); pass a "
            "lower degree, a fixed h, or more particles"
        )
    return BandwidthChoice(best.h, best.degree, best.expected_error, ladders)
