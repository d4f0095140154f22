"""Scheme 3 of the paper: the CSPM correction of the kernel sums, eqs. (14)-(17).

For a kernel ``K`` that estimates the ``k``-th derivative (``psi`` for
``k = 3``; ``delta'``, ``delta''`` or the derivatives of the cubic spline and
Gaussian for ``k = 1, 2``), the Taylor expansion of eq. (14) gives

.. math::
    f^{(k)}(x_i) = k!\\, \\frac{\\langle f^{(k)}(x_i) \\rangle
        - \\sum_{m<k} M_m f^{(m)}(x_i)/m!}{M_k},

eq. (15) for ``k = 3``, with the particle sums (16)-(17)

.. math::
    \\langle f^{(k)}(x_i)\\rangle = \\sum_j f_j K(x_i - x_j) \\Delta x_j,\\qquad
    M_m = \\sum_j (x_j - x_i)^m K(x_i - x_j) \\Delta x_j

over the particles in the kernel's support.  The numerator is evaluated in the
equivalent, better-conditioned form ``sum_j [f_j - T_{k-1}(x_j)] K_ij dx_j``,
with ``T_{k-1}`` the Taylor polynomial of degree ``k - 1`` about ``x_i``, in
scaled offsets ``(x_j - x_i)/h``.  The same function serves ``k = 1, 2`` (the
CSPM estimates of f' and f'' of Chen et al., 1999) and ``k = 3``.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace
from math import factorial

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from ..kernels import KERNELS, Kernel
from ..local.windows import (
    DEFAULT_BLOCK,
    chunks,
    interval_bounds,
    nearest_index,
    padded_windows,
)
from ..particles import GRID_RTOL, ParticleSet
from .base import Estimate, QueryFrame, SparseWeights
from .corrected import CorrectedScheme, estimate_noise, fit_corrected
from .parts import rebuild

FloatArray = NDArray[np.float64]

IntArray = NDArray[np.intp]

CSPM_H_IN_SPACINGS = 5.0
"""``h="auto"`` for CSPM: five mean spacings, the paper's ratio (its section 3
takes h = 0.1 with 51 particles, i.e. on [0, 1]; the paper states no domain)."""

MOMENT_RTOL = 1e-8
"""A query whose ``|M_k|`` falls below this fraction of ``sum_j |x_j - x_i|^k
|K_ij| dx_j`` has a degenerate discrete moment: the correction is undefined."""


def cspm_derivative(
    order: int,
    kernel: Kernel,
    h: float,
    x: FloatArray,
    f: FloatArray,
    volumes: FloatArray,
    queries: FloatArray,
    lower: list[FloatArray],
    block: int = DEFAULT_BLOCK,
) -> FloatArray:
    """CSPM estimate of ``f^(order)`` at ``queries``, eq. (15) generalised.

    Parameters
    ----------
    order : int
        Derivative order ``k`` (1, 2 or 3).
    kernel : Kernel
        A kernel estimating the ``k``-th derivative.
    h : float
        Its smoothing length; the sums run over ``|x_j - x_i| <= support * h``.
    x, f, volumes : ndarray (n,), (n, c), (n,)
        Sorted particles, samples and volumes ``dx_j``.
    queries : ndarray (Q,)
        Query positions.
    lower : list of ndarray (Q, c)
        ``f, f', ..., f^(k-1)`` at the queries.

    Returns
    -------
    ndarray (Q, c)

    Raises
    ------
    ValueError
        Where the discrete moment ``M_k`` of a query vanishes.
    """
    radius = kernel.support * h
    lo, hi = interval_bounds(x, queries - radius, queries + radius)
    out = np.empty((len(queries), f.shape[1]))
    width = max(int((hi - lo).max()) if len(lo) else 1, 1)
    # a chunk's (rows, width, columns) arrays stay within the block, columns included
    # (weights() passes the identity: as many columns as particles)
    columns = max(1, block // (width * (order + 2)))
    for part in chunks(len(queries), width * (order + 2 + min(f.shape[1], columns)), block):
        index, valid = padded_windows(lo[part], hi[part], len(x))
        q = queries[part]
        r = x[index] - q[:, None]
        kw = kernel(-r, h) * volumes[index] * valid  # K(x_i - x_j) dx_j
        u = r / h
        num = np.empty((len(q), f.shape[1]))
        for cols in chunks(f.shape[1], 1, columns):
            taylor = np.zeros(index.shape + (cols.stop - cols.start,))
            for m, fm in enumerate(lower):
                taylor += (fm[part, cols][:, None, :] * h**m / factorial(m)) * (u**m)[:, :, None]
            num[:, cols] = np.einsum("qj,qjc->qc", kw, f[index, cols] - taylor)
        moment = np.einsum("qj,qj->q", kw, u**order)
        scale = np.einsum("qj,qj->q", np.abs(kw), np.abs(u) ** order)
        bad = ~(np.abs(moment) > MOMENT_RTOL * scale)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"CSPM: the discrete moment M{order} vanishes at query x={q[i]!r} "
                f"({int(valid[i].sum())} particles within {radius:g}); use a larger h or "
                "scheme='corrected'"
            )
        out[part] = factorial(order) * num / (moment[:, None] * h**order)
    return out


@dataclass
class CSPMScheme:
    """A fitted CSPM scheme: eq. (15) with ``psi`` of support ``h``.

    ``local`` is the corrected fit that supplies f, f', f'' where they are not
    given: at off-particle queries, and for f' and f'' with
    ``derivative_kernel="corrected"``.  It is resolved at fit, never at evaluate.

    Parameters
    ----------
    particles : ParticleSet
        The fitted 1-D particles.
    h : float
        Support of ``psi``.
    derivative_kernel : str
        Source of f' and f'': ``"corrected"``, ``"delta"``, ``"cubic_spline"``
        or ``"gaussian"``.
    local : CorrectedScheme or None
        The corrected fit (``None`` if it could not be built).
    unavailable : str
        Why ``local`` is ``None``.
    degree : None
        No local degree.
    """

    particles: ParticleSet
    h: float
    derivative_kernel: str
    local: CorrectedScheme | None
    unavailable: str = ""
    degree: int | None = None
    frame: QueryFrame | None = field(default=None, repr=False)

    def noise_std(self) -> FloatArray:
        """Noise standard deviation per column (from the corrected fit's pilots).

        Returns
        -------
        ndarray (k,)
        """
        if self.local is not None:
            return self.local.noise_std()
        return estimate_noise(self.particles, "triweight")

    def evaluate(self, queries: FloatArray, orders: IntArray, need_norm: bool) -> Estimate:
        """f''' at ``queries`` by eq. (15), with f, f', f'' from :meth:`_lower`.

        Parameters
        ----------
        queries : ndarray (Q, d)
            Query positions.
        orders : ndarray (T, d) of int
            Derivative multi-indices.
        need_norm : bool
            Also return the weight norms.

        Returns
        -------
        Estimate

        Raises
        ------
        ValueError
            For orders other than f''', ``need_norm``, a vanishing discrete
            moment, or off-particle queries without a corrected fit.
        """
        if orders.shape != (1, 1) or int(orders[0, 0]) != 3:
            raise ValueError("scheme='cspm' estimates f''' only; use scheme='corrected'")
        if need_norm:
            raise ValueError(
                "return_std is not available for scheme='cspm' (its estimated f' and f'' "
                "make the weights data-dependent)"
            )
        p, q = self.particles, queries[:, 0]
        f0, df, d2f = self._lower(q)
        out = cspm_derivative(3, KERNELS["psi"], self.h, p.x1, p.f, p.volumes, q, [f0, df, d2f])
        return Estimate(out[:, None, :], None)

    def _lower(self, q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        p = self.particles
        x = p.x1
        j = nearest_index(x, q)
        tol = GRID_RTOL * p.mean_spacing + 4 * np.finfo(float).eps * np.abs(q)
        on_particle = np.abs(x[j] - q) <= tol
        need_local = not on_particle.all() or (
            self.derivative_kernel == "corrected" and (p.df is None or p.d2f is None)
        )
        local = None
        if need_local:
            if self.local is None:
                raise ValueError(
                    "scheme='cspm' needs the corrected fit for f, f', f'' at queries that "
                    f"are not particles, and it cannot be built: {self.unavailable}"
                )
            orders = np.array([[0], [1], [2]], dtype=np.intp)
            local = self.local.evaluate(q[:, None], orders, need_norm=False).values

        def at_query(values: FloatArray | None, order: int) -> FloatArray | None:
            if values is None:
                return None
            out = values[j].copy()
            if not on_particle.all():
                assert local is not None
                out[~on_particle] = local[~on_particle, order, :]
            return out

        f0 = at_query(p.f, 0)
        assert f0 is not None
        df, d2f = at_query(p.df, 1), at_query(p.d2f, 2)
        if df is None or d2f is None:
            if self.derivative_kernel == "corrected":
                assert local is not None
                df = local[:, 1, :] if df is None else df
                d2f = local[:, 2, :] if d2f is None else d2f
            else:
                k1, k2, hd = derivative_kernels(self.derivative_kernel, self.h)
                if df is None:
                    df = cspm_derivative(1, k1, hd, x, p.f, p.volumes, q, [f0])
                if d2f is None:
                    d2f = cspm_derivative(2, k2, hd, x, p.f, p.volumes, q, [f0, df])
        return f0, df, d2f

    def weights(self, queries: FloatArray, order: IntArray) -> SparseWeights:
        """``W`` from unit vectors: CSPM is linear in f, but its weights chain local fits.

        ``O(n^2)`` work and memory: fine for the transformer's spectra, not for
        long series.

        Parameters
        ----------
        queries : ndarray (Q, d)
            Query positions.
        order : ndarray (d,) of int
            The one multi-index.

        Returns
        -------
        SparseWeights

        Raises
        ------
        ValueError
            With supplied ``df``/``d2f`` (the map is then not linear in f).
        """
        p = self.particles
        if p.df is not None or p.d2f is not None:
            raise ValueError("weights of scheme='cspm' with supplied df/d2f are not linear in f")
        unit = copy.copy(p)  # the same positions (and cached grid, volumes, tree)
        unit.f = np.eye(p.n)
        local = None
        if self.local is not None:  # every part of the f', f'' fit reads the unit samples
            local = rebuild(self.local, lambda fit, q: replace(fit, particles=q, noise=None), unit)
            local = replace(local, noise=None)
        est = replace(self, particles=unit, local=local).evaluate(queries, order[None, :], False)
        W = sparse.csr_array(est.values[:, 0, :])
        W.eliminate_zeros()
        return SparseWeights((W,))


def derivative_kernels(name: str, h: float) -> tuple[Kernel, Kernel, float]:
    """The paper's f' and f'' kernels for CSPM: ``delta'``/``delta''`` with length ``h``, or
    the cubic spline's or Gaussian's derivatives with length ``h/2`` (support ``[-h, h]``).

    Parameters
    ----------
    name : str
        ``"delta"``, ``"cubic_spline"`` or ``"gaussian"``.
    h : float
        Support of ``psi``.

    Returns
    -------
    kernel_1, kernel_2 : Kernel
        The f' and f'' kernels.
    length : float
        Their smoothing length.
    """
    if name == "delta":
        return KERNELS["delta1"], KERNELS["delta2"], h
    return KERNELS[f"{name}_d1"], KERNELS[f"{name}_d2"], h / 2.0


def fit_cspm(
    particles: ParticleSet,
    h: float | str,
    derivative_kernel: str = "corrected",
    degree: int | str = "auto",
    window: str = "triweight",
    rtol: float = 1e-8,
    n_jobs: int = 1,
) -> CSPMScheme:
    """CSPM on 1-D ``particles``; ``h="auto"`` is five mean spacings (the paper's ratio).

    The corrected fit for f, f', f'' at off-particle queries (and for f', f''
    with ``derivative_kernel="corrected"`` when not supplied) is resolved here.

    Parameters
    ----------
    particles : ParticleSet
        The fitted 1-D particles.
    h : float or "auto"
        Support of ``psi``; ``"auto"`` is :data:`CSPM_H_IN_SPACINGS` mean spacings.
    derivative_kernel : str
        Source of f' and f'' (see :class:`CSPMScheme`).
    degree, window, rtol, n_jobs
        Settings of the corrected fit (:func:`~sph3learn.schemes.corrected.fit_corrected`).

    Returns
    -------
    CSPMScheme

    Raises
    ------
    ValueError
        For N-D particles, fewer than 2 particles, or a corrected fit that is
        needed and cannot be built.
    """
    p = particles
    if p.dim != 1:
        raise ValueError(f"scheme='cspm' is 1-D only; {p.dim}-D particles need scheme='corrected'")
    if p.n < 2:
        raise ValueError(f"too few particles: scheme='cspm' needs at least 2, got {p.n}")
    needs_fit = derivative_kernel == "corrected" and (p.df is None or p.d2f is None)
    local, why = None, ""
    if needs_fit:
        local = fit_corrected(p, "auto", degree, window, rtol, n_jobs)
    else:  # only off-particle queries will need it: an error waits for them
        try:
            local = fit_corrected(p, "auto", "auto", window, rtol, n_jobs)
        except ValueError as exc:
            why = str(exc)
    h_used = CSPM_H_IN_SPACINGS * p.mean_spacing if h == "auto" else float(h)
    return CSPMScheme(p, float(h_used), derivative_kernel, local, unavailable=why)
