"""``ThirdDerivativeEstimator``: a thin scikit-learn face over the numerical core.

The estimator validates input, resolves ``h="auto"`` and ``degree="auto"`` into
``h_`` and ``degree_``, holds the fitted :class:`~sph3learn.particles.ParticleSet`
and dispatches ``predict`` to the scheme functions.  All numerics live in
:mod:`sph3learn.schemes` and :mod:`sph3learn.bandwidth`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils.validation import check_is_fitted, validate_data

from . import _validation as V
from ._nd import NDMixin
from .kernels import KERNELS, WINDOWS
from .local.anchored1d import AnchoredEstimate, anchored_1d
from .local.neighbourhoods import nearest_index
from .local.window1d import TAPER, exact_data_neighbours
from .parallel import map_queries, resolve_n_jobs
from .particles import GRID_RTOL, ParticleSet, grid_deviation
from .schemes import cspm as cspm_mod
from .schemes import gridded
from .selection.exact import DEGREES, BandwidthChoice, select_bandwidth
from .selection.lepskii import NOISY_DEGREES, select_bandwidth_lepskii
from .selection.noise import noise_std

FloatArray = NDArray[np.float64]

DERIVATIVE_KERNELS = ("cubic_spline", "gaussian", "delta", "corrected")
BOUNDARIES = ("raise", "corrected")
CSPM_H_IN_SPACINGS = 5.0
"""``h="auto"`` for CSPM: five mean spacings, the paper's ratio (h = 0.1 for 51
particles on [0, 1])."""


class ThirdDerivativeEstimator(NDMixin, RegressorMixin, BaseEstimator):
    """Estimate f''' from samples ``(x_j, f_j)`` with SPH kernels.

    Parameters
    ----------
    scheme : {"corrected", "trapezoid", "simpson", "cspm"}, default="corrected"
        ``"trapezoid"`` and ``"simpson"`` are the paper's eqs. (12) and (13)
        (the stencil nodes must be fitted particles); ``"cspm"`` is eq. (15);
        ``"corrected"`` enforces the paper's moment conditions discretely
        (exact for polynomials of degree ``degree``, accurate at the ends).
    h : float or "auto", default="auto"
        Smoothing length.  For the paper's schemes it is the kernel support
        radius (``psi`` lives on ``[-h, h]``); ``"auto"`` is ``2 dx``
        (trapezoid), ``4 dx`` (Simpson) on a uniform grid and five mean
        spacings for CSPM.  For ``"corrected"`` it is the window half-width,
        and ``"auto"`` balances truncation and rounding, see
        :func:`sph3learn.bandwidth.select_bandwidth`, or on noisy data truncation
        and noise, see :func:`sph3learn.bandwidth_noisy.select_bandwidth_lepskii`.
        In N-D (``X`` with ``d > 1`` columns) a float ``h`` is a ball radius:
        every particle within ``h`` of the query, weighted ``W(r / 1.5h)``;
        ``"auto"`` takes the ``K`` nearest particles instead (``neighbours_``),
        with ``K`` from the degree on exact data and from Lepskii's method on
        noisy data (:func:`sph3learn.bandwidth_nd.select_neighbours_lepskii`),
        and ``h_`` reports the median distance to the ``K``-th neighbour.
    degree : int or "auto", default="auto"
        Local polynomial degree of the corrected scheme (3 to 15).
    window : str, default="triweight"
        Window weight of the corrected scheme's local fit.
    boundary : {"raise", "corrected"}, default="raise"
        For the gridded schemes: where a stencil runs off the data, raise, or
        fall back to the corrected scheme at those queries.
    derivative_kernel : {"corrected", "cubic_spline", "gaussian", "delta"}, default="corrected"
        How CSPM gets f' and f'' where they are not supplied to ``fit``: from
        the corrected scheme's local fit (default), or by the paper's route,
        CSPM with the cubic spline's or Gaussian's first and second derivatives
        (smoothing length ``h/2``, so the support is ``[-h, h]``) or with
        ``delta'`` and ``delta''`` (length ``h``).  Measured on 51 i.i.d.
        particles, exp(x), h = 0.1: MAE 0.047 with exact or ``"corrected"``
        f', f''; 12, 29 and 127 with the cubic-spline, Gaussian and delta
        estimates, whose f'' errors (about 0.2) eq. (15) amplifies by
        ``3 M2 / M3``.

    rtol : float, default=1e-8
        Accuracy goal of ``h="auto"`` on exact data, relative to the typical
        ``|f'''|``: the lowest (cheapest) degree whose estimated error is within
        ``max(2 x best, rtol x typical)`` is used.  ``0`` always takes the most
        accurate setting, however costly.
    derivative : tuple of int or None, default=None
        In N-D, the third partial returned by ``predict``: a multi-index such as
        ``(2, 1)`` for ``d3f / dx0^2 dx1``; ``None`` is ``(3, 0, ...)``.  In 1-D
        only ``None`` or ``(3,)``.  All partials at once: ``predict_partials``.
    n_jobs : int or None, default=None
        Threads for predictions of the corrected scheme, read as scikit-learn
        reads it (``None``: 1 unless in a ``joblib.parallel_backend`` context;
        ``-1``: all cores).  Queries are split into contiguous chunks of at
        least 20 000 (:mod:`sph3learn.parallel`); the result is identical to
        the serial one to rounding.  Measured here: 1e6 1-D queries 0.51 s -> 0.27 s, 1e5
        2-D queries 5.7 s -> 3.2 s on 2 cores.

    Attributes
    ----------
    particles_ : ParticleSet
        Sorted, duplicate-merged particles.
    h_ : float
        Smoothing length used.
    degree_ : int or None
        Degree used by the corrected scheme (``None`` for the others).
    bandwidth_ : BandwidthChoice or None
        Diagnostics of the automatic choice.
    neighbours_ : int or None
        N-D with ``h="auto"``: the number ``K`` of nearest particles per fit.
    n_features_in_ : int
        Number of input features ``d``.

    Examples
    --------
    >>> import numpy as np
    >>> from sph3learn import ThirdDerivativeEstimator
    >>> x = np.linspace(0.0, 1.0, 101)
    >>> est = ThirdDerivativeEstimator().fit(x, x**3)
    >>> np.round(est.predict([0.0, 0.5, 1.0]), 6)
    array([6., 6., 6.])
    """

    def __init__(
        self,
        scheme: str = "corrected",
        h: float | str = "auto",
        degree: int | str = "auto",
        window: str = "triweight",
        boundary: str = "raise",
        derivative_kernel: str = "corrected",
        nan_policy: str = "raise",
        rtol: float = 1e-8,
        derivative: tuple[int, ...] | None = None,
        n_jobs: int | None = None,
    ) -> None:
        self.scheme = scheme
        self.h = h
        self.degree = degree
        self.window = window
        self.boundary = boundary
        self.derivative_kernel = derivative_kernel
        self.nan_policy = nan_policy
        self.rtol = rtol
        self.derivative = derivative
        self.n_jobs = n_jobs

    # ------------------------------------------------------------------ fit
    def fit(self, X: Any, y: Any, df: Any = None, d2f: Any = None) -> ThirdDerivativeEstimator:
        """Store the particles and resolve the smoothing length.

        Parameters
        ----------
        X : array-like of shape (n,) or (n, 1)
            Particle positions.
        y : array-like of shape (n,) or (n, k)
            Samples of f (``k`` signals at once are allowed).
        df, d2f : array-like like ``y``, optional
            f' and f'' at the particles, used as given by ``scheme="cspm"``.

        Returns
        -------
        self
        """
        scheme = V.check_choice(self.scheme, "scheme", V.SCHEMES)
        h = V.check_smoothing_length(self.h)
        degree = V.check_degree(self.degree)
        V.check_choice(self.window, "window", tuple(WINDOWS))
        V.check_choice(self.boundary, "boundary", BOUNDARIES)
        V.check_choice(self.derivative_kernel, "derivative_kernel", DERIVATIVE_KERNELS)
        resolve_n_jobs(self.n_jobs)  # a bad n_jobs is refused at fit, not at predict
        x = V.check_points(X, "X")
        if len(x) == 1:
            raise ValueError("too few particles: n_samples=1; a third derivative needs several")
        validate_data(self, X, reset=True, skip_check_array=True)
        self.n_features_in_ = x.shape[1]
        V.check_choice(self.nan_policy, "nan_policy", V.NAN_POLICIES)
        x, y, df, d2f = V.apply_nan_policy(x, y, df, d2f, self.nan_policy)
        values = V.check_values(y, len(x), "y")
        extras = [
            None if v is None else V.check_values(v, len(x), name)
            for v, name in ((df, "df"), (d2f, "d2f"))
        ]
        for v, name in zip(extras, ("df", "d2f")):
            if v is not None and v.shape != values.shape:
                raise ValueError(f"{name} must have the shape of y, {values.shape}, got {v.shape}")
        if x.shape[1] > 1:
            if df is not None or d2f is not None:
                raise ValueError("df and d2f (for scheme='cspm') are 1-D only")
            self._fit_nd(x, values, degree, h)
            return self
        if self.derivative is not None and tuple(np.ravel(self.derivative)) != (3,):
            raise ValueError(f"derivative={self.derivative!r}: 1-D data have only d3/dx3, (3,)")
        self._single_output = values.ndim == 1
        cols = lambda v: None if v is None else v.reshape(len(x), -1)  # noqa: E731
        self.particles_ = ParticleSet(x, cols(values), cols(extras[0]), cols(extras[1]))
        p = self.particles_
        self.degree_ = None
        self.bandwidth_ = None
        self._noise = None
        for stale in ("_corrected_h", "_corrected_degree", "_corrected_choice"):
            self.__dict__.pop(stale, None)
        if scheme == "corrected" or (scheme in gridded.STENCILS and self.boundary == "corrected"):
            self._fit_corrected(h if scheme == "corrected" else "auto", degree)
            if scheme == "corrected":
                self.h_, self.degree_ = self._corrected_h, self._corrected_degree
                self.bandwidth_ = self._corrected_choice
                return self
        if p.n < 2:
            raise ValueError(f"too few particles: scheme={scheme!r} needs at least 2, got {p.n}")
        if scheme in gridded.STENCILS:
            if h == "auto":
                if p.grid is None:
                    raise ValueError(
                        f"h='auto' for scheme={scheme!r} needs particles on a uniform grid "
                        "(it is 2 dx or 4 dx, as in the paper); pass h explicitly or use "
                        "scheme='corrected'"
                    )
                h = gridded.DEFAULT_H_IN_STEPS[scheme] * p.grid.step
            self.h_ = float(h)
        else:  # cspm
            if self.derivative_kernel == "corrected" and (p.df is None or p.d2f is None):
                self._fit_corrected("auto", degree)
            self.h_ = float(CSPM_H_IN_SPACINGS * p.mean_spacing if h == "auto" else h)
        return self

    def _fit_corrected(self, h: float | str, degree: int | str) -> None:
        """Resolve the corrected scheme's (h, degree) into private state."""
        p = self.particles_
        if h == "auto":
            sigma = self._noise_array()
            if np.any(sigma > 0):
                degrees = NOISY_DEGREES if degree == "auto" else (int(degree),)
                choice = select_bandwidth_lepskii(p.x1, p.f, sigma, degrees, window=self.window)
            else:
                degrees = DEGREES if degree == "auto" else (int(degree),)
                try:
                    choice = select_bandwidth(
                        p.x1,
                        p.f,
                        degrees,
                        window=self.window,
                        fixed_degree=degree != "auto",
                        rtol=self.rtol,
                    )
                except ValueError:
                    if degree != "auto" or p.n < 4:
                        raise
                    # too few (or too clustered) particles to compare degrees:
                    # the lowest candidate degree that fits, on the widest window
                    fallback = (max(3, min(DEGREES[0], p.n - 1)),)
                    choice = select_bandwidth(
                        p.x1, p.f, fallback, window=self.window, fixed_degree=True
                    )
            h_used, degree_used = choice.h, choice.degree
        else:
            choice = None
            h_used, degree_used = float(h), 6 if degree == "auto" else int(degree)
        if p.n < degree_used + 1:
            raise ValueError(
                f"too few particles: a degree-{degree_used} corrected fit needs at least "
                f"{degree_used + 1} distinct x values, got {p.n}"
            )
        # the corrected fit's own setting; h_/degree_ report it only for scheme="corrected"
        self._corrected_h, self._corrected_degree = h_used, degree_used
        self._corrected_choice = choice

    def _noise_array(self) -> FloatArray:
        if self.particles_.dim > 1:
            return self._noise_nd()
        if getattr(self, "_noise", None) is None:
            p = self.particles_
            self._noise = noise_std(p.x1, p.f, window=self.window)
        return self._noise

    @property
    def noise_std_(self) -> float | FloatArray:
        """Estimated noise standard deviation of ``y`` (per column for several outputs).

        Residuals of wide local polynomial pilot fits, see
        :func:`sph3learn.noise.noise_std`; 0 for data exact to rounding.  It is
        computed in ``fit`` when ``h="auto"`` needs it, else on first use.
        """
        check_is_fitted(self, "particles_")
        sigma = self._noise_array()
        return float(sigma[0]) if self._single_output else sigma.copy()

    # -------------------------------------------------------------- predict
    def _queries(self, X: Any) -> FloatArray:
        check_is_fitted(self, "particles_")
        q = V.check_points(X, "X", n_features=1)
        V.check_in_range(q, self.particles_.lower, self.particles_.upper)
        return q[:, 0]

    def _shape(self, values: FloatArray) -> FloatArray:
        return values[:, 0] if self._single_output else values

    def predict(
        self, X: Any, return_std: bool = False
    ) -> FloatArray | tuple[FloatArray, FloatArray]:
        """Estimate f''' at the query points.

        Parameters
        ----------
        X : array-like of shape (n_queries,) or (n_queries, 1)
            Query positions inside the fitted data range.
        return_std : bool, default=False
            Also return the standard error of each estimate,
            ``noise_std_ * sqrt(sum_j w_j^2)`` from the estimate's linear
            weights ``w_j`` (the fixed stencils of the gridded schemes, the
            local weights of the corrected scheme).  It covers the noise
            variance only, not the bias (truncation) error.  Not available for
            CSPM, whose estimated f' and f'' make its weights data-dependent.

        Returns
        -------
        f3 : ndarray of shape (n_queries,) or (n_queries, k)
        std : ndarray like ``f3``, only with ``return_std=True``
        """
        check_is_fitted(self, "particles_")
        if self.particles_.dim > 1:
            return self._predict_nd(X, return_std)
        q = self._queries(X)
        if self.scheme == "cspm":
            if return_std:
                raise ValueError("return_std is not available for scheme='cspm'")
            return self._shape(self._cspm(q))
        if self.scheme == "corrected":
            est = self._corrected_fit(q, (3,), need_norm=return_std)
            values = est.values[:, 0, :]
            norm = None if est.weight_norm is None else est.weight_norm[:, 0]
        else:
            values, norm = self._gridded(q)
        if not return_std:
            return self._shape(values)
        assert norm is not None
        std = norm[:, None] * self._noise_array()[None, :]
        return self._shape(values), self._shape(std)

    def score(self, X: Any, y: Any) -> float:
        """R^2 of reconstructing ``y`` at ``X`` with the same local fit.

        ``RegressorMixin``'s R^2 of f''' against ``y`` is meaningless, so the
        score is that of the corrected scheme's order-0 estimate (the local
        polynomial of degree ``degree_`` and half-width ``h_``) against the
        held-out ``y``: ``GridSearchCV(ThirdDerivativeEstimator(), {"h": ...})``
        then picks the ``h`` that best predicts f at unseen points.  Its bias:
        reconstructing f favours a smaller ``h`` than is best for f''' (the
        variance of f''' grows like ``h^-7``, that of f like ``h^-1``), so read
        it as a lower bound for ``h``; ``h="auto"`` is tuned for f''' itself.
        Points of ``X`` outside the fitted range (the ends of a shuffled
        cross-validation fold) are left out of the score, never extrapolated.
        In N-D the fit is that of ``predict`` (``K`` nearest or radius ``h``) and
        "outside" means outside the fitted bounding box.
        """
        check_is_fitted(self, "particles_")
        p = self.particles_
        q = V.check_points(X, "X", n_features=p.dim)
        target = V.check_values(y, len(q), "y").reshape(len(q), -1)
        inside = np.all((q >= p.lower) & (q <= p.upper), axis=1)
        if not inside.any():
            raise ValueError("score: no point of X lies inside the fitted data range")
        q, target = q[inside], target[inside]
        if p.dim > 1:  # the same K-nearest (or radius) fit, order 0
            fitted = self._partials(q, np.zeros((1, p.dim), dtype=np.intp)).values[:, 0, :]
        else:
            setting = None if hasattr(self, "_corrected_h") else (self.h_, 6)
            fitted = self._corrected_fit(q[:, 0], (0,), setting=setting).values[:, 0, :]
        resid = float(np.sum((target - fitted) ** 2))
        total = float(np.sum((target - target.mean(axis=0)) ** 2))
        return 1.0 - resid / total if total > 0 else -resid

    def predict_derivatives(self, X: Any, orders: tuple[int, ...] = (0, 1, 2, 3)) -> FloatArray:
        """f and its derivatives from the corrected scheme's local fit.

        Returns an array of shape ``(n_queries, len(orders))`` (or
        ``(n_queries, len(orders), k)`` for ``k`` outputs) from one solve per
        query; ``orders`` may include any order up to ``degree_``.  In N-D each
        order is a multi-index, e.g. ``[(0, 0), (1, 0), (0, 1)]`` for f and
        its gradient.
        """
        check_is_fitted(self, "particles_")
        if self.particles_.dim > 1:
            q = self._queries_nd(X)
            alphas = np.array(orders, dtype=np.intp).reshape(len(orders), -1)
            if alphas.shape[1] != q.shape[1] or np.any(alphas < 0):
                raise ValueError(f"orders must be multi-indices of length {q.shape[1]} in N-D")
            if alphas.sum(axis=1).max() > self.degree_:
                raise ValueError(f"derivative order exceeds degree {self.degree_}")
            return self._out(self._partials(q, alphas).values)
        q = self._queries(X)
        if not hasattr(self, "_corrected_h"):
            raise ValueError("predict_derivatives needs scheme='corrected'")
        out = self._corrected(q, tuple(int(o) for o in orders))
        return out[:, :, 0] if self._single_output else out

    def _corrected_fit(
        self,
        q: FloatArray,
        orders: tuple[int, ...],
        need_norm: bool = True,
        setting: tuple[float, int] | None = None,
    ) -> AnchoredEstimate:
        """The corrected scheme at ``q``: anchored fits (:mod:`sph3learn.schemes.anchored1d`)."""
        p = self.particles_
        h, degree = setting or (self._corrected_h, self._corrected_degree)
        if max(orders) > degree:
            raise ValueError(f"derivative order {max(orders)} exceeds degree {degree}")
        cap = exact_data_neighbours(degree, p.n)
        typical = 2 * TAPER * h / p.mean_spacing
        if cap is not None and typical > cap and np.any(self._noise_array() > 0):
            cap = None  # noisy data are never thinned: every sample lowers the variance
        fit = (h, degree, orders, self.window, cap, p.counts, need_norm)
        return map_queries(lambda chunk: anchored_1d(p.x1, p.f, chunk, *fit), q, self._jobs())

    def _jobs(self) -> int:
        return resolve_n_jobs(self.n_jobs)

    def _corrected(self, q: FloatArray, orders: tuple[int, ...]) -> FloatArray:
        return self._corrected_fit(q, orders, need_norm=False).values

    def _gridded(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Stencil values and weight norms; stencils off the data per ``boundary``."""
        p = self.particles_
        grid = p.grid
        stencil_norm = float(
            np.sqrt(np.sum(np.array([c for _, c in gridded.STENCILS[self.scheme]]) ** 2))
        )
        norm = np.broadcast_to(stencil_norm / self.h_**3, (len(q),))  # constant: a view
        if grid is not None and len(q) > 1:
            fast = self._gridded_consecutive(q)
            if fast is not None:
                return fast, norm
        idx, found, coef = gridded.stencil_indices(p.x1, q, self.h_, self.scheme, grid)
        ok = found.all(axis=1)
        out = np.empty((len(q), p.f.shape[1]))
        out[ok] = np.einsum("s,qsk->qk", coef, p.f[idx[ok]])
        if not ok.all():
            if self.boundary != "corrected":
                i = int(np.flatnonzero(~ok)[0])
                offsets = np.array([o for o, _ in gridded.STENCILS[self.scheme]])
                raise ValueError(
                    gridded.missing_nodes_message(
                        self.scheme, i, float(q[i]), offsets[~found[i]], self.h_
                    )
                )
            est = self._corrected_fit(q[~ok], (3,))
            out[~ok] = est.values[:, 0, :]
            norm = norm.copy()
            norm[~ok] = est.weight_norm[:, 0]
        return out, norm

    def _gridded_consecutive(self, q: FloatArray) -> FloatArray | None:
        """Slicing fast path: queries are consecutive grid nodes, stencils inside."""
        grid = self.particles_.grid
        assert grid is not None
        plan = gridded.stencil_on_grid_slices(grid, self.h_, self.scheme)
        if plan is None:
            return None
        steps, coef = plan
        first = int(np.rint((q[0] - grid.start) / grid.step))
        tol = grid.tolerance(max(abs(q[0]), abs(q[-1]), abs(grid.start)))
        if not grid_deviation(q, grid.start, grid.step, first) <= tol:
            return None
        if first + steps.min() < 0 or first + len(q) - 1 + steps.max() > grid.size - 1:
            return None
        return gridded.apply_grid_stencil(self.particles_.f, first, len(q), steps, coef)

    def _cspm(self, q: FloatArray) -> FloatArray:
        p = self.particles_
        x = p.x1
        j = nearest_index(x, q)
        on_particle = np.abs(x[j] - q) <= GRID_RTOL * p.mean_spacing + 4 * np.finfo(
            float
        ).eps * np.abs(q)
        need_fit = not on_particle.all()
        local = None
        if need_fit or self.derivative_kernel == "corrected" and (p.df is None or p.d2f is None):
            if not hasattr(self, "_corrected_h"):
                self._fit_corrected("auto", "auto")
            local = self._corrected(q, (0, 1, 2))

        def at_query(values: FloatArray | None, order: int) -> FloatArray | None:
            if values is None:
                return None
            out = values[j].copy()
            if need_fit:
                assert local is not None
                out[~on_particle] = local[~on_particle, order, :]
            return out

        f0 = at_query(p.f, 0)
        df, d2f = at_query(p.df, 1), at_query(p.d2f, 2)
        if df is None or d2f is None:
            if self.derivative_kernel == "corrected":
                assert local is not None
                df = local[:, 1, :] if df is None else df
                d2f = local[:, 2, :] if d2f is None else d2f
            else:
                k1, k2, hd = self._derivative_kernels()
                if df is None:
                    df = cspm_mod.cspm_derivative(1, k1, hd, x, p.f, p.volumes, q, [f0])
                if d2f is None:
                    d2f = cspm_mod.cspm_derivative(2, k2, hd, x, p.f, p.volumes, q, [f0, df])
        return cspm_mod.cspm_derivative(
            3, KERNELS["psi"], self.h_, x, p.f, p.volumes, q, [f0, df, d2f]
        )

    def _derivative_kernels(self) -> tuple[Any, Any, float]:
        name = self.derivative_kernel
        if name == "delta":
            return KERNELS["delta1"], KERNELS["delta2"], self.h_
        return KERNELS[f"{name}_d1"], KERNELS[f"{name}_d2"], self.h_ / 2.0

    def __sklearn_tags__(self):  # type: ignore[no-untyped-def]
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        tags.regressor_tags.poor_score = True
        return tags


__all__ = ["ThirdDerivativeEstimator", "BandwidthChoice"]
