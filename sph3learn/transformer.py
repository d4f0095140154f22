"""``ThirdDerivativeTransformer``: f''' of every row of a matrix of signals.

Rows are signals (spectra, curves) sampled at the shared coordinates ``x``.
The scheme is linear in the samples, so ``fit`` builds the weights once as the
fitted scheme's sparse factors of the ``(n_out, n_features)`` map ``W``
(``weight_map_``), and ``transform`` applies them: ``X @ W.T`` without ever
forming ``W``, which a wide ``h`` on many features makes dense in effect.

Time coordinates (datetimes, timedeltas, periods) are elapsed time in ``unit``
(seconds by default), as :func:`~sph3learn.third_derivative` and
:class:`~sph3learn.ThirdDerivativeEstimator` read them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import sparse
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted, validate_data

from . import _validation as V
from ._params import check_params
from .schemes.checks import MIN_DISTINCT
from .schemes.shared import signals_model

FloatArray = NDArray[np.float64]

ESTIMATOR_PARAMETERS = (
    "scheme", "h", "degree", "window", "boundary", "derivative_kernel", "rtol", "adapt",
    "outliers", "n_jobs",
)  # fmt: skip
"""The estimator parameters the transformer passes on (declared in :mod:`sph3learn._params`)."""

MIN_FEATURES = MIN_DISTINCT
"""A third derivative needs at least four distinct coordinates (the estimator's rule)."""


def _as_coordinates(values: Any, name: str) -> FloatArray:
    arr = V._to_float_array(values, name)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"{name} is empty: pass at least one coordinate")
    V.check_finite(arr, name)
    return np.array(arr, copy=True)  # the fitted state owns its coordinates


def _time_coordinates(
    x: Any, x_out: Any, unit: str | None
) -> tuple[FloatArray, FloatArray | None, str | None, Any]:
    """``x`` and ``x_out`` in ``unit`` when ``x`` is time, as the estimator reads time ``X``.

    Datetimes (tz-aware ones in UTC) and periods (at their start) become time
    since the earliest ``x``, timedeltas their length
    (:func:`sph3learn._validation.time_to_units`); ``x_out`` is converted with
    the same origin, or taken as numbers already in ``unit``.

    Returns
    -------
    x, x_out : ndarray
        Float coordinates (``x_out`` is ``None`` when not given).
    unit : str or None
        The unit of ``x`` (``"s"`` when time ``x`` was given no ``unit``);
        ``None`` for numeric ``x``.
    origin : numpy.datetime64 or None
        The earliest datetime of ``x`` (``None`` for timedeltas and numbers).
    """
    times = None if x is None else V.time_array(x)
    times_out = None if x_out is None else V.time_array(x_out)
    if times is None:
        V.time_coordinates(x, unit, "x")  # a unit for numeric x: the shared error
        if times_out is not None:
            raise ValueError(
                f"x_out holds {V.TIME_KINDS[times_out.dtype.kind]} but x is numeric; pass x_out "
                "of the same kind as x"
            )
        return (
            _as_coordinates(x, "x"),
            None if x_out is None else _as_coordinates(x_out, "x_out"),
            None,
            None,
        )
    if times.ndim != 1:
        raise ValueError(
            f"datetime or timedelta x must be one-dimensional, got shape {times.shape}"
        )
    for arr, name in ((times, "x"), (times_out, "x_out")):
        if arr is not None and np.isnat(arr).any():
            raise ValueError(
                f"{name} contains NaT (first at row {int(np.flatnonzero(np.isnat(arr))[0])}); "
                "coordinates cannot be missing"
            )
    origin = V.time_origin(times)
    coords = _as_coordinates(V.time_to_units(times, origin, unit), "x")
    if times_out is None:
        out = None if x_out is None else _as_coordinates(x_out, "x_out")  # numbers in unit
    elif times_out.dtype.kind != times.dtype.kind:
        raise ValueError(
            f"x_out holds {V.TIME_KINDS[times_out.dtype.kind]} but x holds "
            f"{V.TIME_KINDS[times.dtype.kind]}; pass x_out of the same kind as x"
        )
    else:
        out = _as_coordinates(V.time_to_units(times_out, origin, unit), "x_out")
    return coords, out, unit or V.DEFAULT_TIME_UNIT, origin


class ThirdDerivativeTransformer(TransformerMixin, BaseEstimator):
    """Third derivative of each row of ``X``, the rows sampled at shared ``x``.

    Parameters
    ----------
    x : array-like of shape (n_features,), optional
        Coordinates of the columns (any order, non-uniform, duplicates are
        averaged).  Default ``arange(n_features)``.  Time coordinates
        (``datetime64``, ``DatetimeIndex`` with or without a time zone,
        ``TimedeltaIndex``, ``PeriodIndex``) are elapsed time in ``unit``:
        datetimes (tz-aware ones in UTC) and periods (at their start) since the
        earliest one, timedeltas their length, as
        :func:`~sph3learn.third_derivative` reads them.
    x_out : array-like of shape (n_out,), optional
        Where to evaluate f''' (inside the range of ``x``).  Default ``x``.
        With time ``x``: times of the same kind (converted with ``x``'s
        origin), or numbers already in ``unit``.
    scheme, h, degree, window, boundary, derivative_kernel, rtol, adapt, outliers, n_jobs
        As for :class:`~sph3learn.ThirdDerivativeEstimator`.  With time ``x``,
        ``h`` is in ``unit`` or a time span (``"300ms"``, a ``pandas.Timedelta``);
        a time span with numeric ``x`` is a ``ValueError``.  ``W`` is the fitted
        scheme's own weight matrix (``scheme_.weights``), so ``transform``
        equals the estimator's ``predict`` on each row fitted with the same
        setting; for CSPM it is the scheme applied to unit vectors
        (``O(n_features**2)`` at fit).

        ``h="auto"`` and ``degree="auto"`` are chosen **once for all rows**, at
        ``fit``, from the mean of the rows without NaN: by design, so that every
        row goes through the same linear map (one feature space for the model
        downstream).  This differs from :func:`~sph3learn.third_derivative`,
        which chooses per series: on one row the two agree, on many rows
        ``third_derivative`` may pick another ``h`` for each row.
    nan_policy : {"raise", "omit"}, default="raise"
        ``"raise"``: NaN in ``X`` is a ``ValueError``.  ``"omit"``: NaN
        entries are left out by marking as NaN every output whose weights touch
        one; the other outputs of the row are unchanged (their weights do not
        involve the missing samples).  ``h="auto"`` then uses the rows without
        NaN.  inf is always an error.
    unit : str or None, default=None
        Time unit of time ``x``, a pandas timedelta unit (``"ms"``, ``"s"``,
        ``"min"``, ``"h"``, ``"D"``; ``None``: seconds), as for
        :class:`~sph3learn.ThirdDerivativeEstimator`: ``x_``, ``x_out_`` and
        ``h_`` are then in ``unit`` and f''' is per ``unit**3``.  A ``unit``
        with numeric ``x`` (or no ``x``) is a ``ValueError``.

    Attributes
    ----------
    weight_map_ : SparseWeights
        The fitted map as its sparse factors, applied by ``transform`` in the
        order ``predict`` computes (so the two agree far below the estimate's
        rounding).  The only weights kept after ``fit``.
    weights_ : scipy.sparse.csr_array of shape (n_out, n_features)
        ``transform(X) = X @ weights_.T`` (to rounding): the product of
        ``weight_map_``'s factors, formed anew on each access and not kept.
        Possibly large: with a wide ``h`` it holds up to ``n_out * n_features``
        non-zeros, which ``fit`` and ``transform`` never form.
    x_, x_out_ : ndarray
        Coordinates used (in ``unit_`` for time ``x``).
    h_ : float
        Smoothing length used (in ``unit_`` for time ``x``).
    degree_ : int or None
        Degree used (corrected scheme).
    unit_ : str or None
        The time unit of ``x_``, ``x_out_`` and ``h_`` (f''' is per
        ``unit_**3``): ``unit``, or ``"s"`` when time ``x`` was given no
        ``unit``; ``None`` for numeric ``x``.
    time_origin_ : numpy.datetime64 or None
        The earliest datetime of ``x`` (in UTC for tz-aware ones), from which
        ``x_`` is elapsed time; ``None`` unless ``x`` holds datetimes or periods.
    n_features_in_ : int
    feature_names_in_ : ndarray of str
        When ``X`` at ``fit`` has string column names.

    Examples
    --------
    >>> import numpy as np
    >>> from sph3learn import ThirdDerivativeTransformer
    >>> x = np.linspace(0.0, 2.0, 41)
    >>> X = np.stack([x**3, 2 * x**3 - x**2, np.ones_like(x)])
    >>> t = ThirdDerivativeTransformer(x=x, x_out=[0.0, 1.0, 2.0]).fit(X)
    >>> np.round(t.transform(X), 8) + 0.0
    array([[ 6.,  6.,  6.],
           [12., 12., 12.],
           [ 0.,  0.,  0.]])
    >>> t.get_feature_names_out().tolist()
    ['d3_at_0', 'd3_at_1', 'd3_at_2']
    """

    def __init__(
        self,
        *,
        x: Any = None,
        x_out: Any = None,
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
        n_jobs: int | None = None,
        unit: str | None = None,
    ) -> None:
        self.x = x
        self.x_out = x_out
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
        self.n_jobs = n_jobs
        self.unit = unit

    def _check_X(self, X: Any, reset: bool) -> FloatArray:
        V.check_choice(self.nan_policy, "nan_policy", V.NAN_POLICIES)
        if isinstance(X, np.ma.MaskedArray):  # masked entries are missing samples
            X = np.ma.filled(np.ma.asarray(X, dtype=np.float64), np.nan)
        X = validate_data(self, X, reset=reset, dtype=np.float64, ensure_all_finite="allow-nan")
        if np.isinf(X).any():
            r, c = np.argwhere(np.isinf(X))[0]
            raise ValueError(f"X contains inf (first at row {r}, column {c})")
        if self.nan_policy == "raise" and np.isnan(X).any():
            r, c = np.argwhere(np.isnan(X))[0]
            raise ValueError(
                f"X contains NaN (first at row {r}, column {c}); fill it, or pass "
                "nan_policy='omit' to mark the outputs that depend on it as NaN"
            )
        return X

    def fit(self, X: Any, y: Any = None) -> ThirdDerivativeTransformer:
        """Choose ``h`` and ``degree`` if needed and build ``weight_map_``.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Signals, one per row.
        y : None
            Ignored.

        Returns
        -------
        self
        """
        X = self._check_X(X, reset=True)
        n = X.shape[1]
        if n < MIN_FEATURES:
            raise ValueError(
                f"too few features: a third derivative needs at least {MIN_FEATURES} sample "
                f"coordinates (columns of X), got n_features = {n}"
            )
        params = {name: getattr(self, name) for name in ESTIMATOR_PARAMETERS}
        checked = check_params({**params, "unit": self.unit}, where="ThirdDerivativeTransformer")
        x, x_out, unit, origin = _time_coordinates(
            np.arange(n, dtype=np.float64) if self.x is None else self.x,
            self.x_out,
            checked["unit"],
        )
        if len(x) != n:
            raise ValueError(f"x has {len(x)} coordinates but X has n_features = {n} columns")
        params["h"] = V.resolve_h(checked["h"], unit, unit is not None)  # a time span in unit
        x_out = x if x_out is None else x_out
        V.check_in_range(x_out[:, None], x.min(keepdims=True), x.max(keepdims=True), "x_out")
        complete = ~np.isnan(X).any(axis=1)
        if not complete.any():
            raise ValueError("every row of X contains NaN: no complete row to fit h from")
        mean = X[complete].mean(axis=0)
        model = signals_model(x, mean, params)  # one choice, made on the mean row
        model.issue_warnings(stacklevel=2)
        self.model_ = model
        self.h_, self.degree_ = model.h_used(), model.scheme.degree
        self.weight_map_ = model.operator(x_out, chosen=True)  # one choice for every row
        self.x_, self.x_out_ = x, x_out
        self.unit_, self.time_origin_ = unit, origin
        return self

    def transform(self, X: Any) -> FloatArray:
        """f''' of each row at ``x_out_``.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)

        Returns
        -------
        ndarray of shape (n_samples, n_out)
        """
        check_is_fitted(self, "weight_map_")
        X = self._check_X(X, reset=False)
        W = self.weight_map_
        nan = np.isnan(X)
        if not nan.any():
            return np.ascontiguousarray(W.apply(X.T).T)
        out = np.ascontiguousarray(W.apply(np.where(nan, 0.0, X).T).T)
        touched = nan.T.astype(np.float64)  # paths from a NaN sample through the factors
        for factor in reversed(W.factors):
            pattern = sparse.csr_array(factor, copy=True)
            pattern.data = (pattern.data != 0).astype(np.float64)
            touched = pattern @ touched
        out[touched.T > 0] = np.nan
        return out

    @property
    def weights_(self) -> sparse.csr_array:
        """``W (n_out, n_features)`` with ``transform(X) = X @ W.T``, formed on each access.

        The product of :attr:`weight_map_`'s factors; not kept by ``fit``.
        Possibly large (up to ``n_out * n_features`` non-zeros for a wide ``h``).
        """
        check_is_fitted(self, "weight_map_")
        return self.weight_map_.matrix()

    def get_feature_names_out(self, input_features: Any = None) -> NDArray[np.object_]:
        """Output names: ``"<input>_d3"``, or ``"d3_at_<x_out>"`` when ``x_out`` is given.

        Parameters
        ----------
        input_features : array-like of str, optional
            Input names; must match ``feature_names_in_`` when that is set.

        Returns
        -------
        ndarray of str objects
        """
        check_is_fitted(self, "weight_map_")
        names_in = getattr(self, "feature_names_in_", None)
        if input_features is None:
            input_features = (
                names_in if names_in is not None else [f"x{i}" for i in range(self.n_features_in_)]
            )
        input_features = np.asarray(input_features, dtype=object)
        if len(input_features) != self.n_features_in_:
            raise ValueError(
                f"input_features should have length equal to number of features "
                f"({self.n_features_in_}), got {len(input_features)}"
            )
        if names_in is not None and not np.array_equal(input_features, names_in):
            raise ValueError("input_features is not equal to feature_names_in_")
        if self.x_out is None:
            return np.asarray([f"{name}_d3" for name in input_features], dtype=object)
        return np.asarray([f"d3_at_{v:.12g}" for v in self.x_out_], dtype=object)

    def __sklearn_tags__(self):  # type: ignore[no-untyped-def]
        tags = super().__sklearn_tags__()
        tags.input_tags.allow_nan = self.nan_policy == "omit"
        return tags


__all__ = ["ThirdDerivativeTransformer"]
