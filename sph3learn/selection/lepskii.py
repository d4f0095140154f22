"""Automatic ``(h, degree)`` for noisy 1-D data: Lepskii's rule, undersmoothed by degree.

With a known noise level (``noise_std_``) the stochastic error of every
candidate estimate is known exactly from its weights.  The default rule
(``rule="lepskii"``) finds the bias by comparing nested windows (Lepskii 1991;
Goldenshluger & Nemirovski 1997).  The alternative ``rule="mse"``
(:func:`select_bandwidth_mse`) estimates the bias of each candidate ``(h, p)``
from its disagreement with degree ``p + 2`` on the same window and minimises
an estimated mean squared error; it measured worse on the noisy-data study.
The exact-data selector and the shared ladder live in :mod:`sph3learn.bandwidth`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .bandwidth import (
    N_PROBES,
    BandwidthChoice,
    h_ladder,
    ladder_estimates,
    probe_indices,
    select_bandwidth,
)
from .schemes.local1d import corrected_1d, min_particles

FloatArray = NDArray[np.float64]

NOISY_DEGREES = (4, 6, 8)
"""Candidate degrees when the data are noisy."""

MSE_NOISE_VECTORS = 8
"""Pure-noise vectors passed through the fits to measure the variance of a difference."""

MSE_SEED = 20240501
"""Seed of those vectors (the selection is deterministic)."""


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
    rule: str = "lepskii",
) -> BandwidthChoice:
    """Choose ``(h, degree)`` for noisy data by Lepskii's method (or an estimated MSE).

    With ``rule="mse"`` this is :func:`select_bandwidth_mse` (``kappa``,
    ``quantile``, ``degree_shift`` and ``lift_bias`` are then unused); it
    measured worse on the study and is not the default.  The rest of this
    docstring describes the default, ``rule="lepskii"``.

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
    rule : {"mse", "lepskii"}
        The selection rule.

    Returns
    -------
    BandwidthChoice
    """
    if rule not in ("mse", "lepskii"):
        raise ValueError(f"rule must be 'mse' or 'lepskii', got {rule!r}")
    if rule == "mse":
        choice = select_bandwidth_mse(x, f, sigma, degrees, window, n_probes)
        if choice is not None:
            return choice
        return _too_few(x, f, sigma, degrees, window)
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
    if best is None:
        return _too_few(x, f, sigma, degrees, window)
    return BandwidthChoice(best.h, best.degree, best.expected_error, ladders)


def _too_few(
    x: FloatArray, f: FloatArray, sigma: FloatArray, degrees: tuple[int, ...], window: str
) -> BandwidthChoice:
    """Too few particles for the noisy rules: the exact-data rule, noise included."""
    return select_bandwidth(
        x, f, degrees, noise_std=sigma, window=window, fixed_degree=len(degrees) == 1
    )


def bias_envelope(
    raw: FloatArray, threshold: FloatArray, hs: FloatArray, power: float
) -> FloatArray:
    """Squared-bias estimate per ladder level from the significant raw estimates.

    Parameters
    ----------
    raw : ndarray (L, k)
        Unbiased estimates ``B_l`` of the mean squared bias at each level (they
        may be negative: noise).
    threshold : ndarray (L, k)
        ``B_l`` counts only where ``B_l > threshold_l`` (significant).
    hs : ndarray (L,)
        Increasing half-widths.
    power : float
        Leading-order exponent: the squared bias grows like ``h^power``.

    Returns
    -------
    ndarray (L, k)
        :math:`\\hat b^2_l = \\max_{l' \\ge l,\\ B_{l'}\\ \\mathrm{significant}}
        B_{l'} (h_l / h_{l'})^{power}`, 0 where no wider level is significant:
        a bias seen at a wide window is carried down to narrower ones by the
        leading-order law, so a bias too small to detect at ``h_l`` itself (its
        noise is larger there) is not taken for zero.

    Examples
    --------
    >>> import numpy as np
    >>> raw = np.array([0.0, -1.0, 4.0, 64.0])[:, None]
    >>> bias_envelope(raw, np.full_like(raw, 10.0), np.array([1.0, 2.0, 4.0, 8.0]), 2).ravel()
    array([ 1.,  4., 16., 64.])
    """
    ok = np.isfinite(raw) & (raw > threshold)
    scaled = np.where(ok, raw, 0.0)  # (L, k)
    ratio = (hs[:, None] / hs[None, :]) ** power  # (l, l')
    wider = np.triu(np.ones((len(hs), len(hs)), dtype=bool))  # l' >= l
    return np.max(np.where(wider[:, :, None], ratio[:, :, None] * scaled[None], 0.0), axis=1)


def select_bandwidth_mse(
    x: FloatArray,
    f: FloatArray,
    sigma: FloatArray,
    degrees: tuple[int, ...] = NOISY_DEGREES,
    window: str = "triweight",
    n_probes: int = N_PROBES,
    z: float = 2.0,
    trim: float = 0.1,
    n_noise: int = MSE_NOISE_VECTORS,
) -> BandwidthChoice | None:
    """Choose ``(h, degree)`` for noisy data by an estimated mean squared error.

    For every candidate degree ``p`` and ladder level ``h_l`` the estimate
    :math:`\\hat f_{p}` is compared at each probe ``i`` with the degree ``p + 2``
    estimate on the same window, whose bias is of higher order.  Their
    difference ``d_i`` is linear in the data, so

    .. math:: E\\, d_i^2 = (b_{p,i} - b_{p+2,i})^2 + v_i, \\qquad
              v_i = \\sigma^2 \\lVert w^{(p+2)}_i - w^{(p)}_i \\rVert^2,

    and ``v_i`` is measured by passing ``n_noise`` pure-noise vectors through
    the same fits.  ``B_l = mean_i (d_i^2 - v_i)`` is an unbiased estimate of
    the mean squared bias over the probes (the ``trim`` fraction of probes at
    each end left out: one-sided end windows would dominate any global choice).
    It is counted only where significant, ``B_l > z sqrt(2 / P_eff) mean_i v_i``
    with ``P_eff = clip(span / (3 h_l), 1, P)`` the number of disjoint windows
    (at the widest windows all probes share one noise draw), and carried to
    narrower windows by the leading-order law ``b_p ~ h^(p-2)``
    (:func:`bias_envelope`).  The estimated error is

    .. math:: \\widehat{\\mathrm{MSE}}(p, h_l) = \\hat b^2_{p,l} + \\mathrm{mean}_i\\, s_{p,i}^2,

    ``s`` the stochastic error (noise and rounding), and the candidate with the
    smallest one wins.  This replaces Lepskii's ``(1 + kappa) s`` proxy by an
    estimate of the error itself, so the choice between a low degree on a wide
    window and a higher degree on a narrower one (and the lift of the degree
    at a given ``h``) is made on one scale.

    Measured on the 72-case noisy-data study (``examples/noisy_study.py``) it is
    *worse* than the default Lepskii rule, so it is not the default: median
    auto/best ratio 1.36 (Lepskii 1.20), worst 8.8 (14.8), still 25/36 peers
    matched, coverage in [0.8, 0.995] on 33% of cases (49%); with ``z = 3``
    worst 6.2, median 1.35, 31%.  The reason is the bias estimate itself: a
    bias is seen only through a difference whose noise is that of the
    degree ``p + 2`` fit (about twice the candidate's), so biases of the size
    of the candidate's own noise go unseen and the rule oversmooths; at the
    widest windows all probes share one noise draw and a single large draw
    of the reference fakes a bias.

    Parameters
    ----------
    x, f : ndarray (n,), (n, k)
        Sorted distinct positions and samples.
    sigma : ndarray (k,)
        Noise standard deviation per column.
    degrees : tuple of int
        Candidate degrees (each needs the ``p + 2`` fit as its reference).
    window : str
        Window weight.
    n_probes : int
        Number of probe particles.
    z : float
        Significance of a bias estimate, in standard errors.
    trim : float
        Fraction of the probes at each end left out of the means.
    n_noise : int
        Pure-noise vectors used to measure ``v_i``.

    Returns
    -------
    BandwidthChoice or None
        ``None`` when no degree and its reference fit the data (too few particles).
    """
    n, k = f.shape
    sig = np.broadcast_to(np.asarray(sigma, dtype=np.float64), (k,))
    probes = x[probe_indices(n, n_probes)]
    hs = h_ladder(x, min(degrees), ratio=1.2)
    noise = np.random.default_rng(MSE_SEED).standard_normal((n, n_noise))
    data = np.concatenate([f, noise], axis=1)
    scale = np.concatenate([sig, np.zeros(n_noise)])  # noise columns: no stochastic error
    fits: dict[int, tuple[FloatArray, FloatArray]] = {}
    for p in sorted(set(degrees) | {p + 2 for p in degrees}):
        if n >= 2 * min_particles(p):
            fits[p] = ladder_estimates(x, data, probes, hs, p, scale, window, None)
    P = len(probes)
    cut = int(np.floor(trim * P)) if P > 2 * int(np.floor(trim * P)) + 2 else 0
    inner = slice(cut, P - cut)
    span = float(x[-1] - x[0])
    p_eff = np.clip(span / (3.0 * hs), 1.0, P - 2 * cut)
    best: BandwidthChoice | None = None
    ladders: dict[int, dict[str, FloatArray]] = {}
    for p in degrees:
        if p not in fits or p + 2 not in fits:
            continue
        est, stoch = fits[p]
        with np.errstate(invalid="ignore"):  # inf - inf at levels too narrow for p + 2
            diff = (fits[p + 2][0] - est)[:, inner]  # (L, P', k + n_noise)
            v = np.mean(diff[..., k:] ** 2, axis=2, keepdims=True) * sig**2  # (L, P', k)
            raw = np.mean(diff[..., :k] ** 2 - v, axis=1)  # (L, k)
            threshold = z * np.sqrt(2.0 / p_eff)[:, None] * np.mean(v, axis=1)
        bias2 = bias_envelope(raw, threshold, hs, 2.0 * (p - 2))
        mse = np.max(bias2 + np.mean(stoch[:, inner, :k] ** 2, axis=1), axis=1)
        mse[~np.isfinite(mse) | ~np.isfinite(raw).all(axis=1)] = np.inf
        ladders[p] = {"h": hs, "error": np.sqrt(mse)}
        j = int(np.argmin(mse))
        if np.isfinite(mse[j]) and (best is None or np.sqrt(mse[j]) < best.expected_error):
            best = BandwidthChoice(float(hs[j]), p, float(np.sqrt(mse[j])))
    if best is None:
        return None
    return BandwidthChoice(best.h, best.degree, best.expected_error, ladders)
