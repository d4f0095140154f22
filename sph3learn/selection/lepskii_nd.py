"""Automatic neighbourhood size for noisy particles in d dimensions.

In d dimensions the corrected scheme's neighbourhood is the ``K`` nearest
particles (:mod:`sph3learn.local.knn`), so the smoothing length is
``h = r_K``, the distance to the ``K``-th neighbour, and it adapts to the local
density by construction.  On noisy data the asymptotic MSE of a degree-``p``
estimate of a third partial is

.. math::
    \\mathrm{MSE}(h) \\approx B^2 h^{2(p-2)} + \\frac{V \\sigma^2}{n\\, \\rho\\, h^{d+6}},

(bias from the degree-``p+1`` Taylor term, ``p - 3`` odd; variance from
``||w||^2 \\propto 1 / (n \\rho h^{d+6})``), minimised at
``h \\propto n^{-1/(2p+d+2)}``, i.e. ``K \\propto n h^d \\propto
n^{(2p+2)/(2p+d+2)}``.  The constants ``B`` (a pilot ``f^{(p+1)}``) and
``V`` are not estimated here: :func:`select_neighbours_lepskii` measures the
variance of every candidate exactly from its weights and the noise level, and
finds the bias by Lepskii's comparison of nested neighbourhoods, as the 1-D
selector :func:`sph3learn.selection.lepskii.select_bandwidth_lepskii` does; this
attains the rate above without its constants (Lepskii 1991; Goldenshluger &
Nemirovski 1997).  Measured on 2-D i.i.d. points: docs/measurements.md and
``tests/test_nd_noise.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from ..local.estimate import FitSettings
from ..local.knn import basis_size, corrected_nd, third_order_indices
from .ladder import k_ladder, probe_indices, stochastic_error
from .lepskii import lepskii_levels

FloatArray = NDArray[np.float64]

NOISY_DEGREES_ND = (4, 6)
"""Candidate total degrees for noisy N-D data (``p - 3`` odd)."""

N_PROBES_ND = 64
RESOLVED_SHARE = 0.25
"""Lepskii's level is raised to the first ``K`` whose noise is at most this share of
the estimate: below it the nested comparisons reject by chance, above it the
floor would oversmooth well-resolved data (measured: docs/measurements.md)."""


@dataclass(frozen=True)
class NeighbourChoice:
    """The outcome of :func:`select_neighbours_lepskii`.

    Attributes
    ----------
    neighbours : int
        Chosen ``K``.
    degree : int
        Chosen total degree.
    expected_error : float
        ``(1 + kappa)`` times the median stochastic error of the chosen
        estimate at the probes (the bias Lepskii tolerates plus the noise).
    ladders : dict
        Per scored degree: the ``K`` ladder and the median stochastic error on it.
    """

    neighbours: int
    degree: int
    expected_error: float
    ladders: dict[int, dict[str, FloatArray]]


def _resolved(est: FloatArray, stoch: FloatArray) -> bool:
    """Whether an estimate stands out of its noise: median stochastic error (largest
    partial) at most ``RESOLVED_SHARE`` of the median largest ``|estimate|`` over probes."""
    return bool(np.median(stoch.max(axis=1)) <= RESOLVED_SHARE * np.median(np.abs(est).max(axis=1)))


def select_neighbours_lepskii(
    tree: cKDTree,
    x: FloatArray,
    f: FloatArray,
    sigma: FloatArray,
    degrees: tuple[int, ...] = NOISY_DEGREES_ND,
    window: str = "triweight",
    kappa: float = 2.5,
    quantile: float = 0.5,
    n_probes: int = N_PROBES_ND,
) -> NeighbourChoice:
    """Choose ``(K, degree)`` for noisy d-dimensional data by Lepskii's method.

    For each candidate degree ``p`` the ladder ``K_0 < K_1 < ...``
    (:func:`k_ladder`) is climbed at every probe while all third partials of
    the new estimate agree with every narrower one within ``kappa`` times their
    stochastic error ``s = sqrt((sigma ||w||_2)^2 + r^2)``, with the rounding
    bound ``r = eps max|f| ||w||_2 sqrt(K)``
    (:func:`~sph3learn.selection.lepskii.lepskii_levels`).
    The global level is the ``quantile`` of the probes' levels; the climb stops
    as soon as that quantile can no longer change, so a small optimal ``K``
    costs only small neighbourhoods.  The degree with the smallest
    ``(1 + kappa) median(s)`` at its level wins.

    Parameters
    ----------
    tree : cKDTree
        Tree over ``x``.
    x, f : ndarray (n, d), (n, k)
        Distinct positions and samples.
    sigma : ndarray (k,)
        Noise standard deviation per column (positive somewhere).
    degrees : tuple of int
        Candidate degrees; those with more basis functions than ``n / 2`` are skipped.
    window : str
        Window weight.
    kappa : float
        Agreement threshold in units of the stochastic error.
    quantile : float
        Quantile of the per-probe levels taken as the global level.
    n_probes : int
        Number of probe particles.

    Returns
    -------
    NeighbourChoice

    Raises
    ------
    ValueError
        If no candidate degree fits the number of particles.
    """
    n, dim = x.shape
    orders = third_order_indices(dim)
    probes = x[probe_indices(n, n_probes)]
    P = len(probes)
    settled = int(np.floor(quantile * (P - 1))) + 1  # dead probes that fix the quantile
    eps_f = np.finfo(float).eps * np.max(np.abs(f), axis=0)
    best: NeighbourChoice | None = None
    ladders: dict[int, dict[str, FloatArray]] = {}
    for p in degrees:
        if 2 * basis_size(dim, p) > n:
            continue
        ks = k_ladder(n, dim, p)
        est, stoch = [], []
        resolved: list[bool] = []
        levels = np.zeros(P, dtype=np.intp)
        for i, k in enumerate(ks):
            r = corrected_nd(tree, x, f, probes, FitSettings(p, window), orders, int(k))
            norm = r.weight_norm[:, :, None]
            est.append(r.values.reshape(P, -1))
            s = stochastic_error(sigma, norm, eps_f * norm * np.sqrt(k))
            stoch.append(s.reshape(P, -1))
            levels = lepskii_levels(np.array(est), np.array(stoch), kappa)
            resolved.append(_resolved(est[-1], stoch[-1]))
            if i and np.count_nonzero(levels < i) >= settled and resolved[-1]:
                break
        med = np.median(np.array(stoch).max(axis=2), axis=1)
        level = int(np.quantile(levels, quantile, method="lower"))
        if any(resolved):  # never stop where the noise still swamps the estimate
            level = max(level, resolved.index(True))
        ladders[p] = {"neighbours": ks[: len(med)].astype(np.float64), "error": med}
        err = (1 + kappa) * float(med[level])
        if best is None or err < best.expected_error:
            best = NeighbourChoice(int(ks[level]), p, err, ladders)
    if best is None:
        raise ValueError(
            f"too few particles for a noisy-data fit in {dim} dimensions: {n} "
            f"(degree {min(degrees)} needs {2 * basis_size(dim, min(degrees))})"
        )
    return best
