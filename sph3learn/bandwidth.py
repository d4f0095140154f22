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
NOISY_DEGREES = (4, 6, 8)
"""Candidate degrees when the data are noisy."""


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


def lepskii_levels(est: FloatArray, stoch: FloatArray, kappa: float) -> NDArray[np.intp]:
    """Per probe, the last ladder level that agrees with every narrower one.

    Parameters
    ----------
    est, stoch : ndarray (L, P, k)
        Estimates and their stochastic errors on a ladder of ``L`` widening
        windows (narrowest first) at ``P`` probes, ``k`` values each.
    kappa : float
        Agreement threshold: level ``k`` is accepted while
        ``|est_k - est_j| <= kappa * stoch_j`` for all ``j < k`` and every value.

    Returns
    -------
    ndarray (P,) of int
        The accepted level per probe (0 if level 1 already disagrees).

    Examples
    --------
    >>> import numpy as np
    >>> est = np.array([0.0, 0.1, 0.2, 5.0])[:, None, None]
    >>> lepskii_levels(est, np.ones_like(est), kappa=1.0).tolist()
    [2]
    """
    levels = np.zeros(est.shape[1], dtype=np.intp)
    alive = np.ones(est.shape[1], dtype=bool)
    for k in range(1, len(est)):
        diff = np.abs(est[k][None] - est[:k])
        alive &= np.all(diff <= kappa * stoch[:k], axis=(0, 2))
        levels[alive] = k
    return levels


def select_bandwidth_lepskii(
    x: FloatArray,
    f: FloatArray,
    sigma: FloatArray,
    degrees: tuple[int, ...] = NOISY_DEGREES,
    window: str = "triweight",
    n_probes: int = N_PROBES,
    kappa: float = 2.5,
    quantile: float = 0.5,
    degree_shift: int = 2,
    lift_bias: float = 1.0,
) -> BandwidthChoice:
    """Choose ``(h, degree)`` for noisy data by Lepskii's method.

    With the noise level ``sigma`` (``noise_std_``) the stochastic error of
    every estimate is known from its weights, ``s = sqrt(sigma^2 ||w||^2 + r^2)``.
    For each candidate degree the ladder ``h_0 < h_1 < ...`` is climbed at every
    probe while the new estimate agrees with all narrower ones,

    .. math:: |\\hat f^{(3)}_k - \\hat f^{(3)}_j| \\le \\kappa\\, s_j \\quad \\forall j < k,

    so the bias stays below ``kappa`` times the noise (Lepskii 1991;
    Goldenshluger & Nemirovski 1997).  The global level is the median (``quantile``)
    of the probes' levels.  The estimate is then undersmoothed *by degree*: at
    the chosen ``h`` the degree is raised by ``degree_shift`` (2), which removes
    most of the bias Lepskii tolerates (up to ``kappa * s``) for a modest rise in
    variance, so that ``return_std`` bands cover better.  The lift is skipped
    where the median probe never rejected a level: the widest window shows no
    bias (on the study this took the worst auto/best ratio from 32 to ~2.4, on
    exp, whose best setting is degree 4 at the widest window).  Among base
    degrees the one with the smallest ``(1 + lift_bias or kappa) * median(s)``
    of its final estimate wins.  Measured on the noisy-data
    study (``examples/noisy_study.py``) this lands closer to the best fixed
    ``(h, degree)`` than the asymptotic plug-in of :mod:`sph3learn.plugin`.

    Parameters
    ----------
    x, f : ndarray (n,), (n, k)
        Sorted distinct positions and samples.
    sigma : ndarray (k,)
        Noise standard deviation per column.
    degrees : tuple of int
        Candidate degrees.
    window : str
        Window weight.
    n_probes : int
        Number of probe particles.
    kappa : float
        Agreement threshold in units of the stochastic error.
    quantile : float
        Quantile of the per-probe levels taken as the global level.
    degree_shift : int
        Degrees added after the choice of ``h`` (0 for plain Lepskii).
    lift_bias : float
        Bias allowance of the lifted estimate, in units of its noise.

    Returns
    -------
    BandwidthChoice
    """
    probes = x[probe_indices(len(x), n_probes)]
    sig = np.broadcast_to(np.asarray(sigma, dtype=np.float64), (f.shape[1],))
    best: BandwidthChoice | None = None
    ladders: dict[int, dict[str, FloatArray]] = {}
    for p in degrees:
        if len(x) < 2 * min_particles(p):
            continue
        hs = h_ladder(x, p, ratio=1.2)
        est, stoch = ladder_estimates(x, f, probes, hs, p, sig, window, None)
        valid = np.all(np.isfinite(est), axis=(1, 2))
        if not valid.any():
            continue
        first = int(np.argmax(valid))
        est, stoch, hs = est[first:], stoch[first:], hs[first:]
        k = int(np.quantile(lepskii_levels(est, stoch, kappa), quantile, method="lower"))
        ladders[p] = {"h": hs, "error": np.median(stoch.max(axis=2), axis=1)}
        degree, err = p, float(np.median(stoch[k].max(axis=1))) * (1 + kappa)
        if degree_shift and k < len(hs) - 1 and len(x) >= 2 * min_particles(p + degree_shift):
            # undersmooth by degree: keep h, raise the degree, so the bias that
            # Lepskii allows (up to kappa * s) drops below the noise
            lifted = corrected_1d(x, f, probes, hs[k], p + degree_shift, window=window)
            noise = sig[None, :] * lifted.weight_norm[:, 0, None]
            s_lift = np.sqrt(noise**2 + lifted.rounding[:, 0, :] ** 2).max(axis=1)
            degree, err = p + degree_shift, float(np.median(s_lift)) * (1 + lift_bias)
        if best is None or err < best.expected_error:
            best = BandwidthChoice(float(hs[k]), degree, err)
    if best is None:  # too few particles for Lepskii: the exact-data rule, noise included
        return select_bandwidth(
            x,
            f,
            degrees if len(degrees) > 1 else degrees,
            noise_std=sigma,
            window=window,
            fixed_degree=len(degrees) == 1,
        )
    return BandwidthChoice(best.h, best.degree, best.expected_error, ladders)
