"""Fan & Gijbels' plug-in bandwidth for a local polynomial f''' estimate.

For a degree-``p`` local fit estimating ``m^(nu)`` with kernel ``K`` the
asymptotically optimal global bandwidth is (Fan & Gijbels 1996, eq. 3.20 and
section 4.2)

.. math::
    h_{opt} = C_{\\nu,p}(K) \\left[\\frac{\\sigma^2 \\int f_X^{-1}}
    {\\int (m^{(p+1)})^2}\\right]^{1/(2p+3)} n^{-1/(2p+3)},

with the equivalent-kernel constant :func:`plugin_constant`.  Measured against
the best fixed ``(h, degree)`` in hindsight on the noisy-data study, this
plug-in (:func:`select_bandwidth_plugin`) lands further from the optimum than
the Lepskii rule the estimator uses, because its pilot ``m^(p+1)`` is itself a
high derivative of noisy data; it is kept as a documented, tested alternative
(``ThirdDerivativeEstimator(bandwidth="plugin")``) and as a cross-check.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sph3learn.local.estimate import FitSettings
from sph3learn.local.window1d import corrected_1d, min_particles
from sph3learn.selection.exact import select_bandwidth
from sph3learn.selection.ladder import (
    N_PROBES,
    BandwidthChoice,
    h_ladder,
    probe_indices,
)
from sph3learn.selection.lepskii import NOISY_DEGREES

FloatArray = NDArray[np.float64]


def equivalent_kernel(degree: int, nu: int, window: str = "triweight", nodes: int = 400):
    """Fan & Gijbels' equivalent kernel ``K*_nu`` of a degree-``p`` local fit.

    ``K*_nu(t) = e_nu^T S^{-1} (1, t, ..., t^p)^T K(t)`` with ``S_ij = int t^(i+j) K``,
    for the corrected scheme's window ``K(t) = W(|t| / TAPER)`` on ``[-1, 1]``.
    Returns ``(t, K*_nu(t), quadrature weights)`` on Gauss-Legendre nodes.
    """
    from sph3learn.kernels import window_weight
    from sph3learn.local.window1d import TAPER

    t, q = np.polynomial.legendre.leggauss(nodes)
    K = window_weight(np.abs(t) / TAPER, window)
    powers = t[None, :] ** np.arange(degree + 1)[:, None]
    S = (powers * (K * q)[None, :]) @ powers.T
    row = np.linalg.solve(S, np.eye(degree + 1)[nu])
    return t, (row @ powers) * K, q


def plugin_constant(degree: int, nu: int = 3, window: str = "triweight") -> float:
    """``C_{nu,p}(K)`` of Fan & Gijbels (1996), eq. (3.20).

    .. math::
        C_{\\nu,p}(K) = \\left[\\frac{((p+1)!)^2 (2\\nu+1) \\int K_\\nu^{*2}}
        {2 (p+1-\\nu) \\left(\\int t^{p+1} K^*_\\nu\\right)^2}\\right]^{1/(2p+3)}
    """
    from math import factorial

    t, k_star, q = equivalent_kernel(degree, nu, window)
    l2 = float(np.sum(q * k_star**2))
    moment = float(np.sum(q * t ** (degree + 1) * k_star))
    value = factorial(degree + 1) ** 2 * (2 * nu + 1) * l2 / (2 * (degree + 1 - nu) * moment**2)
    return float(value ** (1.0 / (2 * degree + 3)))


def bias_constant(degree: int, nu: int = 3, window: str = "triweight") -> float:
    """``nu! / (p+1)! * int t^(p+1) K*_nu``: leading bias per ``m^(p+1) h^(p+1-nu)``."""
    from math import factorial

    t, k_star, q = equivalent_kernel(degree, nu, window)
    return factorial(nu) / factorial(degree + 1) * float(np.sum(q * t ** (degree + 1) * k_star))


def plugin_bandwidth(
    degree: int,
    sigma: float,
    inv_density_integral: float,
    curvature: float,
    n: int,
    nu: int = 3,
    window: str = "triweight",
) -> float:
    """The asymptotically optimal global ``h`` (Fan & Gijbels 1996, eq. 3.20, w0 = 1).

    .. math::
        h = C_{\\nu,p}(K) \\left[\\frac{\\sigma^2 \\int f_X^{-1}}
        {\\int (m^{(p+1)})^2}\\right]^{1/(2p+3)} n^{-1/(2p+3)}

    Parameters
    ----------
    sigma : float
        Noise standard deviation.
    inv_density_integral : float
        ``int 1/f_X(x) dx`` over the data range (``(b-a)^2`` for a uniform design).
    curvature : float
        ``int (m^(p+1)(x))^2 dx``.
    """
    ratio = sigma**2 * inv_density_integral / max(curvature, np.finfo(float).tiny)
    return plugin_constant(degree, nu, window) * (ratio / n) ** (1.0 / (2 * degree + 3))


def _rule_of_thumb_curvature(x: FloatArray, f: FloatArray, order: int) -> FloatArray:
    """``int (m^(order))^2`` from a global Legendre fit of degree ``order + 2`` (per column)."""
    from numpy.polynomial import legendre as L

    a, b = float(x[0]), float(x[-1])
    u = (2 * x - a - b) / (b - a)
    deg = min(order + 2, len(x) - 1)
    coef = L.legfit(u, f, deg)
    d = L.legder(coef, order) * (2.0 / (b - a)) ** order
    t, q = np.polynomial.legendre.leggauss(64)
    vals = np.asarray(L.legval(t, d)).reshape(-1, 64).T  # (64, k)
    return np.sum(q[:, None] * vals**2, axis=0) * ((b - a) / 2)


def select_bandwidth_plugin(
    x: FloatArray,
    f: FloatArray,
    sigma: FloatArray,
    degrees: tuple[int, ...] = NOISY_DEGREES,
    window: str = "triweight",
    n_probes: int = N_PROBES,
) -> BandwidthChoice:
    """Plug-in ``(h, degree)`` for noisy data (Fan & Gijbels 1996, section 4.2).

    For each candidate degree ``p`` the asymptotic MSE of the f''' estimate,

    .. math::
        \\mathrm{AMSE}(h) = \\Big(B_{3,p}\\, m^{(p+1)}(x)\\, h^{p-2}\\Big)^2
            + \\sigma^2 \\sum_j w_j^2 + r(h)^2,
        \\qquad B_{3,p} = \\frac{3!}{(p+1)!} \\int t^{p+1} K^*_3(t)\\,dt,

    is averaged over the probes and minimised over the ``h`` ladder.  The
    variance uses the actual weights (so the design density and the ends are
    exact), ``r(h)`` is the rounding floor, and ``m^(p+1)`` is a pilot estimate
    by a degree ``p + 2`` corrected fit whose own width is the plug-in
    :func:`plugin_bandwidth` for ``nu = p + 1`` with a rule-of-thumb curvature
    from a global polynomial.  The degree with the smallest minimal AMSE wins.
    """
    probes = x[probe_indices(len(x), n_probes)]
    n = len(x)
    vol = np.diff(np.concatenate(([x[0]], 0.5 * (x[1:] + x[:-1]), [x[-1]])))
    inv_density = float(n * np.sum(vol**2))
    span = float(x[-1] - x[0])
    best: BandwidthChoice | None = None
    ladders: dict[int, dict[str, FloatArray]] = {}
    sig = np.broadcast_to(sigma, (f.shape[1],))
    for p in degrees:
        q = p + 2
        if n < 2 * min_particles(q) + 2:
            continue
        curv = _rule_of_thumb_curvature(x, f, q + 1)
        h_pilot = min(
            0.5 * span,
            max(
                plugin_bandwidth(q, float(s), inv_density, float(c), n, nu=p + 1, window=window)
                for s, c in zip(sig, curv)
            ),
        )
        h_pilot = max(h_pilot, (min_particles(q) + 2) * span / max(n - 1, 1))
        pilot = corrected_1d(x, f, probes, h_pilot, FitSettings(q, window), (p + 1,))
        m_p1 = pilot.values[:, 0, :]  # (P, k)
        bias_c = bias_constant(p, 3, window)
        hs = h_ladder(x, p, ratio=1.15)
        amse = np.full(len(hs), np.inf)
        for i, h in enumerate(hs):
            try:
                r = corrected_1d(x, f, probes, h, FitSettings(p, window))
            except ValueError:
                continue
            if np.any(r.h > h * (1 + 1e-12)):
                continue
            bias = bias_c * m_p1 * h ** (p - 2)
            var = (sig[None, :] * r.weight_norm[:, 0, None]) ** 2 + r.rounding[:, 0, :] ** 2
            amse[i] = float(np.max(np.mean(bias**2 + var, axis=0)))
        ladders[p] = {"h": hs, "error": np.sqrt(amse)}
        k = int(np.argmin(amse))
        if np.isfinite(amse[k]) and (best is None or np.sqrt(amse[k]) < best.expected_error):
            best = BandwidthChoice(float(hs[k]), p, float(np.sqrt(amse[k])))
    if best is None:
        return select_bandwidth(x, f, noise_std=sigma, window=window)
    return BandwidthChoice(best.h, best.degree, best.expected_error, ladders)
