"""pandas face: :func:`third_derivative` of a Series, of DataFrame columns, or of each group.

The coordinate is the index (numeric, or datetime/timedelta converted to a time
unit) or an explicit ``x``.  This module reads the pandas objects (coordinates,
columns, groups) and wraps the results (index, names, ``attrs``); the fits are
the many-series engine's (:mod:`sph3learn.batch`): each column (and each group
of a groupby) is fitted on its own, so with ``h="auto"`` every signal gets its
own smoothing length; with ``n_jobs`` the series are spread over worker
processes, with a progress display on a terminal (:mod:`sph3learn.progress`).
With a fixed numeric ``h`` and ``degree`` (``scheme="corrected"``) the weights
depend on ``x`` only: the series sampled at the same ``x`` share one fitted
model of those positions and its linear map (kept for reuse,
:func:`sph3learn.schemes.shared.shared_model`), applied as one sparse product to
all of them, which makes many trajectories on one grid cheap.  Every fit is
the estimator's, with its checks and its warnings' words.
"""

from __future__ import annotations

from collections.abc import Hashable
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from . import _validation as V
from ._params import check_n_jobs
from .batch import (
    Series,
    checked_setting,
    derivative_columns,
    series_derivatives,
    weight_matrix,
)
from .parallel import resolve_n_jobs
from .progress import progress_bar
from .schemes.checks import MIN_DISTINCT

try:  # pandas >= 2.1
    from pandas.api.typing import DataFrameGroupBy, SeriesGroupBy
except ImportError:  # pragma: no cover - older pandas
    from pandas.core.groupby import DataFrameGroupBy, SeriesGroupBy

FloatArray = NDArray[np.float64]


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


def third_derivative(
    obj: pd.Series | pd.DataFrame | SeriesGroupBy | DataFrameGroupBy,
    x: Any = None,
    unit: str | None = None,
    nan_policy: str = "raise",
    return_std: bool = False,
    level: float | None = None,
    n_jobs: int | None = None,
    progress: bool | None = None,
    **estimator_params: Any,
) -> Any:
    """Third derivative of a Series, of every column of a DataFrame, or of every group.

    Parameters
    ----------
    obj : pandas.Series, pandas.DataFrame or a groupby of either
        Samples; each DataFrame column is a signal, fitted on its own.  A
        groupby (``df.groupby("traj")["pos"]``, ``df.groupby("traj")``)
        fits every group of every column on its own, as
        ``groupby(...).transform(third_derivative)`` would, and returns one
        object aligned with the rows of the grouped data.
    x : array-like or column label, optional
        Coordinates, used positionally (an index on ``x`` is ignored).  A
        column label of a DataFrame ``obj`` uses that column, which is then
        left out of the result; for a groupby, a column of the grouped frame
        (also with ``df.groupby(key)[col]``) or a level of its index (with
        ``s.groupby(level="traj")`` on a ``(traj, t)`` index).  Default: the
        index.  Numeric
        values are used as they are; datetimes become time since the earliest
        sample and timedeltas their length, in ``unit``.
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
    n_jobs : int, optional
        Cores, read as scikit-learn reads ``n_jobs`` (``None``: 1 unless in a
        ``joblib.parallel_config`` context; ``-1``: all).  With several series
        (columns, groups) the series are spread over worker processes
        (joblib's loky, or the process backend of a ``joblib.parallel_config``;
        never threads, which the fits' GIL would serialise), as many as
        ``n_jobs`` but no more than the series (equal-x series at a fixed
        setting count as one) or the cores available to this process
        (:func:`sph3learn.batch.worker_count`; with one, the fits run in this
        process), in a few contiguous batches per worker, each fit on one
        thread; the result is the serial one.  The workers start (and import
        sph3learn) once per session and are reused, so processes pay for
        work well beyond that start-up (docs/many_series.md).  With a single series it
        is the estimator's ``n_jobs``: threads over the queries of that one
        fit, which pays only for long series
        (:class:`~sph3learn.ThirdDerivativeEstimator`).
    progress : bool, optional
        Show progress on stderr (``tqdm`` if installed, else a one-line bar).
        ``None`` (default): only when stderr is a terminal and the work lasts
        over half a second, never in non-interactive output; ``True``: always;
        ``False``: never.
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
        averaged).  A groupby gives a Series (of a ``SeriesGroupBy``) or a
        DataFrame of the grouped columns other than the keys and ``x``, in the
        rows' order, as ``transform`` does; rows outside every group (a NaN
        key) are NaN.  With ``return_std`` and/or ``level`` a tuple
        ``(d3, std)``, ``(d3, lower, upper)`` or ``(d3, std, lower, upper)``
        of such objects.  Every returned object's ``attrs["sph3learn"]``
        maps each column label to the ``h``, ``degree``, ``noise_std`` and
        ``end_zone`` its fit used; for a groupby it maps each group key to
        such a mapping of that group's columns.

    Raises
    ------
    TypeError
        If ``obj`` is not a Series, DataFrame or a groupby of one.
    ValueError
        On non-numeric data or coordinates, NaN with ``nan_policy="raise"``,
        too few rows (for a groupby: a group with fewer than 4 distinct
        ``x``), or invalid estimator parameters.  With several series the
        message names the column or group.

    Notes
    -----
    Warnings are the estimator's (duplicates, a fit reaching across a gap, an
    ``h`` spanning the data, ...), shown once per kind for all series, naming
    the first series that raised each and how many others did alike.  At a
    fixed numeric ``h`` and ``degree`` (``scheme="corrected"``, no bands) the
    series sampled at the same ``x`` share one fitted model and its weight
    map (kept for reuse across calls), applied to all of them at once; the
    result equals the estimator's ``predict`` to rounding.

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

    Many trajectories at once, aligned with the rows (``n_jobs=2``: two processes):

    >>> df = pd.DataFrame({"traj": np.repeat(["a", "b"], 20), "t": np.tile(np.arange(20.0), 2)})
    >>> df["pos"] = np.where(df["traj"] == "a", 1.0, 2.0) * df["t"] ** 3
    >>> jerk = third_derivative(df.groupby("traj")["pos"], x="t", h=8.0, degree=4)
    >>> jerk.name, jerk.index.equals(df.index), np.round(jerk.iloc[[0, 39]].to_numpy(), 8)
    ('pos', True, array([ 6., 12.]))
    >>> jerk.attrs["sph3learn"]["b"]["pos"]["h"]
    8.0
    """
    if not isinstance(return_std, (bool, np.bool_)):
        raise ValueError(f"return_std must be True or False, got {return_std!r}")
    if level is not None:
        level = V.check_level(level)
    if progress is not None and not isinstance(progress, (bool, np.bool_)):
        raise ValueError(f"progress must be None, True or False, got {progress!r}")
    V.check_choice(nan_policy, "nan_policy", V.NAN_POLICIES)
    bands = (("std",) if return_std else ()) + (("lower", "upper") if level is not None else ())
    if isinstance(obj, (SeriesGroupBy, DataFrameGroupBy)):
        return _grouped(obj, x, unit, nan_policy, bands, level, n_jobs, progress, estimator_params)
    if not isinstance(obj, (pd.Series, pd.DataFrame)):
        raise TypeError(
            f"obj must be a pandas Series or DataFrame, got {type(obj).__name__} "
            "(a groupby of either works too)"
        )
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
    Y = _samples(frame)
    rows = np.arange(len(frame))
    series = [(f"column {label!r}", rows, j) for j, label in enumerate(labels)]
    values, info, extra = _run(
        coord, Y, series, nan_policy, bands, level, time_x, unit, n_jobs, progress,
        estimator_params, noun="column(s)", zone_attrs="[label]",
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


def _samples(frame: pd.DataFrame) -> FloatArray:
    """The frame's columns as float64 ``(n, k)``, after checking that they are real numbers."""
    for j, label in enumerate(frame.columns):
        dtype = frame.dtypes.iloc[j]
        if pd.api.types.is_complex_dtype(dtype):
            raise ValueError(f"Complex data not supported: column {label!r} must be real")
        if not pd.api.types.is_numeric_dtype(dtype):
            raise ValueError(f"column {label!r} must be numeric; it has dtype {dtype}")
    return frame.to_numpy(dtype=np.float64, na_value=np.nan)


def _run(
    coord: FloatArray,
    Y: FloatArray,
    series: list[Series],
    nan_policy: str,
    bands: tuple[str, ...],
    level: float | None,
    time_x: bool,
    unit: str | None,
    n_jobs: int | None,
    progress: bool | None,
    estimator_params: dict[str, Any],
    noun: str,
    zone_attrs: str,
    min_distinct: int = 0,
    stacklevel: int = 4,
) -> tuple[FloatArray, list[dict[str, Any]], dict[str, FloatArray]]:
    """The many-series engine's fits, with ``n_jobs`` read as :func:`third_derivative` says.

    ``stacklevel``: that of a warning issued in ``series_derivatives`` to point at
    the user's call (4 from :func:`third_derivative`, 5 through :func:`_grouped`).
    """
    if len(series) > 1:  # processes across the series (batch.worker_count bounds them)
        processes = resolve_n_jobs(check_n_jobs(n_jobs))
    else:  # one series: the estimator's threads over its queries
        processes = 1
        estimator_params = {**estimator_params, "n_jobs": n_jobs}
    params = checked_setting({**estimator_params, "unit": unit}, time_x)
    bar = None if progress is False else progress_bar(len(series), progress, "third_derivative")
    try:
        return series_derivatives(
            coord, Y, series, nan_policy, params, bands, 0.95 if level is None else level,
            processes, bar, noun=noun, zone_attrs=zone_attrs, min_distinct=min_distinct,
            stacklevel=stacklevel,
        )  # fmt: skip
    finally:
        if bar is not None:
            bar.close()


def _grouped(
    gb: SeriesGroupBy | DataFrameGroupBy,
    x: Any,
    unit: str | None,
    nan_policy: str,
    bands: tuple[str, ...],
    level: float | None,
    n_jobs: int | None,
    progress: bool | None,
    estimator_params: dict[str, Any],
) -> Any:
    """:func:`third_derivative` of a groupby: every group of every column on its own."""
    data = gb.obj
    single = isinstance(gb, SeriesGroupBy)
    frame = data.to_frame() if single else _selected(gb)
    if len(data) == 0:
        raise ValueError("the grouped data have no rows: a third derivative needs samples")
    levels = [name for name in data.index.names if name is not None]
    if x is None:
        if isinstance(data.index, pd.MultiIndex):
            raise ValueError(
                f"the index has levels {data.index.names}: name the one that holds the "
                f"coordinates, e.g. x={levels[-1] if levels else 'df[...]'!r}"
            )
        coord, time_x = coordinates(data.index, unit, "the index"), is_time(data.index)
    elif np.ndim(x) == 0 and _is_level(data, x) and (single or not _is_column(data, x)):
        values = data.index.get_level_values(x)
        coord, time_x = coordinates(values, unit, f"index level {x!r}"), is_time(values)
    elif np.ndim(x) == 0 or (not single and _is_column(data, x)):
        parent = _parent_frame(gb) if single else data
        if parent is None or not _is_column(parent, x):
            where = f"in {list(parent.columns)[:10]}" if parent is not None else "with it"
            raise ValueError(
                f"x={x!r} is a single value, but no column {x!r} of the grouped frame comes "
                f"{where}; pass the coordinates (x=df[{x!r}]), or group a frame that holds "
                f"that column: df.groupby(key)[[{x!r}, ...]]"
            )
        coord = _column_coordinates(parent, x, unit)[0]
        time_x = is_time(parent[x])
        if not single:
            frame = frame.loc[:, [not _same_label(c, x) for c in frame.columns]]
    else:
        coord, time_x = coordinates(x, unit, "x"), is_time(x)
        if len(coord) != len(data):
            raise ValueError(
                f"length mismatch: the grouped data have {len(data)} rows but x has {len(coord)}"
            )
    if frame.shape[1] == 0:
        raise ValueError("the groupby selects no column to differentiate (besides keys and x)")
    labels = list(frame.columns)
    try:
        Y = _samples(frame)
    except ValueError as exc:
        hint = "select the columns to differentiate: df.groupby(key)[[...]]"
        raise ValueError(f"{exc}; {hint}") from None
    groups = [(key, np.asarray(pos, dtype=np.intp)) for key, pos in gb.indices.items()]
    groups = [(key, pos) for key, pos in groups if len(pos)]
    if not groups:
        raise ValueError("the groupby has no group with rows (are all keys NaN?)")
    series = [
        (f"group {key!r}" + ("" if len(labels) == 1 else f", column {label!r}"), pos, j)
        for key, pos in groups
        for j, label in enumerate(labels)
    ]
    values, info, extra = _run(
        coord, Y, series, nan_policy, bands, level, time_x, unit, n_jobs, progress,
        estimator_params, noun="series", zone_attrs="[group][label]", min_distinct=MIN_DISTINCT,
        stacklevel=5,
    )  # fmt: skip
    attrs = {
        key: {label: dict(info[g * len(labels) + j]) for j, label in enumerate(labels)}
        for g, (key, _) in enumerate(groups)
    }

    def wrap(arr: FloatArray) -> pd.Series | pd.DataFrame:
        if single:
            res: pd.Series | pd.DataFrame = pd.Series(arr[:, 0], index=data.index, name=data.name)
        else:
            res = pd.DataFrame(arr, index=data.index, columns=frame.columns)
        res.attrs["sph3learn"] = attrs
        return res

    if not bands:
        return wrap(values)
    return (wrap(values), *(wrap(extra[b]) for b in bands))


def _is_level(data: pd.Series | pd.DataFrame, x: Any) -> bool:
    """Whether ``x`` names a level of ``data``'s index."""
    try:
        return x is not None and x in [name for name in data.index.names if name is not None]
    except (TypeError, ValueError):
        return False


def _selected(gb: DataFrameGroupBy) -> pd.DataFrame:
    """The grouped columns without the keys, as ``transform`` sees them."""
    selected = getattr(gb, "_obj_with_exclusions", None)  # pandas' own view
    if isinstance(selected, pd.DataFrame):
        return selected
    exclusions = getattr(gb, "exclusions", frozenset())
    return gb.obj.loc[:, [c not in exclusions for c in gb.obj.columns]]


def _parent_frame(gb: SeriesGroupBy) -> pd.DataFrame | None:
    """The frame a ``df.groupby(key)[col]`` was taken from, if pandas keeps it, else ``None``.

    Only a frame with the column's rows (same length and index) is returned, so
    that its columns are row-aligned with the grouped column.
    """
    grouper = getattr(gb, "_grouper", None)
    for grouping in getattr(grouper, "groupings", ()):
        parent = getattr(grouping, "obj", None)
        if (
            isinstance(parent, pd.DataFrame)
            and len(parent) == len(gb.obj)
            and parent.index.equals(gb.obj.index)
        ):
            return parent
    return None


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


__all__ = ["coordinates", "derivative_columns", "is_time", "third_derivative", "weight_matrix"]
"""``derivative_columns`` and ``weight_matrix`` live in :mod:`sph3learn.batch`; kept here for
the imports that name this module."""
