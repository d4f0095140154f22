"""pandas face: :func:`third_derivative` of a Series or of each column of a DataFrame.

The coordinate is the index (numeric, or datetime/timedelta converted to a time
unit) or an explicit ``x``.  Each column is fitted on its own, so with
``h="auto"`` every signal gets its own smoothing length.  With a fixed numeric
``h`` and ``degree`` (``scheme="corrected"``) the weights depend on ``x`` only;
they are cached and applied as one sparse product, which makes
``groupby(...).transform`` over many trajectories sampled at the same ``x``
cheap.
"""

from __future__ import annotations

import warnings
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy import sparse

from . import _validation as V
from ._params import check_params
from .estimator import ThirdDerivativeEstimator, _default_order
from .exceptions import Sph3learnWarning
from .local.window1d import THIN_MIN_PARTICLES
from .local.windows import TAPER
from .particles import ParticleSet
from .schemes import SparseWeights, fit_corrected, rows_weight_matrix

FloatArray = NDArray[np.float64]

_CACHE: OrderedDict[tuple[Any, ...], SparseWeights] = OrderedDict()
CACHE_SIZE = 8
"""Weight matrices kept for reuse (about ``n * width`` floats each)."""
PREDICT_CHUNK = 20_000
"""Queries per ``predict`` call between progress reports."""
MAX_WEIGHT_ENTRIES = 20_000_000
"""Largest weight matrix (non-zeros) built for the shared-x fast path; wider
windows of long series are predicted directly, never as a dense-in-effect matrix."""


def weight_matrix(
    x: FloatArray, queries: FloatArray, h: float, degree: int, window: str = "triweight"
) -> sparse.csr_array:
    """Sparse ``W`` with ``W @ f`` the corrected scheme's f''' at ``queries`` (fixed setting).

    ``x`` may be unsorted and hold duplicates, merged as
    :class:`~sph3learn.ThirdDerivativeEstimator` merges them.  Shape ``(Q, n)``.
    With at most :data:`~sph3learn.local.window1d.THIN_MIN_PARTICLES` distinct
    ``x`` the weights do not depend on ``f``; above it exact data are thinned,
    which only a fit on ``f`` can decide.

    Examples
    --------
    >>> import numpy as np
    >>> x = np.linspace(0.0, 1.0, 11)
    >>> W = weight_matrix(x, np.array([0.0, 0.5]), h=0.3, degree=4)
    >>> W.shape, np.round(W @ x**3, 8) + 0.0
    ((2, 11), array([6., 6.]))
    """
    return weight_map(x, queries, h, degree, window).matrix()


def weight_map(
    x: FloatArray, queries: FloatArray, h: float, degree: int, window: str = "triweight"
) -> SparseWeights:
    """:func:`weight_matrix` as its factors, applied in ``predict``'s order."""
    particles = ParticleSet(x[:, None], np.zeros(len(x)))
    return rows_weight_matrix(fit_corrected(particles, h, degree, window), queries)


def _cached_weights(x: FloatArray, h: float, degree: int, window: str) -> SparseWeights:
    key = (x.tobytes(), h, degree, window)
    W = _CACHE.get(key)
    if W is None:
        W = weight_map(x, x, h, degree, window)
        _CACHE[key] = W
        while len(_CACHE) > CACHE_SIZE:
            _CACHE.popitem(last=False)
    else:
        _CACHE.move_to_end(key)
    return W


def is_time(values: Any) -> bool:
    """Whether ``values`` are time: datetimes (tz-aware included), timedeltas or periods."""
    if isinstance(values, np.ma.MaskedArray):
        values = np.ma.getdata(values)
    if isinstance(values, (list, tuple)):
        values = pd.Index(values)
    return V.time_array(values) is not None


def coordinates(values: Any, unit: str | None = None, name: str = "the index") -> FloatArray:
    """Float coordinates from numeric, datetime, timedelta or period values.

    Datetimes (tz-aware ones in UTC) and periods (at their start) become time
    since the earliest one, timedeltas their length, all in ``unit`` (a pandas
    timedelta unit; default seconds), as :class:`~sph3learn.ThirdDerivativeEstimator`
    reads them (:func:`sph3learn._validation.time_to_units`).

    Examples
    --------
    >>> import pandas as pd
    >>> coordinates(pd.date_range("2024", periods=3, freq="90s"), unit="min")
    array([0. , 1.5, 3. ])
    >>> coordinates(pd.period_range("2024-01", periods=3, freq="M"), unit="D")
    array([ 0., 31., 60.])
    """
    if isinstance(values, pd.Index):
        idx = values
    elif isinstance(values, pd.Series):
        idx = pd.Index(values.array)
    else:
        if isinstance(values, np.ma.MaskedArray) and np.ma.is_masked(values):
            raise ValueError(
                f"{name} is a masked array with masked entries; coordinates cannot be missing "
                "(drop those rows, or pass the mask as NaN in the samples)"
            )
        arr = np.asarray(values)
        if arr.ndim != 1:
            raise ValueError(f"{name} must be one-dimensional, got shape {arr.shape}")
        idx = pd.Index(arr)
    times = V.time_array(idx)
    if times is not None:
        step_unit = unit  # checked by time_to_units: a clear error for an unknown unit
        x = V.time_to_units(times, V.time_origin(times), step_unit)
    else:
        if unit is not None:
            raise ValueError(
                f"unit={unit!r} applies to datetime, timedelta or period coordinates only; "
                f"{name} has dtype {idx.dtype}"
            )
        kind = idx.dtype.kind
        if not (pd.api.types.is_numeric_dtype(idx.dtype) and kind != "b"):
            raise ValueError(
                f"{name} must be numeric, datetime, timedelta or period to serve as x; "
                f"it has dtype {idx.dtype}" + (" (pass x=...)" if name == "the index" else "")
            )
        x = idx.to_numpy(dtype=np.float64, na_value=np.nan)
        if kind in "iu":
            V.check_int_precision(idx.to_numpy(), x, name)
    bad = ~np.isfinite(x)
    if bad.any():
        raise ValueError(f"{name} contains NaN, NaT or inf (first at row {np.flatnonzero(bad)[0]})")
    return x


def _fast_path(params: dict[str, Any], x: FloatArray) -> bool:
    """Whether a column's f''' can come from the cached shared-x weights.

    Only for the corrected scheme at a fixed ``(h, degree)``, with at most
    :data:`~sph3learn.local.window1d.THIN_MIN_PARTICLES` samples (so that the
    weights do not depend on ``f``) and a sparse-enough matrix.
    """
    if params["scheme"] != "corrected" or params["h"] == "auto" or params["degree"] == "auto":
        return False
    if len(x) > THIN_MIN_PARTICLES or len(x) < 2:
        return False
    span = float(x.max() - x.min())
    width = min(len(x), 2 * TAPER * params["h"] / span * len(x)) if span > 0 else len(x)
    return len(x) * width <= MAX_WEIGHT_ENTRIES


BANDS = ("std", "lower", "upper")
"""What :func:`derivative_columns` can add: the standard error of ``predict``
(``return_std=True``) and the bounds of ``predict_interval``."""


def derivative_columns(
    x: FloatArray,
    Y: FloatArray,
    labels: list[Hashable],
    nan_policy: str = "raise",
    progress: Callable[[float], None] | None = None,
    bands: tuple[str, ...] = (),
    level: float = 0.95,
    time_x: bool = False,
    **estimator_params: Any,
) -> tuple[FloatArray, list[dict[str, Any]], dict[str, FloatArray]]:
    """f''' of each column of ``Y`` (n, k) at the rows' ``x``; NaN where omitted.

    Returns the ``(n, k)`` estimates; per column, a dict with the ``h``,
    ``degree``, ``noise_std`` and ``end_zone`` used (``None`` where the
    estimator does not provide one); and the requested ``bands`` (of
    :data:`BANDS`), each ``(n, k)``: ``"std"`` the standard error of the
    estimate (noise only), ``"lower"``/``"upper"`` the bias-corrected interval
    at ``level`` (:meth:`~sph3learn.ThirdDerivativeEstimator.predict_interval`).
    Bands need the noise level, so they bypass the shared-x fast path.
    ``time_x``: ``x`` is elapsed time in ``estimator_params["unit"]`` (seconds by
    default), so that ``h`` may be a time span (:func:`sph3learn._params.check_h`).

    Examples
    --------
    >>> import numpy as np
    >>> x = np.linspace(0.0, 1.0, 20)
    >>> Y = np.column_stack([x**3, np.where(x > 0.9, np.nan, 2 * x**3)])
    >>> d3, info, _ = derivative_columns(x, Y, ["a", "b"], "omit", h=0.5, degree=4)
    >>> np.round(d3[[0, -1]], 6) + 0.0
    array([[ 6., 12.],
           [ 6., nan]])
    >>> info[0]
    {'h': 0.5, 'degree': 4, 'noise_std': None, 'end_zone': None}
    """
    unknown = [b for b in bands if b not in BANDS]
    if unknown:
        raise ValueError(f"unknown band {unknown[0]!r}; choose from {', '.join(BANDS)}")
    V.check_choice(nan_policy, "nan_policy", V.NAN_POLICIES)
    params = check_params(estimator_params, where="third_derivative")
    params["h"] = V.resolve_h(params["h"], params["unit"], time_x)
    params["unit"] = None  # x is already in the time unit
    _default_order(params["derivative"], 1)  # 1-D: None or (3,), on the fast path too
    params["nan_policy"] = "raise"
    est = ThirdDerivativeEstimator(**params)
    n, k = Y.shape
    out = np.full((n, k), np.nan)
    extra = {b: np.full((n, k), np.nan) for b in bands}
    info: list[dict[str, Any]] = []
    in_zone = 0
    for j in range(k):
        keep = ~np.isnan(Y[:, j])
        if not keep.all() and nan_policy == "raise":
            raise ValueError(
                f"column {labels[j]!r} contains NaN (first at row {np.flatnonzero(~keep)[0]}); "
                "fill it, or pass nan_policy='omit' to leave NaN samples out"
            )
        xj, yj = x[keep], Y[keep, j]
        V.check_finite(yj, f"column {labels[j]!r}")
        if not keep.any():
            raise ValueError(f"column {labels[j]!r} is NaN at every row: nothing left to fit")
        if not bands and _fast_path(params, xj):
            h, degree = float(params["h"]), int(params["degree"])
            V.check_scales(xj[:, None], yj, h, degree, "x")  # as the estimator's fit does
            W = _cached_weights(xj, h, degree, params["window"])
            out[keep, j] = W.apply(yj)
            info.append({"h": h, "degree": degree, "noise_std": None, "end_zone": None})
        else:
            est.fit(xj, yj)
            est.scheme_.frame.warned["ends"] = True  # one warning for all columns, below
            rows = np.flatnonzero(keep)
            for lo in range(0, len(rows), PREDICT_CHUNK):
                part = rows[lo : lo + PREDICT_CHUNK]
                if "std" in bands:
                    out[part, j], extra["std"][part, j] = est.predict(x[part], return_std=True)
                else:
                    out[part, j] = est.predict(x[part])
                if "lower" in bands or "upper" in bands:
                    lower, upper = est.predict_interval(x[part], level=level)
                    for name, values in (("lower", lower), ("upper", upper)):
                        if name in extra:
                            extra[name][part, j] = values
                if progress is not None:
                    progress((j + (lo + len(part)) / len(rows)) / k)
            noise = getattr(est, "noise_std_", None)
            zone = getattr(est, "end_zone_", None)
            info.append({"h": est.h_, "degree": est.degree_, "noise_std": noise, "end_zone": zone})
            if zone is not None:
                in_zone += int(np.sum((xj < zone[0]) | (xj > zone[1])))
        if progress is not None:
            progress((j + 1) / k)
    if in_zone:
        zoned = [labels[j] for j, e in enumerate(info) if e["end_zone"] is not None]
        warnings.warn(
            f"{in_zone} estimates in {len(zoned)} of {k} column(s) lie within their ends' zone, "
            "where the variance is over 10x the interior's (each column's zone: the result's "
            "attrs['sph3learn'][label]['end_zone'], or the CLI's summary); weigh them with "
            "return_std=True or level=0.95 (CLI: --std), or drop them",
            Sph3learnWarning,
            stacklevel=3,
        )
    return out, info, extra


def third_derivative(
    obj: pd.Series | pd.DataFrame,
    x: Any = None,
    unit: str | None = None,
    nan_policy: str = "raise",
    return_std: bool = False,
    level: float | None = None,
    **estimator_params: Any,
) -> Any:
    """Third derivative of a Series, or of every column of a DataFrame.

    Parameters
    ----------
    obj : pandas.Series or pandas.DataFrame
        Samples; each DataFrame column is a signal, fitted on its own.
    x : array-like or column label, optional
        Coordinates, used positionally (an index on ``x`` is ignored).  A
        column label of a DataFrame ``obj`` uses that column, which is then
        left out of the result.  Default: the index.  Numeric values are used
        as they are; datetimes become time since the earliest sample and
        timedeltas their length, in ``unit``.
    unit : str, optional
        Time unit of datetime, timedelta or period coordinates (periods are
        read at their start): ``"ms"``, ``"s"`` (default), ``"min"``, ``"h"``,
        ``"D"``, ... ``h`` is then in ``unit`` or a time span (``"300ms"``, a
        ``pandas.Timedelta``), and the result is per ``unit**3``, as
        :class:`~sph3learn.ThirdDerivativeEstimator` reads the same data.
    nan_policy : {"raise", "omit"}, default="raise"
        ``"raise"``: NaN in ``obj`` is a ``ValueError``.  ``"omit"``: each
        column is fitted without its NaN samples and is NaN at those rows.
    return_std : bool, default=False
        Also return the standard error of each estimate (noise only, as
        ``predict(return_std=True)``; it ignores the bias).
    level : float, optional
        Also return the bounds of the bias-corrected confidence interval at
        this level (:meth:`~sph3learn.ThirdDerivativeEstimator.predict_interval`),
        the band to trust.
    **estimator_params
        Passed to :class:`~sph3learn.ThirdDerivativeEstimator` (``scheme``,
        ``h``, ``degree``, ``window``, ...).

    Returns
    -------
    pandas.Series or pandas.DataFrame
        f''' at every row, float64, same type, index, ``name`` and column
        names as ``obj`` (names are not changed: use ``.add_suffix("_d3")`` or
        ``.rename(...)`` for a new name).  Rows keep their order, sorted or
        not; rows with equal ``x`` get the same value (their samples are
        averaged).  With ``return_std`` and/or ``level`` a tuple
        ``(d3, std)``, ``(d3, lower, upper)`` or ``(d3, std, lower, upper)``
        of such objects.  Every returned object's ``attrs["sph3learn"]``
        maps each column label to the ``h``, ``degree``, ``noise_std`` and
        ``end_zone`` its fit used.

    Raises
    ------
    TypeError
        If ``obj`` is not a Series or DataFrame.
    ValueError
        On non-numeric data or coordinates, NaN with ``nan_policy="raise"``,
        too few rows, or invalid estimator parameters.

    Examples
    --------
    >>> import numpy as np, pandas as pd
    >>> from sph3learn import third_derivative
    >>> s = pd.Series(np.linspace(0, 1, 21) ** 3, index=np.linspace(0, 1, 21), name="u")
    >>> d3 = third_derivative(s)
    >>> d3.name, round(float(d3.iloc[10]), 8)
    ('u', 6.0)
    >>> t = pd.date_range("2024-01-01", periods=30, freq="min")
    >>> pos = pd.DataFrame({"p": (np.arange(30) * 60.0) ** 3}, index=t)
    >>> round(float(third_derivative(pos).iloc[0, 0]), 6)
    6.0
    >>> round(float(third_derivative(pos, unit="min").iloc[0, 0]), 3)
    1296000.0
    >>> d3, lower, upper = third_derivative(s, level=0.95)
    >>> bool(lower.iloc[10] <= 6.0 <= upper.iloc[10]), d3.attrs["sph3learn"]["u"]["degree"]
    (True, 6)
    """
    if not isinstance(return_std, (bool, np.bool_)):
        raise ValueError(f"return_std must be True or False, got {return_std!r}")
    if level is not None:
        level = V.check_level(level)
    if not isinstance(obj, (pd.Series, pd.DataFrame)):
        raise TypeError(f"obj must be a pandas Series or DataFrame, got {type(obj).__name__}")
    if len(obj) == 0:
        raise ValueError(f"obj has no rows: a third derivative needs samples (shape {obj.shape})")
    frame = obj.to_frame() if isinstance(obj, pd.Series) else obj
    if x is None:
        coord, time_x = coordinates(obj.index, unit, "the index"), is_time(obj.index)
    elif np.ndim(x) == 0 or _is_column(obj, x):
        coord, frame = _column_coordinates(obj, x, unit)
        time_x = is_time(obj[x])
    else:
        coord, time_x = coordinates(x, unit, "x"), is_time(x)
        if len(coord) != len(obj):
            raise ValueError(f"length mismatch: obj has {len(obj)} rows but x has {len(coord)}")
    labels = list(frame.columns)
    for j, label in enumerate(labels):
        dtype = frame.dtypes.iloc[j]
        if pd.api.types.is_complex_dtype(dtype):
            raise ValueError(f"Complex data not supported: column {label!r} must be real")
        if not pd.api.types.is_numeric_dtype(dtype):
            raise ValueError(f"column {label!r} must be numeric; it has dtype {dtype}")
    Y = frame.to_numpy(dtype=np.float64, na_value=np.nan)
    bands = (("std",) if return_std else ()) + (("lower", "upper") if level is not None else ())
    values, info, extra = derivative_columns(
        coord, Y, labels, nan_policy, bands=bands, level=0.95 if level is None else level,
        time_x=time_x, unit=unit, **estimator_params,
    )  # fmt: skip
    attrs = {label: dict(entry) for label, entry in zip(labels, info)}

    def wrap(arr: FloatArray) -> pd.Series | pd.DataFrame:
        if isinstance(obj, pd.Series):
            res: pd.Series | pd.DataFrame = pd.Series(arr[:, 0], index=obj.index, name=obj.name)
        else:
            res = pd.DataFrame(arr, index=frame.index, columns=frame.columns)
        res.attrs["sph3learn"] = attrs
        return res

    if not bands:
        return wrap(values)
    return (wrap(values), *(wrap(extra[b]) for b in bands))


def _same_label(label: Any, x: Any) -> bool:
    try:
        return bool(label == x)
    except (TypeError, ValueError):
        return False


def _is_column(obj: pd.Series | pd.DataFrame, x: Any) -> bool:
    """Whether ``x`` is a column label of a DataFrame ``obj`` (a tuple label included)."""
    if not isinstance(obj, pd.DataFrame) or not isinstance(x, Hashable):
        return False
    try:
        return x in obj.columns
    except (TypeError, ValueError):
        return False


def _column_coordinates(
    obj: pd.Series | pd.DataFrame, x: Any, unit: str | None
) -> tuple[FloatArray, pd.DataFrame]:
    """``x`` a column label: that column's coordinates and the frame without it."""
    if not isinstance(obj, pd.DataFrame):
        raise ValueError(
            f"x={x!r} is a single value: pass coordinates (one per row), or a column label "
            "with a DataFrame obj"
        )
    hits = [j for j, label in enumerate(obj.columns) if _same_label(label, x)]
    if len(hits) == 0:
        shown = ", ".join(map(str, obj.columns[:10])) + (", ..." if obj.shape[1] > 10 else "")
        raise ValueError(f"no column {x!r} in obj to use as x; columns are {shown}")
    if len(hits) > 1:
        raise ValueError(
            f"column {x!r} appears {len(hits)} times in obj; rename the copies to use it as x"
        )
    rest = np.ones(obj.shape[1], dtype=bool)
    rest[hits[0]] = False
    return coordinates(obj.iloc[:, hits[0]], unit, f"column {x!r}"), obj.iloc[:, rest]


__all__ = ["third_derivative"]
