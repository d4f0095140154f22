"""``ThirdDerivativeEstimator``: the scikit-learn face of the one fitted model.

The estimator holds one piece of fitted state, ``model_`` (a
:class:`~sph3learn.schemes.model.Model` from
:func:`~sph3learn.schemes.model.fit_model`, the only way any face obtains one),
built aside in ``fit`` and swapped in with one assignment: a failed refit leaves
the previous model intact, and threads that predict during a refit see the old
model or the new one, never a mixture.  Every reported attribute (``scheme_``,
``h_``, ``degree_``, ``bandwidth_``, ...) is read from ``model_``.  There is no
numerics here and no fitting in ``predict``.
"""

from __future__ import annotations

import warnings
from math import factorial
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils.validation import check_is_fitted, validate_data

from . import _validation as V
from ._params import check_params
from .exceptions import Sph3learnWarning
from .local.basis import multi_indices
from .local.gaps import queries_in_gaps, wide_gaps
from .local.knn import third_order_indices
from .model_selection import search_error_score
from .parallel import resolve_n_jobs, single_blas_thread
from .particles import ParticleSet
from .schemes import Model, Scheme, fit_model
from .selection.exact import BandwidthChoice

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


class ThirdDerivativeEstimator(RegressorMixin, BaseEstimator):
    """Estimate f''' from samples ``(x_j, f_j)`` with SPH kernels.

    Parameters
    ----------
    scheme : {"corrected", "trapezoid", "simpson", "cspm"}, default="corrected"
        ``"trapezoid"`` and ``"simpson"`` are the paper's eqs. (12) and (13)
        (the stencil nodes must be fitted particles); ``"cspm"`` is eq. (15);
        ``"corrected"`` enforces the paper's moment conditions discretely
        (exact for polynomials of degree ``degree``, accurate at the ends).
    h : float, "auto" or Plan, default="auto"
        Smoothing length, or (1-D, ``"corrected"``) the ``plan_`` of an earlier
        ``h="auto"`` fit, to fit another series on the same x span the same way.
        For the paper's schemes it is the kernel support radius (``psi`` lives
        on ``[-h, h]``); ``"auto"`` is ``2 dx`` (trapezoid), ``4 dx`` (Simpson)
        on a uniform grid and five mean spacings for CSPM.  For ``"corrected"``
        it is the window half-width, and ``"auto"`` balances truncation and rounding, see
        :func:`sph3learn.selection.exact.select_bandwidth`, or on noisy data truncation
        and noise, see :func:`sph3learn.selection.lepskii.select_bandwidth_lepskii`.
        In N-D (``X`` with ``d > 1`` columns) a float ``h`` is a ball radius:
        every particle within ``h`` of the query, weighted ``W(r / 1.5h)``;
        ``"auto"`` takes the ``K`` nearest particles instead (``neighbours_``),
        with ``K`` from the degree on exact data and from Lepskii's method on
        noisy data (:func:`sph3learn.selection.lepskii_nd.select_neighbours_lepskii`),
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
        ``delta'`` and ``delta''`` (length ``h``).
        f', f''; far larger with the cubic-spline, Gaussian and delta
        estimates, whose f'' errors eq. (15) amplifies by ``3 M2 / M3``
        (measurements in ``docs/measurements.md``).

    nan_policy : {"raise", "omit"}, default="raise"
        ``"raise"``: NaN in ``y`` (or ``df``, ``d2f``) is a ``ValueError``;
        ``"omit"``: those samples are left out of the fit.
    rtol : float, default=1e-8
        Accuracy goal of ``h="auto"`` on exact data, relative to the typical
        ``|f'''|``: the lowest (cheapest) degree whose estimated error is within
        ``max(2 x best, rtol x typical)`` is used.  ``0`` always takes the most
        accurate setting, however costly.
    adapt : {"local", "global"}, default="local"
        ``h="auto"`` on noisy 1-D data.  ``"local"``: Lepskii's rule at each of
        48 probes gives ``h(x)`` and a degree per probe, blended between them
        (``h_profile_``), separately for every column of ``y``
        (:mod:`sph3learn.selection.local`).  ``"global"``: one ``h`` and degree
        for all points and columns (the median probe's level,
        :func:`sph3learn.selection.lepskii.select_bandwidth_lepskii`).
    outliers : {"clip", "keep"}, default="clip"
        ``h="auto"`` on noisy 1-D data: residuals of a local pilot fit beyond
        3.5 robust standard deviations are clipped before the choice and the
        fit (:mod:`sph3learn.selection.robust`), with a warning when more moved
        than Gaussian noise explains; ``"keep"`` uses every sample as given.
    derivative : tuple of int or None, default=None
        In N-D, the third partial returned by ``predict``: a multi-index such as
        ``(2, 1)`` for ``d3f / dx0^2 dx1``; ``None`` is ``(3, 0, ...)``.  In 1-D
        only ``None`` or ``(3,)``.  All partials at once: ``predict_partials``.
    n_jobs : int or None, default=None
        Threads for predictions of the corrected scheme, read as scikit-learn
        reads it (``None``: 1 unless in a ``joblib.parallel_backend`` context;
        ``-1``: all cores).  Queries are split into contiguous chunks of at
        least 20 000 (:mod:`sph3learn.parallel`); the result is identical to
        the serial one to rounding.
    unit : str or None, default=None
        Time positions (``datetime64``, ``DatetimeIndex`` with or without a
        time zone, ``TimedeltaIndex``, ``PeriodIndex``) are elapsed time in
        this pandas timedelta unit (``"ms"``, ``"s"``, ``"min"``, ``"h"``,
        ``"D"``; ``None``: seconds), as :func:`sph3learn.third_derivative`
        reads them; ``h_`` and ``particles_`` are then in ``unit`` and f''' is
        per ``unit**3``.  ``h`` may then be a time span (``pandas.Timedelta``,
        ``datetime.timedelta`` or a string such as ``"300ms"``).  A ``unit``
        with numeric positions is a ``ValueError``.

    Attributes
    ----------
    model_ : Model
        The fitted model (:mod:`sph3learn.schemes.model`): the only fitted state.
    scheme_ : Scheme
        The fitted scheme object (:mod:`sph3learn.schemes`), ``model_.scheme``.
    report_ : dict
        Setting, noise, end zone, unit and warnings of the fit (``model_.report()``).
    particles_ : ParticleSet
        Sorted, duplicate-merged particles (a copy of the input).
    h_ : float
        Smoothing length used, after any widening of the automatic choice.
    degree_ : int or None
        Degree used by the corrected scheme (``None`` for the others).
    bandwidth_ : BandwidthChoice or NeighbourChoice or None
        Diagnostics of the automatic choice.
    neighbours_ : int or None
        N-D with ``h="auto"``: the number ``K`` of nearest particles per fit.
    n_features_in_ : int
        Number of input features ``d``.

    See Also
    --------
    sph3learn.third_derivative : the same estimate for pandas objects.
    sph3learn.ThirdDerivativeTransformer : f''' of many signals sampled at shared x.

    References
    ----------
    .. [1] Yaiche & Zaoui (2021), "New kernel function for the approximation of
       third order derivatives": the kernel ``psi`` (section 2.2.3, with the
       errata), schemes (12), (13) and (15)-(17).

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
        *,
        scheme: str = "corrected",
        h: float | str = "auto",
        degree: int | str = "auto",
        window: str = "triweight",
        boundary: str = "raise",
        derivative_kernel: str = "corrected",
        nan_policy: str = "raise",
        rtol: float = 1e-8,
        adapt: str = "local",
        outliers: str = "clip",
        derivative: tuple[int, ...] | None = None,
        n_jobs: int | None = None,
        unit: str | None = None,
    ) -> None:
        self.scheme = scheme
        self.h = h
        self.degree = degree
        self.window = window
        self.boundary = boundary
        self.derivative_kernel = derivative_kernel
        self.nan_policy = nan_policy
        self.rtol = rtol
        self.adapt = adapt
        self.outliers = outliers
        self.derivative = derivative
        self.n_jobs = n_jobs
        self.unit = unit

    # ------------------------------------------------------------------ fit
    @single_blas_thread
    def fit(self, X: Any, y: Any, df: Any = None, d2f: Any = None) -> ThirdDerivativeEstimator:
        """Store the particles and resolve the scheme's setting.

        Parameters
        ----------
        X : array-like of shape (n,) or (n, d)
            Particle positions.  One-dimensional datetimes (``datetime64``,
            ``DatetimeIndex``, time-zone aware ones in UTC, periods at their
            start) become time since the earliest sample, timedeltas their
            length, in ``unit`` (seconds by default), as
            :func:`sph3learn.third_derivative` reads them; f''' is then per
            ``unit**3``, ``particles_`` and ``h_`` are in ``unit``, and
            ``predict`` takes datetimes (converted with the same origin) or
            numbers in ``unit``.  A masked array with masked entries is refused.
        y : array-like of shape (n,) or (n, k)
            Samples of f (``k`` signals at once are allowed).  Masked entries
            of a masked array are missing samples: NaN, handled by ``nan_policy``.
        df, d2f : array-like like ``y``, optional
            f' and f'' at the particles, used as given by ``scheme="cspm"``
            (never re-estimated).

        Returns
        -------
        self
            Fitted; on an error the previous fitted state is left as it was.
        """
        params = check_params(self.get_params())
        model = fit_model(X, y, params, df, d2f, n_jobs=resolve_n_jobs(params["n_jobs"]))
        model.issue_warnings(stacklevel=3)  # the caller of fit (through single_blas_thread)
        validate_data(self, X, reset=True, skip_check_array=True)  # feature names
        self.n_features_in_ = model.particles.dim  # sklearn skips it for 1-D X
        self.model_ = model  # the one swap of fitted state
        return self

    # ------------------------------------------------------- fitted state
    def _model(self) -> Model:
        check_is_fitted(self, "model_")
        return self.model_

    @property
    def scheme_(self) -> Scheme:
        """The fitted scheme object (:mod:`sph3learn.schemes`), read from ``model_``."""
        return self._model().scheme

    @property
    def particles_(self) -> ParticleSet:
        """The fitted particles (sorted, duplicates merged)."""
        return self._model().particles

    @property
    def h_(self) -> float | FloatArray:
        """Smoothing length used (see the ``h`` parameter for its meaning per scheme).

        With ``h="auto"`` on noisy 1-D data ``h`` varies along x (``h_profile_``):
        ``h_`` is then its typical (median) value, one per column (an array)
        when the columns chose differently.  A user's ``h`` too small for a
        solvable fit is widened where needed (with a warning); ``h_`` then
        reports the median reach the probe fits used, not the ``h`` given.
        """
        return self._model().h_used()

    @property
    def end_zone_(self) -> tuple[float, float] | None:
        """1-D noisy data with ``h="auto"``: ``(left, right)``, outside which estimates
        carry over 10x the interior's variance (``predict`` warns once when queried
        there); ``None`` otherwise.  Drop the ends with
        ``keep = (x >= left) & (x <= right)``."""
        return self._model().end_zone()

    @property
    def degree_(self) -> int | NDArray[np.int64] | None:
        """Local polynomial degree of the corrected scheme (per column when the columns
        chose differently); ``None`` for the others."""
        return self._model().scheme.degree

    @property
    def h_profile_(self) -> tuple[FloatArray, FloatArray] | None:
        """``h(x)`` of ``h="auto"`` on noisy 1-D data: ``(knots (P,), h (P,) or (P, k))``.

        ``h`` is log-linear between the knots and constant beyond them
        (:class:`sph3learn.local.profile.HProfile`); ``None`` for one constant ``h``.
        """
        return self._model().h_profile()

    @property
    def bandwidth_(self) -> Any:
        """Diagnostics of the automatic choice (``None`` for a fixed setting).

        On exact data ``expected_error`` is the measured disagreement with the
        bias-corrected fit of degree ``degree_ + 2`` (90% quantile over 48
        particles, :func:`sph3learn.schemes.diagnostics.exact_error`), not the
        selection's score.

        A :class:`~sph3learn.selection.ladder.BandwidthChoice` (with ``profile``,
        ``h(x)``, for the local choice on noisy 1-D data), or one per column
        when the columns chose differently.
        """
        return self._model().bandwidth()

    @property
    def neighbours_(self) -> int | NDArray[np.int64] | None:
        """N-D with ``h="auto"``: ``K``, the nearest particles per fit (per column when
        the columns of noisy data chose differently); else ``None``."""
        return self._model().neighbours()

    @property
    def noise_std_(self) -> float | FloatArray:
        """Estimated noise standard deviation of ``y`` (per column for several outputs).

        Residuals of local polynomial pilot fits, see
        :func:`sph3learn.selection.noise.noise_std`; 0 for data exact to
        rounding.  Computed in ``fit`` when ``h="auto"`` needs it, else on first
        use (a diagnostic: it changes no estimate).
        """
        model = self._model()
        sigma = model.noise_std()
        return float(sigma[0]) if model.particles.single_output else sigma.copy()

    @property
    def plan_(self) -> Any:
        """The choice of ``h="auto"`` in 1-D (:class:`sph3learn.selection.plan.Plan`):
        ``h(x)``, degrees, the ends' setting, ``sigma(x)`` and the reasons; ``None``
        otherwise.  Pass it as ``h`` to fit another series on the same x span the
        same way (its own noise is read, the choice is reused)."""
        return self._model().plan()

    @property
    def report_(self) -> dict[str, Any]:
        """The fit's setting, noise, end zone, unit and warnings in one dict
        (:meth:`sph3learn.schemes.model.Model.report`)."""
        return self._model().report()

    # -------------------------------------------------------------- predict
    def _out(self, values: FloatArray) -> FloatArray:
        return values[..., 0] if self._model().particles.single_output else values

    @single_blas_thread
    def predict(
        self, X: Any, return_std: bool = False
    ) -> FloatArray | tuple[FloatArray, FloatArray]:
        """Estimate f''' (or the partial ``derivative``) at the query points.

        Parameters
        ----------
        X : array-like of shape (n_queries,) or (n_queries, d)
            Query positions inside the fitted data's bounding box.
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
        model = self._model()
        q = model.queries(X)
        values, std = model.predict(q, return_std)
        model.warn_ends(q, stacklevel=3)  # the user's line, past single_blas_thread
        return self._out(values) if std is None else (self._out(values), self._out(std))

    @single_blas_thread
    def predict_interval(self, X: Any, level: float = 0.95) -> tuple[FloatArray, FloatArray]:
        """Confidence interval for f''' at the query points, with robust bias correction.

        The interval is ``theta_q +- z se_q``: the local fit of degree
        ``q = degree_ + 2`` at the same ``h(x)`` and its own standard error
        from ``sigma(x)`` (robust bias correction at ``rho = 1``, Calonico,
        Cattaneo and Farrell 2018; :mod:`sph3learn.schemes.intervals`).  It is
        centred on that bias-corrected estimate, not on ``predict``'s value,
        which stays the more accurate point estimate.  The variance-only
        ``predict(return_std=True)`` band ignores the bias the automatic
        choice accepts and under-covers; this one counts it.  On data exact
        to rounding it is an error bound: twice the gap between the two
        degrees, or the samples' rounding, whichever is larger.
        The paper's schemes and CSPM take the interval of the corrected fit
        at their ``h``.  Where ``sigma(x)`` varies (heteroscedastic noise) the
        standard error counts each particle's own noise,
        ``sqrt(sum_j w_j^2 sigma^2(x_j))``.  Where the bias of ``theta_q`` cannot
        be checked it also holds ``predict``'s value: on fewer than 100 distinct x
        it adds ``2 |theta_p - theta_q|``; where a 1-D fit's ``h`` reaches half the
        span (one polynomial over the whole record) it adds ``|theta_p - theta_q|``
        wherever that gap exceeds ``se_q``.  Where the points cannot carry degree
        ``q`` (a few points), it is centred on ``predict`` and holds twice its gap
        to degree ``degree_ - 2``.

        Parameters
        ----------
        X : array-like of shape (n_queries,) or (n_queries, d)
            Query positions inside the fitted data's bounding box.
        level : float, default=0.95
            Confidence level, in (0, 1).

        Returns
        -------
        lower, upper : ndarray of shape (n_queries,) or (n_queries, k)
        """
        level = V.check_level(level)
        model = self._model()
        lower, upper = model.interval(model.queries(X), level)
        return self._out(lower), self._out(upper)

    @single_blas_thread
    def score(self, X: Any, y: Any) -> float:
        """R^2 of reconstructing ``y`` at ``X`` with the same local fit.

        ``RegressorMixin``'s R^2 of f''' against ``y`` is meaningless, so the
        score is that of the corrected scheme's order-0 estimate (the local
        polynomial of degree ``degree_`` and half-width ``h_``) against the
        held-out ``y``: ``GridSearchCV(ThirdDerivativeEstimator(), {"h": ...})``
        then picks the ``h`` that best predicts f at unseen points.
        Reconstructing f favours a smaller ``h`` than is best for f''' (the
        variance of f''' grows like ``h^-7``, that of f like ``h^-1``), so read
        it as a lower bound for ``h``; ``h="auto"`` is tuned for f''' itself.

        Parameters
        ----------
        X : array-like of shape (n, d)
            Held-out positions.  A few outside the fitted bounding box or with
            no particle within ``h_`` (in a gap; in N-D, farther than ``h_``
            from every particle) are left out of the score, never extrapolated;
            more than :data:`SCORE_OUTSIDE_SHARE` of them (contiguous folds,
            such as ``cv=5`` on sorted x) is a ``ValueError`` that names the fix,
            :class:`sph3learn.InterleavedKFold`.
        y : array-like of shape (n,) or (n, k)
            Held-out samples of f.

        Returns
        -------
        float
            ``1 - SS_res / SS_tot`` (``-SS_res`` when ``y`` is constant).
        """
        model = self._model()
        scheme = model.scheme
        p = scheme.particles
        q = V.check_points(model.time_queries(X), "X", n_features=p.dim)
        target = V.check_values(y, len(q), "y").reshape(len(q), -1)
        inside = np.all((q >= p.lower) & (q <= p.upper), axis=1)
        if p.dim > 1:
            inside &= p.tree.query(q, k=1)[0] <= float(np.min(scheme.h)) * (1 + 1e-9)
        elif inside.any():
            holes = wide_gaps(p.x1, SCORE_GAP_RATIO)  # a held-out block leaves such a hole
            gap = queries_in_gaps(p.x1, q[inside, 0], model.reach(q[inside, 0]), holes)
            inside[np.flatnonzero(inside)[gap]] = False
        outside = int(np.sum(~inside))
        if outside > max(SCORE_OUTSIDE_COUNT, SCORE_OUTSIDE_SHARE * len(q)):
            error_score, first = search_error_score()
            if error_score is not None and not isinstance(error_score, str):
                if first:
                    warnings.warn(CONTIGUOUS_FOLDS, Sph3learnWarning, stacklevel=2)
                return float(error_score)
            raise ValueError(
                f"score: {outside} of {len(q)} held-out points lie outside the fitted data "
                f"[{p.lower[0]:.6g}, {p.upper[0]:.6g}] or in a gap of it, where sph3learn does "
                "not extrapolate. Contiguous folds do this: GridSearchCV's cv=5 is KFold(5) "
                "without shuffling; pass cv=sph3learn.InterleavedKFold(5) (or "
                "KFold(5, shuffle=True))"
            )
        if not inside.any():
            raise ValueError("score: no point of X lies inside the fitted data range")
        q, target = q[inside], target[inside]
        zero = np.zeros((1, p.dim), dtype=np.intp)
        fitted = model.local_scheme().evaluate(q, zero, need_norm=False).values[:, 0, :]
        resid = float(np.sum((target - fitted) ** 2))
        total = float(np.sum((target - target.mean(axis=0)) ** 2))
        return 1.0 - resid / total if total > 0 else -resid

    @single_blas_thread
    def predict_derivatives(self, X: Any, orders: Any = None) -> FloatArray:
        """f and its derivatives from the corrected scheme's local fit.

        Parameters
        ----------
        X : array-like of shape (n_queries,) or (n_queries, d)
        orders : sequence, optional
            1-D: derivative orders, default ``(0, 1, 2, 3)``; N-D: multi-indices
            such as ``[(0, 0), (1, 0), (0, 1)]``, default every ``|alpha| <= 3``
            (in :func:`sph3learn.local.basis.multi_indices` order).  Each order
            is at most ``degree_``.

        Returns
        -------
        ndarray of shape (n_queries, len(orders)) or (n_queries, len(orders), k)
            From one solve per query (or per anchor).
        """
        model = self._model()
        if not model.is_local_fit:
            raise ValueError("predict_derivatives needs scheme='corrected'")
        q = model.queries(X)
        alphas = _check_orders(orders, q.shape[1])
        return self._out(model.evaluate(q, alphas).values)

    def _partials(self, X: Any, orders: IntArray) -> tuple[FloatArray, FloatArray]:
        model = self._model()
        if not model.is_local_fit:
            raise ValueError("partial derivatives need scheme='corrected'")
        q = model.queries(X)
        return q, model.evaluate(q, orders).values

    @single_blas_thread
    def predict_partials(self, X: Any) -> FloatArray:
        """All third partials at once, shape ``(n_queries, C(d+2, 3))`` (``(.., k)`` for k outputs).

        Columns follow :func:`sph3learn.local.knn.third_order_indices`: for
        2-D ``[f_xxx, f_xxy, f_xyy, f_yyy]``, for 3-D the 10 partials
        ``(3,0,0), (2,1,0), (2,0,1), (1,2,0), (1,1,1), (1,0,2), (0,3,0), ...``.
        One local solve per query gives them all (in 1-D the one column is f''').

        Parameters
        ----------
        X : array-like of shape (n_queries, d)
            Query positions (near the fitted particles).

        Returns
        -------
        ndarray of shape (n_queries, C(d+2, 3)) or (n_queries, C(d+2, 3), k)

        Raises
        ------
        ValueError
            Unless ``scheme="corrected"``, or for queries outside the data.
        """
        dim = self._model().particles.dim
        return self._out(self._partials(X, third_order_indices(dim))[1])

    @single_blas_thread
    def predict_gradient_laplacian(self, X: Any) -> FloatArray:
        """``grad(laplacian f)``: component ``i`` is ``sum_j d_i d_j^2 f``.

        Parameters
        ----------
        X : array-like of shape (n_queries, d)
            Query positions (near the fitted particles).

        Returns
        -------
        ndarray of shape (n_queries, d) or (n_queries, d, k)

        Raises
        ------
        ValueError
            Unless ``scheme="corrected"``, or for queries outside the data.
        """
        dim = self._model().particles.dim
        eye = np.eye(dim, dtype=np.intp)
        orders = np.array([eye[i] + 2 * eye[j] for i in range(dim) for j in range(dim)])
        q, vals = self._partials(X, orders)
        return self._out(vals.reshape(len(q), dim, dim, -1).sum(axis=2))

    @single_blas_thread
    def predict_directional(self, X: Any, direction: Any) -> FloatArray:
        """Third directional derivative ``(v . grad)^3 f = sum_|a|=3 (3!/a!) v^a d^a f``.

        Parameters
        ----------
        X : array-like of shape (n_queries, d)
            Query positions (near the fitted particles).
        direction : array-like of shape (d,)
            The direction ``v``; normalised to a unit vector.

        Returns
        -------
        ndarray of shape (n_queries,) or (n_queries, k)

        Raises
        ------
        ValueError
            For a zero or non-finite direction, a scheme other than
            ``"corrected"``, or queries outside the data.
        """
        dim = self._model().particles.dim
        v = np.asarray(direction, dtype=np.float64).reshape(-1)
        if v.shape != (dim,) or not np.all(np.isfinite(v)) or not np.any(v):
            raise ValueError(f"direction must be a non-zero finite vector of length {dim}")
        v = v / np.linalg.norm(v)
        orders = third_order_indices(dim)
        coef = np.array(
            [6.0 / np.prod([factorial(int(a)) for a in row]) * np.prod(v**row) for row in orders]
        )
        _, vals = self._partials(X, orders)
        return self._out(np.einsum("t,qtk->qk", coef, vals))

    def __sklearn_tags__(self):  # type: ignore[no-untyped-def]
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        tags.regressor_tags.poor_score = True
        return tags


SCORE_OUTSIDE_SHARE = 0.05
"""``score`` refuses held-out sets with more than this share of points it cannot score."""
SCORE_OUTSIDE_COUNT = 2
"""... and more than this many (a shuffled fold may hold out the first and last samples)."""
SCORE_GAP_RATIO = 4.0
"""``score``: spacings of the training x over this many times their median are holes."""
CONTIGUOUS_FOLDS = (
    "score: a held-out fold lies outside the fitted data or in a gap of it, where sph3learn "
    "does not extrapolate, so its score is set to scikit-learn's error_score (NaN by default) "
    "and a search's best_params_ is not to be trusted. Contiguous folds do this: cv=5 is "
    "KFold(5) without shuffling; pass cv=sph3learn.InterleavedKFold(5) (or KFold(5, "
    "shuffle=True))"
)
"""The one warning of :meth:`ThirdDerivativeEstimator.score` inside a scikit-learn search
(:func:`~sph3learn.model_selection.search_error_score`); without numbers, so it shows once."""


def _check_orders(orders: Any, dim: int) -> IntArray:
    """Validated derivative orders ``(T, d)`` for :meth:`predict_derivatives`."""
    if orders is None:
        return np.array([[0], [1], [2], [3]], dtype=np.intp) if dim == 1 else multi_indices(dim, 3)
    rows = [orders] if np.isscalar(orders) else list(orders)
    if not rows:
        raise ValueError("orders is empty: pass at least one derivative order")
    out = []
    for row in rows:
        items = [row] if np.isscalar(row) else list(row)
        if len(items) != dim or not all(
            isinstance(a, (int, np.integer)) and not isinstance(a, bool) and a >= 0 for a in items
        ):
            what = "non-negative integers" if dim == 1 else f"multi-indices of {dim} integers"
            raise ValueError(f"orders must be {what}, got {orders!r}")
        out.append([int(a) for a in items])
    return np.array(out, dtype=np.intp)


__all__ = ["ThirdDerivativeEstimator", "BandwidthChoice"]
