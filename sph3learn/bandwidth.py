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
next candidate degree ``p'`` on the same window; where ``p'`` is the more
accurate fit, this bounds the error of both.  A function of limited smoothness
makes all degrees disagree early, so ``"auto"`` picks a smaller ``h`` and a
lower degree there.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .schemes.local1d import corrected_1d, exact_data_neighbours, min_particles

FloatArray = NDArray[np.float64]

DEGREES = (4, 6, 8, 10, 12)
"""Candidate degrees of ``degree="auto"``: ``p - 3`` odd, the choice local
polynomial theory favours for a third derivative (same interior order as
``p + 1``, better behaved at the ends)."""

LADDER_RATIO = 1.3
KAPPA = 2.0
ERROR_QUANTILE = 0.9
N_PROBES = 48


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
        Estimated absolute error of f''' at the chosen setting (90th
        percentile over the probes).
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


def h_ladder(x: FloatArray, degree: int, ratio: float = LADDER_RATIO) -> FloatArray:
    """Half-widths from about ``p + 2`` mean spacings up to half the data span."""
    span = float(x[-1] - x[0])
    spacing = span / max(len(x) - 1, 1)
    h0 = 0.5 * (min_particles(degree) + 1) * spacing
    top = 0.5 * span
    if h0 >= top:
        return np.array([top])
    count = int(np.ceil(np.log(top / h0) / np.log(ratio))) + 1
    return np.minimum(h0 * ratio ** np.arange(count), top)


def ladder_estimates(
    x: FloatArray,
    f: FloatArray,
    probes: FloatArray,
    hs: FloatArray,
    degree: int,
    sigma: FloatArray,
    window: str,
    max_neighbours: int | None | str,
) -> tuple[FloatArray, FloatArray]:
    """Estimates and stochastic errors, each ``(L, P, k)``, of one degree on a ladder.

    Entries whose window is too small for the degree (it had to be widened)
    are ``inf``, so they never win.
    """
    est = np.full((len(hs), len(probes), f.shape[1]), np.inf)
    stoch = np.full_like(est, np.inf)
    spacing = float(x[-1] - x[0]) / max(len(x) - 1, 1)
    levels = np.flatnonzero(2 * hs >= (min_particles(degree) + 1) * spacing)
    if len(levels) == 0:
        return est, stoch
    cap = exact_data_neighbours(degree, len(x)) if max_neighbours == "auto" else max_neighbours
    P = len(probes)
    h_all = np.repeat(hs[levels], P)
    try:  # every (level, probe) pair in one batched call
        r = corrected_1d(
            x, f, np.tile(probes, len(levels)), h_all, degree, window=window, max_neighbours=cap
        )
    except ValueError:  # some level is singular even when widened: score level by level
        for i in levels:
            try:
                one = corrected_1d(x, f, probes, hs[i], degree, window=window, max_neighbours=cap)
            except ValueError:
                continue
            _store(est, stoch, np.array([i]), one, hs[i] * np.ones(P), sigma)
        return est, stoch
    _store(est, stoch, levels, r, h_all, sigma)
    return est, stoch


def _store(est, stoch, levels, r, h_asked, sigma) -> None:  # type: ignore[no-untyped-def]
    """Write a batched ladder result into ``est``/``stoch``; widened windows stay ``inf``."""
    P = est.shape[1]
    widened = (r.h > h_asked * (1 + 1e-12)).reshape(len(levels), P)
    values = r.values[:, 0, :].reshape(len(levels), P, -1)
    noise = sigma[None, :] * r.weight_norm[:, 0, None]
    s = np.sqrt(noise**2 + r.rounding[:, 0, :] ** 2).reshape(len(levels), P, -1)
    est[levels] = np.where(widened[:, :, None], np.inf, values)
    stoch[levels] = np.where(widened[:, :, None], np.inf, s)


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

    For each ``h`` of the ladder and each pair of consecutive candidate degrees
    ``p < p'``, the error of the degree-``p'`` estimate is scored at every probe
    particle by

    .. math:: E(p', h) = |\\hat f'''_{p}(h) - \\hat f'''_{p'}(h)| + \\kappa\\, s_{p'}(h),

    the disagreement with the lower-degree fit on the same window plus
    ``kappa = 2`` times the stochastic error.  The ``(h, p')`` with the smallest
    90th percentile of ``E`` over the probes wins.  With ``fixed_degree`` the
    one degree ``p`` is scored against ``p + 2``, with ``kappa s_p``.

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
    if fixed_degree:
        pairs = [(degrees[0], degrees[0] + 2, degrees[0])]
    else:
        pairs = [(lo, hi, hi) for lo, hi in zip(degrees[:-1], degrees[1:])]
    needed = sorted({d for pair in pairs for d in pair[:2]})
    hs = h_ladder(x, needed[0])
    cache = {
        d: ladder_estimates(x, f, probes, hs, d, sigma, window, max_neighbours) for d in needed
    }
    ladders: dict[int, dict[str, FloatArray]] = {}
    per_degree: list[BandwidthChoice] = []
    with np.errstate(invalid="ignore"):
        for lo, hi, used in pairs:
            score = np.abs(cache[lo][0] - cache[hi][0]) + KAPPA * cache[used][1]
            score = np.where(np.isnan(score), np.inf, score).max(axis=2)  # (L, P)
            err = np.quantile(score, ERROR_QUANTILE, axis=1, method="higher")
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
