"""Rejected research: an estimated-MSE rule for noisy 1-D data (measured worse than Lepskii).

Moved out of the package (it was reachable only from tests).  It measured worse
than the default Lepskii rule on the 72-case noisy study (median auto/best
ratio 1.36 against 1.20; worst 8.8 against 14.8 but coverage worse), see its
docstring.  Run its test with ``python -m pytest benchmarks/research``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sph3learn.local.window1d import min_particles
from sph3learn.selection.ladder import (
    N_PROBES,
    BandwidthChoice,
    LadderSpec,
    h_ladder,
    ladder_estimates,
    probe_indices,
)
from sph3learn.selection.lepskii import NOISY_DEGREES

FloatArray = NDArray[np.float64]

MSE_NOISE_VECTORS = 8
"""Pure-noise vectors passed through the fits to measure the variance of a difference."""

MSE_SEED = 20240501
"""Seed of those vectors (the selection is deterministic)."""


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
            fits[p] = ladder_estimates(x, data, probes, hs, p, LadderSpec(scale, window))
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
