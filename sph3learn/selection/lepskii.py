"""Automatic ``(h, degree)`` for noisy 1-D data: Lepskii's rule, undersmoothed by degree.

With a known noise level (``noise_std_``) the stochastic error of every
candidate estimate is known exactly from its weights.  Lepskii's rule finds
the bias by comparing nested windows (Lepskii 1991; Goldenshluger & Nemirovski
1997), in 1-D over half-widths ``h`` (:func:`select_bandwidth_lepskii`) and in
N-D over neighbour counts ``K`` (:mod:`sph3learn.selection.lepskii_nd`).  An
estimated-MSE alternative and the Fan & Gijbels plug-in do worse (measured:
docs/measurements.md) and live in ``benchmarks/research/``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..local.binning import BinnedLadder
from ..local.estimate import FitSettings
from ..local.window1d import corrected_1d, min_particles
from .exact import select_bandwidth
from .ladder import (
    N_PROBES,
    BandwidthChoice,
    LadderSpec,
    noisy_ladder,
    probe_indices,
    stochastic_error,
)

FloatArray = NDArray[np.float64]

NOISY_DEGREES = (4, 6, 8)
"""Candidate degrees when the data are noisy."""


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
    counts: FloatArray | None = None,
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
    bias (measured: docs/measurements.md).  Among base degrees the one with the
    smallest ``(1 + lift_bias) * median(s)`` (lifted) or ``(1 + kappa) *
    median(s)`` (not lifted) of its final estimate wins.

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
    counts : ndarray (n,), optional
        Multiplicities of merged duplicates (the fits weight by them).

    Returns
    -------
    BandwidthChoice

    Raises
    ------
    ValueError
        From the exact-data fallback, with too few particles for any degree.
    """
    probes = x[probe_indices(len(x), n_probes)]
    sig = np.broadcast_to(np.asarray(sigma, dtype=np.float64), (f.shape[1],))
    best: BandwidthChoice | None = None
    ladders: dict[int, dict[str, FloatArray]] = {}
    binned = BinnedLadder(x, f, counts)  # the binned levels, shared by every degree
    spec = LadderSpec(sig, window, counts=counts, binned=binned)
    for p in degrees:
        ladder = noisy_ladder(x, f, probes, p, spec)
        if ladder is None:
            continue
        hs, est, stoch = ladder
        k = int(np.quantile(lepskii_levels(est, stoch, kappa), quantile, method="lower"))
        ladders[p] = {"h": hs, "error": np.median(stoch.max(axis=2), axis=1)}
        degree, err = p, float(np.median(stoch[k].max(axis=1))) * (1 + kappa)
        if degree_shift and k < len(hs) - 1 and len(x) >= 2 * min_particles(p + degree_shift):
            # undersmooth by degree: keep h, raise the degree, so the bias that
            # Lepskii allows (up to kappa * s) drops below the noise
            fit = FitSettings(p + degree_shift, window, counts=counts)
            lifted = corrected_1d(x, f, probes, hs[k], fit)
            s_lift = stochastic_error(
                sig[None, :], lifted.weight_norm[:, 0, None], lifted.rounding[:, 0, :]
            ).max(axis=1)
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
