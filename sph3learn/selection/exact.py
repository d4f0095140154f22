"""Automatic smoothing length and degree for the corrected scheme.

The error of a degree-``p`` estimate of f''' with half-width ``h`` is the sum of

* a truncation term that grows with ``h`` (like ``h^(p-2)`` at the ends),
* a stochastic term ``s(h) = sqrt(sigma^2 ||w||_2^2 + r(h)^2)`` from the noise
  ``sigma`` (``noise_std_``) and from rounding, the bound
  ``r(h) = eps ||w||_2 ||f_window||_2`` of the rounding floor, which grows like
  ``eps |f| / h^3``,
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

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from ..local.window1d import min_particles
from ..local.windows import TAPER
from .ladder import (
    LADDER_RATIO,
    N_PROBES,
    BandwidthChoice,
    LadderSpec,
    h_ladder,
    ladder_estimates,
    probe_indices,
)

FloatArray = NDArray[np.float64]

DEGREES = (4, 6, 8, 10, 12)
"""Candidate degrees of ``degree="auto"``: ``p - 3`` odd, the choice local
polynomial theory favours for a third derivative (same interior order as
``p + 1``, better behaved at the ends)."""

KAPPA = 2.0
ERROR_QUANTILE = 0.9
FIRST_STAGE_WINDOW = 128
"""The ladder is first climbed to windows of about this many particles, then in
stages of 4x wider windows while some degree's error has not clearly risen
(:func:`_risen`); exact-data optima sit at a few hundred particles, so wide
windows of large data are usually never fitted: fit time against the rare
optimum that only a wider window would find (measured: docs/measurements.md)."""

RISE_LEVELS = 3
"""Levels past a degree's error minimum before the climb may stop."""

RISE_FACTOR = 10.0
"""How far above its minimum a degree's error must be at the widest computed level."""


def _degree_errors(
    cache: dict[int, tuple[FloatArray, FloatArray]],
    degrees: list[int],
    mask: NDArray[np.bool_] | None = None,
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
    one-sided end windows have the largest truncation and rounding.  This
    score (with :data:`~sph3learn.selection.ladder.ROUNDING_RMS`,
    :data:`~sph3learn.selection.ladder.WIDENED_SHARE` and :func:`_refine`)
    lands closer to the best fixed ``h`` than the plain disagreement at the
    90th percentile (measured: docs/measurements.md).  With ``mask`` (``(L, P)``
    or ``(1, P)``) the maxima run over the probes it selects (``inf`` at a
    level that selects none): one region's score.
    """

    def worst(a: FloatArray) -> FloatArray:  # (L, P) -> (L,)
        a = np.where(np.isnan(a), np.inf, a)
        if mask is None:
            return a.max(axis=1)
        m = np.broadcast_to(mask, a.shape)
        return np.where(m.any(axis=1), np.where(m, a, -np.inf).max(axis=1), np.inf)

    diffs = []
    for lo, hi in zip(degrees[:-1], degrees[1:]):
        with np.errstate(invalid="ignore"):  # inf - inf where both windows widened
            d = np.abs(cache[lo][0] - cache[hi][0]).max(axis=2)
        diffs.append(worst(d))  # (L,)
    out = []
    for k, hi in enumerate(degrees[1:]):
        D = diffs[k]
        rho = np.ones_like(D)
        if k:
            prev = diffs[k - 1]
            usable = np.isfinite(prev) & (prev > 0) & np.isfinite(D)
            rho = np.where(usable, np.minimum(1.0, D / np.where(usable, prev, 1.0)), 1.0)
        S = worst(cache[hi][1].max(axis=2))
        out.append((hi, rho * D + KAPPA * S))
    return out


def _refine(
    x: FloatArray,
    f: FloatArray,
    probes: FloatArray,
    best: BandwidthChoice,
    degrees: list[int],
    spec: LadderSpec,
    cache: dict[int, tuple[FloatArray, FloatArray]],
    hs: FloatArray,
    subset: NDArray[np.bool_] | None = None,
) -> BandwidthChoice:
    """``best`` moved to ``h r^(-1/2)`` or ``h r^(1/2)`` if its estimated error is lower there.

    Near its minimum the max error of a high degree changes steeply per ladder
    step ``r = 1.3`` (the end windows' truncation; measured:
    docs/measurements.md), so half steps find the minimum of the error curve
    to within ``r^(1/4)``.  Only the (at most three) degrees that score
    ``best.degree`` are evaluated, at the two new ``h``; with ``subset``, at
    those probes only (one region's choice).
    """
    if subset is not None:
        probes = probes[subset]
        cache = {d: (est[:, subset], stoch[:, subset]) for d, (est, stoch) in cache.items()}
    j = degrees.index(best.degree)
    used = degrees[max(0, j - 2) : j + 1]
    k = int(np.flatnonzero(hs == best.h)[0])
    trial = best.h * LADDER_RATIO ** np.array([-0.5, 0.5])
    trial = trial[(trial >= hs[0]) & (trial <= hs[-1])]
    if len(trial) == 0:
        return best
    local = {}
    for d in used:
        est, stoch = ladder_estimates(x, f, probes, trial, d, spec)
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
    regions: bool = False,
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
    window : str
        Window weight, as for :func:`~sph3learn.local.window1d.corrected_1d`.
    max_neighbours : int, None or "auto"
        Thinning cap, as for :func:`~sph3learn.local.window1d.corrected_1d`;
        ``"auto"`` thins each degree to
        :func:`~sph3learn.local.window1d.exact_data_neighbours`.
    n_probes : int
        Number of probe particles.
    fixed_degree : bool
        Score the single degree in ``degrees`` rather than choose one.
    rtol : float
        Accuracy goal relative to the typical ``|f'''|``: the lowest degree
        whose estimated error is within ``max(2 * best, rtol * typical)`` is
        taken, since lower degrees are cheaper (``0``: the most accurate).
    regions : bool
        Choose the interior and the ends apart (not with ``fixed_degree``): the
        interior's ``(h, p)`` is scored at each level on the probes whose window
        ``TAPER h`` clears both ends, the ends' on the probes within ``TAPER h``
        of an end at the interior's ``h``; the ends' setting is ``ends`` of the
        result (``None`` where it equals the interior's).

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
    spec = LadderSpec(
        sigma, window, max_neighbours, as_predicted=not fixed_degree,
        check_residual=not np.any(sigma > 0),
    )  # fmt: skip
    spacing = float(x[-1] - x[0]) / max(len(x) - 1, 1)
    # typical window size per level (all levels at once if the data have no span)
    particles = 2 * TAPER * ladder / spacing if spacing > 0 else np.zeros_like(ladder)
    count = max(1, int(np.searchsorted(particles, FIRST_STAGE_WINDOW, "right")))
    room = np.minimum(probes - x[0], x[-1] - probes)
    split = regions and not fixed_degree
    cache: dict[int, tuple[FloatArray, FloatArray]] = {}
    done = 0  # ladder levels already scored
    while True:  # climb the ladder in stages until every degree's error has clearly risen
        hs = ladder[:count]
        for d in needed:
            est, stoch = ladder_estimates(x, f, probes, hs[done:], d, spec)
            old = cache.get(d, (est[:0], stoch[:0]))
            cache[d] = (np.concatenate([old[0], est]), np.concatenate([old[1], stoch]))
        done = count
        scored = _scores(cache, needed, degrees, fixed_degree)
        # the interior's scores: the probes whose windows clear both ends, per level
        centred = room[None, :] >= TAPER * hs[:, None]  # (L, P)
        inner_scored = _degree_errors(cache, needed, centred) if split else []
        if count == len(ladder) or (_risen(scored) and _risen(inner_scored)):
            break
        count = min(
            len(ladder),
            max(count + 1, int(np.searchsorted(particles, 4 * particles[count - 1], "right"))),
        )
    ladders = {used: {"h": hs, "error": err} for used, err in scored}
    best = _pick(scored, hs, cache, rtol)
    ends = None
    if best is not None and split:
        # the interior scored on the windows clear of both ends, the ends on their own:
        # one-sided end windows have the largest truncation, and their max over the
        # probes would otherwise set the interior's h (measured: docs/measurements.md)
        inner = _pick(inner_scored, hs, cache, rtol)
        if inner is not None:
            at_end = near_ends(x, probes, inner.h)
            inner = _refine(x, f, probes, inner, needed, spec, cache, hs, ~at_end)
            end = _pick(_degree_errors(cache, needed, at_end[None, :]), hs, cache, rtol)
            if end is not None:
                end = _refine(x, f, probes, end, needed, spec, cache, hs, at_end)
                if (end.h, end.degree) != (inner.h, inner.degree):
                    ends = end
            best = replace(inner, expected_error=max(inner.expected_error,
                           ends.expected_error if ends is not None else 0.0))  # fmt: skip
    elif best is not None and not fixed_degree:
        best = _refine(x, f, probes, best, needed, spec, cache, hs)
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
    return BandwidthChoice(best.h, best.degree, best.expected_error, ladders, ends=ends)


def near_ends(x: FloatArray, points: FloatArray, h: float) -> NDArray[np.bool_]:
    """Whether each point lies within ``TAPER h`` of an end of sorted ``x``: its window is
    one-sided there (the ends' region of :func:`select_bandwidth` with ``regions``).

    Examples
    --------
    >>> near_ends(np.linspace(0, 1, 11), np.array([0.1, 0.5, 0.95]), 0.1).tolist()
    [True, False, True]
    """
    return np.minimum(points - x[0], x[-1] - points) < TAPER * h


def _pick(
    scored: list[tuple[int, FloatArray]],
    hs: FloatArray,
    cache: dict[int, tuple[FloatArray, FloatArray]],
    rtol: float,
) -> BandwidthChoice | None:
    """The ``(h, degree)`` of least score; with ``rtol``, the cheapest degree good enough.

    Good enough: within 2x of the best, or within ``rtol`` of the typical
    ``|f'''|``.  ``None`` where no level has a finite score.
    """
    per_degree: list[BandwidthChoice] = []
    with np.errstate(invalid="ignore", divide="ignore"):
        for used, err in scored:
            k = int(np.argmin(err))
            if np.isfinite(err[k]):
                per_degree.append(BandwidthChoice(float(hs[k]), used, float(err[k])))
    if not per_degree:
        return None
    best = min(per_degree, key=lambda c: c.expected_error)
    if rtol > 0:
        finite = np.where(np.isfinite(cache[best.degree][0]), cache[best.degree][0], np.nan)
        typical = float(np.nanmedian(np.abs(finite))) if np.isfinite(finite).any() else 0.0
        goal = max(2.0 * best.expected_error, rtol * typical)
        best = min((c for c in per_degree if c.expected_error <= goal), key=lambda c: c.degree)
    return best
