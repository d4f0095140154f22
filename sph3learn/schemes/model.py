"""The one fitted model: :func:`fit_model` builds it, every face delegates to it.

``fit_model(X, y, params)`` takes the coordinates and values as a face received
them (numbers, or times read as elapsed time in ``params["unit"]``) and runs,
once and in one place, every fit-time check: validation, duplicates, the
scales, the span of a user ``h``, the scheme's setting (:func:`fit_scheme`),
the probe diagnostics (end zone, widened ``h``), and the gaps a fit reaches
across.  The warnings raised on the way are collected into the model, one
wording per kind, and each face issues them in its own idiom
(:meth:`Model.issue_warnings`; a face with ``quiet=True`` keeps them in
:meth:`Model.report`).

A :class:`Model` answers every question a face asks:

* :meth:`Model.queries` -- validated query points in the fit's coordinates;
* :meth:`Model.evaluate` -- estimates (and weight norms) at any query set;
* :meth:`Model.weights` -- the same numbers as one linear map over the rows of
  ``y`` as given (duplicates merged as the fit merged them);
* :meth:`Model.operator` -- :meth:`weights`, cached per model (thread-safe,
  bounded in bytes), offered only where the fit is linear in ``y``;
* :meth:`Model.report` -- setting, noise, end zone, unit and warnings in one dict.

``evaluate``, ``weights(...).apply(y)`` and ``operator`` are one estimator: the
scheme takes the same path for a query whatever else is asked with it
(:class:`~sph3learn.schemes.corrected.CorrectedScheme`).
"""

from __future__ import annotations

import threading
import warnings
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _validation as V
from .._params import check_params
from ..local.gaps import wide_gaps
from ..particles import ParticleSet
from ..selection.ladder import BandwidthChoice
from .base import QueryFrame, SparseWeights
from .checks import (
    MIN_DISTINCT,
    check_gap_queries,
    warn_bridged_gaps,
    warn_merged,
    warn_span,
)
from .columns import ColumnGroups, DegreeBlend
from .corrected import CorrectedScheme, fit_corrected
from .cspm import CSPMScheme
from .diagnostics import (
    diagnose,
    ends_doubtful,
    exact_error,
    warn_end_queries,
    warn_exact_doubt,
    warn_fit,
)
from .gridded import GriddedScheme
from .intervals import (
    EXACT_SAFETY,
    RAISE,
    bias_corrected,
    can_raise,
    confidence_interval,
    exact_columns,
    heteroscedastic_scaled,
    lowered_interval,
    lowest_degree,
    noise_at,
    standard_error,
    varies,
)
from .parts import corrected_fits
from .registry import fit_scheme

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

LOCAL_FITS = (CorrectedScheme, DegreeBlend, ColumnGroups)
"""The fitted forms of ``scheme="corrected"``: one setting, degrees blended along x,
or a choice per column."""
OPERATOR_CACHE_BYTES = 256 * 2**20
"""Bytes of weight maps one model keeps for reuse (least recently used dropped first)."""

EVALUATIONS_KEPT = 4
"""Evaluations a model keeps for :meth:`Model.remember` (least recently used first out)."""

SMALL_SET = 100
"""Noisy data with fewer distinct x: the interval also holds ``EXACT_SAFETY`` times the gap
between ``predict`` and the bias-corrected fit (their windows hold a few particles per basis
function, where the bias-corrected fit's own bias is not negligible)."""

GLOBAL_REACH = 0.99
"""A 1-D fit whose half-width reaches this share of half the span is global: no wider
window could reveal the bias-corrected fit's own bias, so where ``predict``'s estimate
lies more than one ``se_q`` from its centre the interval also holds
:data:`GLOBAL_SAFETY` times their gap."""

GLOBAL_SAFETY = 1.0
"""Gaps a global fit's interval adds where it is widened (:data:`GLOBAL_REACH`): the band
then reaches ``predict``'s estimate plus the noise term.  Twice the gap, as on small sets,
over-covered the noisy benchmark's global fits (docs/measurements.md)."""


@dataclass(frozen=True)
class CollectedWarning:
    """A warning raised while fitting, kept to be issued by the face."""

    message: str
    category: type[Warning]


def fit_model(
    X: Any,
    y: Any,
    params: dict[str, Any],
    df: Any = None,
    d2f: Any = None,
    n_jobs: int = 1,
) -> Model:
    """Validate, check and fit: the only way any face obtains a fitted model.

    Parameters
    ----------
    X : array-like (n,) or (n, d)
        Positions as the face received them; 1-D datetimes, timedeltas and
        periods are elapsed time in ``params["unit"]`` (seconds by default).
    y : array-like (n,) or (n, k)
        Samples of f.
    params : dict
        Estimator parameters (:func:`sph3learn._params.check_params` is applied).
    df, d2f : array-like like ``y``, optional
        f' and f'' for ``scheme="cspm"``, used as given (never re-estimated).
    n_jobs : int
        Resolved thread count of the evaluations.

    Returns
    -------
    Model
        With the fit's warnings collected, not yet issued.

    Raises
    ------
    ValueError
        Bad input, named (:mod:`sph3learn._validation`), or too few particles.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = _fit(X, y, params, df, d2f, n_jobs)
    seen: list[CollectedWarning] = []
    for w in caught:
        item = CollectedWarning(str(w.message), w.category)
        if item not in seen:
            seen.append(item)
    model.warnings = tuple(seen)
    return model


def _fit(X: Any, y: Any, params: dict[str, Any], df: Any, d2f: Any, n_jobs: int) -> Model:
    params = check_params(params)
    unit = params["unit"]
    positions, times, origin = V.time_coordinates(X, unit)
    if times is not None and times.ndim != 1:
        raise ValueError(
            f"datetime or timedelta X must be one-dimensional, got shape {times.shape}"
        )
    params["h"] = V.resolve_h(params["h"], unit, times is not None)
    x = V.check_points(positions, "X")
    if len(x) == 1:
        raise ValueError("too few particles: n_samples=1; a third derivative needs several")
    x, y, df, d2f = V.apply_nan_policy(x, y, df, d2f, params["nan_policy"])
    values = V.check_values(y, len(x), "y")
    extras = [
        None if v is None else V.check_values(v, len(x), name)
        for v, name in ((df, "df"), (d2f, "d2f"))
    ]
    for v, name in zip(extras, ("df", "d2f")):
        if v is not None and v.shape != values.shape:
            raise ValueError(f"{name} must have the shape of y, {values.shape}, got {v.shape}")
    dim = x.shape[1]
    if dim > 1 and (df is not None or d2f is not None):
        raise ValueError("df and d2f (for scheme='cspm') are 1-D only")
    alpha = default_order(params["derivative"], dim)
    particles = ParticleSet(x, values, *extras)
    if dim == 1 and particles.n < MIN_DISTINCT:
        raise ValueError(
            f"too few particles: a third derivative needs at least {MIN_DISTINCT} distinct "
            "x values; got "
            f"{particles.n}" + (f" ({len(x)} samples)" if len(x) != particles.n else "")
        )
    if particles.n_merged:
        warn_merged(particles)
    bounds = np.stack([particles.lower, particles.upper])  # the span without a pass over x
    V.check_scales(bounds, particles.f, params["h"], params["degree"])
    fixed_h = isinstance(params["h"], float)  # not "auto", not a Plan
    if dim == 1 and fixed_h and params["scheme"] == "corrected":
        warn_span(float(params["h"]), particles, None if times is None else unit or "s")
    scheme = fit_scheme(particles, params, n_jobs)
    diag = None
    if isinstance(scheme, LOCAL_FITS):
        noisy = not fixed_h and bool(np.any(scheme.noise_std() > 0))
        diag = diagnose(scheme, noisy)
        user_h = float(params["h"]) if fixed_h else float("nan")
        warn_fit(diag, user_h, float(np.median(np.asarray(scheme.h, dtype=np.float64))))
    gaps = _gaps(scheme.particles) if dim == 1 else None
    if gaps is not None and gaps.size:
        parts = [s for _, s in scheme.groups] if isinstance(scheme, ColumnGroups) else [scheme]
        warn_bridged_gaps(parts, scheme.particles.x1, gaps)
    kind = None if times is None else times.dtype.kind
    frame = QueryFrame(alpha, kind, origin, diag, time_unit=unit, gaps=gaps)
    model = Model(replace(scheme, frame=frame), params)
    measured = None if fixed_h else model.exact_error()
    if measured is not None:
        warn_exact_doubt(*measured, int(scheme.degree))
    return model


def _gaps(particles: ParticleSet) -> IntArray:
    """:func:`~sph3learn.local.gaps.wide_gaps` of 1-D particles; none on a uniform grid.

    On a grid (:attr:`ParticleSet.grid`: every ``x_i`` within ``tol`` of
    ``x_0 + i step``, ``tol`` far below the step) every spacing lies within ``2 tol``
    of the step, far from the gap ratio: the pass over the spacings (a median of
    ``n`` values) is skipped, with the same result.
    """
    grid = particles.grid
    edge = max(abs(float(particles.lower[0])), abs(float(particles.upper[0])))
    if grid is not None and 2 * grid.tolerance(edge) < 0.5 * grid.step:
        return np.zeros(0, dtype=np.intp)
    return wide_gaps(particles.x1)


@dataclass(eq=False)
class Model:
    """A fitted model: the scheme, how it reads queries, and what its fit found.

    Attributes
    ----------
    scheme : Scheme
        The fitted scheme (:mod:`sph3learn.schemes`), its ``frame`` set.
    params : dict
        The validated parameters it was fitted with (``h`` in the fit's units).
    warnings : tuple of CollectedWarning
        The fit's warnings, in order, each once.
    """

    scheme: Any
    params: dict[str, Any]
    warnings: tuple[CollectedWarning, ...] = ()
    _lock: Any = field(default_factory=threading.RLock, repr=False)
    _operators: OrderedDict[Any, SparseWeights] = field(default_factory=OrderedDict, repr=False)
    _local: Any = field(default=None, repr=False)
    _evaluations: OrderedDict[Any, Any] = field(default_factory=OrderedDict, repr=False)

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_lock"] = None
        state["_operators"] = OrderedDict()
        state["_evaluations"] = OrderedDict()
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._lock = threading.RLock()

    # ------------------------------------------------------------ the fit
    @property
    def frame(self) -> QueryFrame:
        """How the model reads its queries (derivative, time origin, gaps, diagnostics)."""
        frame = self.scheme.frame
        assert frame is not None
        return frame

    @property
    def particles(self) -> ParticleSet:
        """The fitted particles (sorted, duplicates merged)."""
        return self.scheme.particles

    def issue_warnings(self, stacklevel: int = 2) -> None:
        """Issue the fit's warnings at the caller's ``stacklevel`` (as :func:`warnings.warn`).

        Parameters
        ----------
        stacklevel : int
            1 is the caller of this method.
        """
        for w in self.warnings:
            warnings.warn(w.message, w.category, stacklevel=stacklevel + 1)

    def linear_reason(self) -> str | None:
        """Why the fit is not one linear map of ``y`` (``None``: it is).

        The weights of a fixed setting depend on x only; the automatic choice,
        outlier clipping, the thinning of exact data and CSPM's estimated
        derivatives all read ``y``.
        """
        scheme, params = self.scheme, self.params
        if isinstance(scheme, CSPMScheme):
            return "CSPM's weights depend on the samples (its f' and f'' are read from them)"
        if not isinstance(params["h"], float) or (
            params["scheme"] == "corrected" and params["degree"] == "auto"
        ):
            return "the automatic choice of h and degree reads the samples"
        if isinstance(scheme, CorrectedScheme) and scheme.max_neighbours is not None:
            return "exact data were thinned, which the samples decide"
        if isinstance(scheme, GriddedScheme) and scheme.fallback is not None:
            return self.__class__(scheme.fallback, params).linear_reason()
        return None

    # ------------------------------------------------------------ queries
    def queries(self, X: Any) -> FloatArray:
        """Validated query points ``(Q, d)`` in the fit's coordinates.

        Inside the bounding box; in N-D near a particle; in 1-D not inside a
        gap; times converted with the fit's origin and unit.

        Parameters
        ----------
        X : array-like
            Queries as the face received them.

        Returns
        -------
        ndarray (Q, d)
        """
        p = self.particles
        q = V.check_points(self.time_queries(X), "X", n_features=p.dim)
        V.check_in_range(q, p.lower, p.upper)
        if p.dim > 1:
            distances, _ = p.tree.query(q, k=1)
            reach = float(np.min(self.scheme.h))  # per column: the smallest neighbourhood
            V.check_near_particles(np.asarray(distances, dtype=np.float64), reach)
        else:
            check_gap_queries(p.x1, q[:, 0], self.reach(q[:, 0]), self.frame.gaps)
        return q

    def time_queries(self, X: Any) -> Any:
        """Datetime or timedelta queries in the fit's unit; other queries unchanged."""
        times = V.time_array(X)
        if times is None:
            return X
        fitted = self.frame.time_kind
        if times.dtype.kind != fitted:
            raise ValueError(
                f"X holds {V.TIME_KINDS[times.dtype.kind]} but the estimator was fitted on "
                f"{V.TIME_KINDS[fitted]}; pass queries of the same kind"
            )
        return V.time_to_units(times, self.frame.time_origin, self.frame.time_unit)

    def reach(self, q: FloatArray) -> FloatArray | float:
        """Each 1-D query's window half-width: ``h(q)`` (the smallest column's), or ``h``."""
        prof = self.h_profile()
        if prof is None:
            return float(np.min(self.scheme.h))
        knots, h = prof
        h = h.min(axis=1) if h.ndim == 2 else h
        return np.exp(np.interp(q, knots, np.log(h)))

    # ------------------------------------------------------------ answers
    def evaluate(
        self, queries: FloatArray, orders: IntArray | None = None, need_norm: bool = False
    ) -> Any:
        """Estimates at validated ``queries (Q, d)`` of ``orders (T, d)`` (default: ``predict``'s).

        Returns
        -------
        Estimate
            ``values (Q, T, k)`` and, with ``need_norm``, ``weight_norm``.
        """
        if orders is None:
            orders = self.frame.derivative[None, :]
        return self.scheme.evaluate(queries, orders, need_norm=need_norm)

    def predict(self, queries: FloatArray, return_std: bool = False) -> tuple[FloatArray, Any]:
        """``predict``'s numbers at validated ``queries (Q, d)``: values and standard errors.

        The standard error is ``sigma sqrt(sum_j w_j^2)`` from the estimate's
        linear weights, ``sigma`` the noise level (``sigma(x)`` of noisy 1-D
        data at the query): the noise only, not the bias.

        Returns
        -------
        values : ndarray (Q, k)
        std : ndarray (Q, k) or None
        """
        est = self.evaluate(queries, need_norm=return_std)
        values = est.values[:, 0, :]
        if not return_std:
            return values, None
        assert est.weight_norm is not None
        norm = est.weight_norm[:, 0]  # (Q,) or, per column, (Q, k)
        profile = getattr(self.scheme, "noise_profile", None)
        sigma = self.scheme.noise_std()[None, :] if profile is None else profile.at(queries[:, 0])
        return values, (norm if norm.ndim == 2 else norm[:, None]) * sigma

    def interval(self, queries: FloatArray, level: float) -> tuple[FloatArray, FloatArray]:
        """The robust bias-corrected interval at validated ``queries`` (eqs. in
        :mod:`sph3learn.schemes.intervals`): ``(lower, upper)``, each ``(Q, k)``."""
        orders = self.frame.derivative[None, :]
        local = self.local_scheme()
        sigma = noise_at(local, queries)
        if not can_raise(local):  # too few distinct x for degree p + 2: compare with p - 2
            point = local.evaluate(queries, orders, need_norm=True)
            lowered = None
            if lowest_degree(local) - RAISE >= 3:
                lowered = bias_corrected(local, -RAISE).evaluate(queries, orders, need_norm=False)
            f_scale = self.scheme.particles.f_scale
            centre, half = lowered_interval(point, lowered, sigma, level, f_scale)
            return centre - half, centre + half
        point = f_scale = None
        exact = exact_columns(sigma)
        if bool(np.any(exact)):  # a bound centred on predict's estimate
            point = self.scheme.evaluate(queries, orders, need_norm=self.has_weight_norms)
            f_scale = self.scheme.particles.f_scale
        raised = bias_corrected(local)
        corrected = raised.evaluate(queries, orders, need_norm=True)
        se = None
        if varies(local):
            base = standard_error(corrected, sigma)
            se = heteroscedastic_scaled(raised, queries, orders[0], base)
        centre, half, se_q = confidence_interval(point, corrected, sigma, level, f_scale, se)
        measured = self.exact_error() if bool(np.any(exact)) else None
        if measured is not None:  # where theta_p and theta_q cross, the gap says nothing
            half[:, exact] = np.maximum(half[:, exact], EXACT_SAFETY * measured[0])
        noisy = ~exact
        small = self.particles.n < SMALL_SET
        capped = None if small else self._capped(local, queries)
        if bool(np.any(noisy)) and (small or bool(np.any(capped))):
            # theta_q's own bias is not negligible: on a small set (a few particles per basis
            # function) the band holds theta_p as well; where the window is the whole record
            # (no wider one could reveal that bias), wherever theta_p lies over one se_q away
            if point is None:
                point = self.scheme.evaluate(queries, orders, need_norm=False)
            gap = np.abs(point.values[:, 0, :] - centre)
            if small:
                half[:, noisy] += EXACT_SAFETY * gap[:, noisy]
            else:
                widen = noisy[None, :] & capped & (gap > se_q)
                half[widen] += (GLOBAL_SAFETY * gap)[widen]
        return centre - half, centre + half

    def _capped(self, local: Any, queries: FloatArray) -> NDArray[np.bool_]:
        """``(Q, k)``: where a column's fit reaches :data:`GLOBAL_REACH` of the cap, half
        the span (1-D; the fit there is one polynomial over the whole record).

        Each group of columns (:class:`ColumnGroups`) reads its own parts' ``h(x)``: a
        capped column never widens another column's band.
        """
        k = self.particles.f.shape[1]
        out = np.zeros((len(queries), k), dtype=bool)
        if self.particles.dim != 1:
            return out
        q = queries[:, 0]
        cap = 0.5 * float(self.particles.upper[0] - self.particles.lower[0])
        groups = local.groups if isinstance(local, ColumnGroups) else [(np.arange(k), local)]
        for cols, part in groups:
            reach = np.zeros(len(q))
            for fit in corrected_fits(part):
                h = fit.profile.at(q) if fit.profile is not None else np.full(len(q), fit.h)
                h = np.asarray(h, dtype=np.float64)
                reach = np.maximum(reach, h if h.ndim == 1 else h.max(axis=1))
            out[:, cols] = (reach >= GLOBAL_REACH * cap)[:, None]
        return out

    def weights(self, queries: FloatArray, order: IntArray | None = None) -> SparseWeights:
        """``W (Q, n_rows)`` over the rows of ``y`` as given: ``W.apply(y)`` is :meth:`evaluate`.

        Duplicated positions count as the fit merged them (their mean, weighted
        by count).  Only where :meth:`linear_reason` is ``None`` does ``W``
        apply to other samples at the same positions.

        Parameters
        ----------
        queries : ndarray (Q, d)
            Validated queries.
        order : ndarray (d,) of int, optional
            Multi-index (default: ``predict``'s).

        Returns
        -------
        SparseWeights
        """
        alpha = self.frame.derivative if order is None else np.asarray(order, dtype=np.intp)
        w = self.scheme.weights(queries, alpha)
        return w.then(self.particles.row_matrix())

    def operator(
        self, x_out: FloatArray | None = None, order: Any = None, chosen: bool = False
    ) -> SparseWeights:
        """:meth:`weights` at ``x_out`` (default: the fitted positions), cached in this model.

        The cache is per model, thread-safe and bounded by
        :data:`OPERATOR_CACHE_BYTES`.

        Parameters
        ----------
        x_out : ndarray (Q,) or (Q, d), optional
            Validated output positions.
        order : sequence of int, optional
            Multi-index (default: ``predict``'s).
        chosen : bool
            The map of the setting this model chose, also where the choice read
            the samples: for a face that applies one choice to many signals by
            design (the transformer's one h for every row).  Applied to other
            samples it is not their own automatic choice.

        Returns
        -------
        SparseWeights

        Raises
        ------
        ValueError
            Where the fit is not linear in ``y`` (the reason is named).
        """
        why = self.linear_reason()
        if why is not None and not chosen:
            raise ValueError(f"no reusable weight map: {why}; evaluate the model instead")
        p = self.particles
        q = p.x if x_out is None else np.asarray(x_out, dtype=np.float64).reshape(-1, p.dim)
        alpha = self.frame.derivative if order is None else np.asarray(order, dtype=np.intp)
        key = (q.shape, q.tobytes(), tuple(int(a) for a in alpha))
        with self._lock:
            hit = self._operators.get(key)
            if hit is not None:
                self._operators.move_to_end(key)
                return hit
        W = self.weights(q, alpha)
        with self._lock:
            self._operators[key] = W
            while len(self._operators) > 1 and _bytes(self._operators) > OPERATOR_CACHE_BYTES:
                self._operators.popitem(last=False)
        return W

    def warn_ends(self, q: FloatArray, stacklevel: int = 2) -> None:
        """Warn (once per model) when queries fall in the ends' zone of high variance.

        ``stacklevel`` as :func:`warnings.warn`'s, counted from the caller (2: its caller).
        """
        frame = self.frame
        if frame.diagnostics is None or frame.warned.get("ends"):
            return
        with self._lock:
            diag = frame.diagnostics
            if not frame.warned.get("ends") and warn_end_queries(diag, q, stacklevel + 1):
                frame.warned["ends"] = True

    def remember(self, key: Any, compute: Callable[[], Any]) -> Any:
        """``compute()``, kept in this model under ``key`` (thread-safe).

        For a face that asks one evaluation in several calls: PySINDy's
        ``PDELibrary`` asks ``d = 1, 2, 3`` of one field one call at a time, and
        one evaluation of every order serves them all (the anchors' fits are
        shared by the orders).  The last :data:`EVALUATIONS_KEPT` are kept.

        Parameters
        ----------
        key : hashable
            What the evaluation depends on beyond the model (the samples' digest,
            the queries, the orders).
        compute : callable
            Returns the evaluation; called once per key while it is kept.

        Returns
        -------
        object
            ``compute()``'s result (shared: do not modify it).
        """
        with self._lock:
            if key in self._evaluations:
                self._evaluations.move_to_end(key)
                return self._evaluations[key]
        value = compute()
        with self._lock:
            self._evaluations[key] = value
            while len(self._evaluations) > EVALUATIONS_KEPT:
                self._evaluations.popitem(last=False)
        return value

    def local_scheme(self) -> Any:
        """The corrected fit behind ``score``, intervals and the lower derivatives.

        The scheme itself for ``scheme="corrected"``; the paper's schemes' own
        fallback or CSPM's local fit where they made one; else a corrected fit of
        degree 6 at their ``h``, made once per model.
        """
        scheme = self.scheme
        if isinstance(scheme, LOCAL_FITS):
            return scheme
        if isinstance(scheme, GriddedScheme) and scheme.fallback is not None:
            return scheme.fallback
        if isinstance(scheme, CSPMScheme) and scheme.local is not None:
            return scheme.local
        with self._lock:
            if self._local is None:
                self._local = fit_corrected(scheme.particles, scheme.h, 6, self.params["window"])
            return self._local

    @property
    def is_local_fit(self) -> bool:
        """Whether the scheme is the corrected one (derivatives of any order, partials)."""
        return isinstance(self.scheme, LOCAL_FITS)

    @property
    def has_weight_norms(self) -> bool:
        """Whether :meth:`evaluate` can return weight norms (not CSPM's data-dependent weights)."""
        return not isinstance(self.scheme, CSPMScheme)

    # ------------------------------------------------------------ report
    def h_used(self) -> float | FloatArray:
        """The smoothing length used (the widened reach where a user's h was widened)."""
        diag = self.frame.diagnostics
        if diag is not None and diag.used_h is not None:
            return float(diag.used_h)
        h = self.scheme.h
        return float(h) if np.ndim(h) == 0 else np.asarray(h, dtype=np.float64)

    def end_zone(self) -> tuple[float, float] | None:
        """``(left, right)`` beyond which variance is over 10x the interior's, or ``None``."""
        diag = self.frame.diagnostics
        return None if diag is None else diag.end_zone

    def ends_doubtful(self) -> NDArray[np.bool_]:
        """Per column ``(k,)``: whether the 95% interval reaches more than
        :data:`~sph3learn.schemes.diagnostics.END_DOUBT` of the typical ``|f'''|`` from the
        estimate in the end zone (the ends' warning fires only then)."""
        diag = self.frame.diagnostics
        if diag is None or diag.end_doubt is None:  # no end zone: nothing to doubt
            return np.zeros(self.particles.f.shape[1], dtype=bool)
        return ends_doubtful(diag)

    def h_profile(self) -> tuple[FloatArray, FloatArray] | None:
        """``h(x)`` as ``(knots (P,), h (P,) or (P, k))``; ``None`` for one constant ``h``."""
        scheme = self.scheme
        if isinstance(scheme, ColumnGroups):
            profiles = [(cols, s.profile) for cols, s in scheme.groups]
            if all(prof is None for _, prof in profiles):
                return None
            knots = next(prof.knots for _, prof in profiles if prof is not None)
            h = np.empty((len(knots), scheme.particles.f.shape[1]))
            for (cols, prof), (_, sub) in zip(profiles, scheme.groups):
                # a group of one constant h, or one whose knots differ: h at these knots
                h[:, cols] = (
                    np.full(len(knots), float(sub.h)) if prof is None else prof.at(knots)
                )[:, None]
            return knots.copy(), h
        prof = getattr(scheme, "profile", None)
        return None if prof is None else (prof.knots.copy(), prof.h.copy())

    def bandwidth(self) -> Any:
        """Diagnostics of the automatic choice (``None`` for a fixed setting)."""
        scheme = self.scheme
        measured = self.exact_error()
        if measured is not None:
            if isinstance(scheme, DegreeBlend):
                inner, ends = scheme.parts  # exact data: the interior's, the ends' (_with_ends)
                return BandwidthChoice(
                    float(inner.h), int(inner.degree), measured[0], profile=scheme.profile,
                    ends=BandwidthChoice(float(ends.h), int(ends.degree), float("nan")),
                )  # fmt: skip
            return replace(scheme.choice, expected_error=measured[0])
        if isinstance(scheme, DegreeBlend):
            return scheme.choice.as_bandwidth()
        if isinstance(scheme, ColumnGroups):
            return [c.as_bandwidth() if hasattr(c, "as_bandwidth") else c for c in scheme.choice]
        return scheme.choice if isinstance(scheme, CorrectedScheme) else None

    def exact_error(self) -> tuple[float, float, float] | None:
        """Exact 1-D data with ``h="auto"``: the measured error of ``bandwidth``, its part
        beyond rounding and the typical ``|f'''|``
        (:func:`~sph3learn.schemes.diagnostics.exact_error`), once."""
        scheme = self.scheme
        if not (isinstance(scheme, (CorrectedScheme, DegreeBlend)) and scheme.choice is not None):
            return None
        if scheme.particles.dim != 1 or scheme.noise is None or np.any(scheme.noise > 0):
            return None
        cache = self.frame.cache
        with self._lock:
            if "expected_error" not in cache:
                try:
                    cache["expected_error"] = exact_error(scheme)
                except ValueError:  # a probe the fit cannot solve: the selection's score
                    cache["expected_error"] = None
            return cache["expected_error"]

    def neighbours(self) -> int | NDArray[np.int64] | None:
        """N-D with ``h="auto"``: ``K`` (per column when columns chose differently)."""
        scheme = self.scheme
        if isinstance(scheme, ColumnGroups) and scheme.particles.dim > 1:
            out = np.zeros(scheme.particles.f.shape[1], dtype=np.int64)
            for cols, sub in scheme.groups:
                out[cols] = sub.neighbours or 0
            return out
        return scheme.neighbours if isinstance(scheme, CorrectedScheme) else None

    def noise_std(self) -> FloatArray:
        """Noise standard deviation per column ``(k,)`` (computed on first use)."""
        with self._lock:
            return self.scheme.noise_std()

    def report(self) -> dict[str, Any]:
        """The setting, noise, end zone, unit and warnings of the fit, in one dict.

        Keys: ``scheme``, ``h``, ``degree``, ``neighbours``, ``noise_std``,
        ``end_zone``, ``unit`` (of x; ``None`` for numbers), ``linear``
        (``None``, or why the fit is not one linear map of ``y``), ``plan``
        (``h="auto"`` in 1-D: :meth:`~sph3learn.selection.plan.Plan.summary`, else
        ``None``) and ``warnings`` (the fit's messages, in order).
        """
        frame = self.frame
        unit = None if frame.time_kind is None else frame.time_unit or V.DEFAULT_TIME_UNIT
        degree = self.scheme.degree
        plan = self.plan()
        return {
            "scheme": self.params["scheme"],
            "h": self.h_used(),
            "degree": degree if degree is None or np.ndim(degree) else int(degree),
            "neighbours": self.neighbours(),
            "noise_std": self.noise_std().copy(),
            "end_zone": self.end_zone(),
            "unit": unit,
            "linear": self.linear_reason(),
            "plan": None if plan is None else plan.summary(),
            "warnings": [w.message for w in self.warnings],
        }

    def plan(self) -> Any:
        """The :class:`~sph3learn.selection.plan.Plan` the fit applies (``h="auto"`` in 1-D
        with the corrected scheme, or a plan passed as ``h``), else ``None``."""
        return getattr(self.scheme, "plan", None)


def _bytes(cache: OrderedDict[Any, SparseWeights]) -> int:
    total = 0
    for W in cache.values():
        for m in W.factors:
            total += m.data.nbytes + m.indices.nbytes + m.indptr.nbytes
    return total


def default_order(derivative: tuple[int, ...] | None, dim: int) -> IntArray:
    """The partial ``predict`` returns: ``derivative`` checked against ``dim``; ``None`` is
    ``(3, 0, ...)``.

    Examples
    --------
    >>> default_order(None, 2), default_order((2, 1), 2)
    (array([3, 0]), array([2, 1]))
    """
    alpha = np.zeros(dim, dtype=np.intp)
    if derivative is None:
        alpha[0] = 3
        return alpha
    if len(derivative) != dim or sum(derivative) != 3:
        if dim == 1:
            raise ValueError(f"derivative={derivative!r}: 1-D data have only d3/dx3, (3,)")
        raise ValueError(
            f"derivative must be {dim} non-negative integers summing to 3 (a third partial), "
            f"got {derivative!r}"
        )
    return np.array(derivative, dtype=np.intp)
